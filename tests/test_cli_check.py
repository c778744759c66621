"""`stlc check` and `stlc explain`, run in-process: exit codes, output streams, JSON, colour,
`--schema`, and hostile input that must never produce a traceback."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

import stlc.commands.check as check_command
from stlc import parse
from stlc.cli import IOStreams, main
from stlc.schema import shipped_specs_dir

ROOT = Path(__file__).resolve().parent.parent
SPECS = sorted(shipped_specs_dir().glob("*.stl"))


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def run(*argv: str, err: io.StringIO | None = None) -> tuple[int, str, str]:
    out, err = io.StringIO(), err if err is not None else io.StringIO()
    status = main(list(argv), IOStreams(out, err))
    assert "Traceback" not in err.getvalue()
    return status, out.getvalue(), err.getvalue()


@pytest.fixture(autouse=True)
def no_colour(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NO_COLOR", "1")
    monkeypatch.delenv("FORCE_COLOR", raising=False)  # it would win over NO_COLOR


def write(tmp_path: Path, name: str, text: str | bytes) -> str:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return str(path)


def test_every_shipped_spec_passes(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    paths = [p.relative_to(ROOT).as_posix() for p in SPECS]
    status, out, err = run("check", *paths)
    assert (status, err) == (0, "")

    def summary(path: str) -> str:
        n = len(parse(Path(path).read_text()).specs)
        return f"{path}: ok ({n} spec{'s' if n > 1 else ''}, schema {Path(path).stem})"

    assert out.splitlines() == [summary(p) for p in paths]


def test_clean_inline_file_summary(tmp_path: Path) -> None:
    path = write(tmp_path, "a.stl", "signal x: float\nsignal y: float\n"
                 "spec a = G (x < 1)\nspec b = F (y > 0)\n")
    assert run("check", path) == (0, f"{path}: ok (2 specs, 2 inline signals)\n", "")


def test_errors_exit_1_and_go_to_stderr(tmp_path: Path) -> None:
    path = write(tmp_path, "a.stl", "schema cartpole\nspec a = G (abs(thetaa) < 1)\n")
    status, out, err = run("check", path)
    assert (status, out) == (1, "")
    assert err.startswith("error[E0101]: unknown name `thetaa`\n")
    assert f"--> {path}:2:17" in err and "did you mean `theta`?" in err
    assert f"{path}: 1 error\n" in err
    assert err.endswith("try `stlc explain E0101`\n")


def test_io_errors_exit_2_and_the_other_files_are_still_checked(tmp_path: Path) -> None:
    bad = write(tmp_path, "bad.stl", "spec a = G x\n")
    good = write(tmp_path, "good.stl", "signal x: float\nspec a = G (x > 0)\n")
    status, out, err = run("check", str(tmp_path / "missing.stl"), bad, good, str(tmp_path))
    assert status == 2
    assert f"error: cannot read `{tmp_path / 'missing.stl'}`: No such file or directory" in err
    assert f"error: cannot read `{tmp_path}`" in err
    assert "error[E0101]" in err
    assert out == f"{good}: ok (1 spec, 1 inline signal)\n"


def test_json_format(tmp_path: Path) -> None:
    bad = write(tmp_path, "bad.stl", "schema cartpole\nspec a = G[5, 2] (x > thetaa)\n")
    good = write(tmp_path, "good.stl", "schema cartpole\nspec a = G (x > 0)\n")
    status, out, err = run("check", "--format", "json", bad, good)
    assert (status, err) == (1, "")
    found = json.loads(out)
    assert [(d["code"], d["path"], d["span"]["line"], d["span"]["column"]) for d in found] == [
        ("E0301", bad, 2, 11), ("E0101", bad, 2, 23)]
    assert found[1]["help"] == "did you mean `theta`?"
    status, out, _ = run("check", "--format", "json", good)
    assert (status, json.loads(out)) == (0, [])


def test_colour_only_on_a_terminal(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = write(tmp_path, "a.stl", "spec a = G x\n")
    _, _, plain = run("check", path, err=_Tty())
    assert "\x1b[" not in plain  # NO_COLOR is set
    monkeypatch.delenv("NO_COLOR")
    _, _, coloured = run("check", path, err=_Tty())
    assert "\x1b[1;31merror[E0101]" in coloured
    _, _, piped = run("check", path)
    assert "\x1b[" not in piped


def test_schema_option(tmp_path: Path) -> None:
    inline = write(tmp_path, "a.stl", "spec a = G (abs(theta) < 12 deg)\n")
    assert run("check", "--schema", "cartpole", inline)[0] == 0
    assert run("check", "--schema", str(shipped_specs_dir() / "cartpole.schema.toml"),
               inline)[0] == 0
    assert run("check", inline)[0] == 1  # `theta` is unknown without a schema
    named = write(tmp_path, "b.stl", "schema acc\nspec a = F (d_rel > 1)\n")
    status, _, err = run("check", "--schema", "cartpole", named)
    assert status == 1 and "error[E0406]" in err and "E0101" not in err


def test_schema_option_usage_errors(tmp_path: Path) -> None:
    path = write(tmp_path, "a.stl", "spec a = G (x > 0)\n")
    status, out, err = run("check", "--schema", "cartpol", path)
    assert (status, out) == (2, "")
    assert "unknown schema `cartpol`; did you mean `cartpole`?" in err
    status, _, err = run("check", "--schema", str(tmp_path / "none.schema.toml"), path)
    assert status == 2 and "no schema file" in err
    broken = write(tmp_path, "broken.schema.toml", 'name = "broken"\nsignals = 1\n')
    status, _, err = run("check", "--schema", broken, path)
    assert status == 1 and "error[E0401]" in err
    latin = write(tmp_path, "latin.schema.toml", b'name = "caf\xe9"\n')
    status, _, err = run("check", "--schema", latin, path)
    assert status == 2 and "error[E0402]" in err


def test_usage_errors_exit_2() -> None:
    assert run("check")[0] == 2
    assert run("check", "--format", "xml", "a.stl")[0] == 2


@pytest.mark.parametrize(("name", "content", "code"), [
    ("empty.stl", b"", "E0104"),
    ("comments.stl", b"# nothing here\n\n", "E0104"),
    ("latin1.stl", b"spec a = G (x > 0) # caf\xe9\n", "E0008"),
    ("binary.stl", bytes(range(256)) * 16, "E0008"),
    ("deep.stl", b"signal x: float\nspec a = " + b"not " * 10_000 + b"(x > 0)\n", "E0007"),
    ("unclosed.stl", b"signal x: float\nspec a = " + b"(" * 10_000 + b"x > 0\n", "E0003"),
])
def test_hostile_input_gets_a_diagnostic(tmp_path: Path, name: str, content: bytes,
                                         code: str) -> None:
    status, out, err = run("check", write(tmp_path, name, content))
    assert (status, out) == (1, "")
    assert err.startswith(f"error[{code}]")


def test_ten_thousand_balanced_parentheses_are_fine(tmp_path: Path) -> None:
    path = write(tmp_path, "parens.stl",
                 "signal x: float\nspec a = G " + "(" * 10_000 + "x > 0" + ")" * 10_000 + "\n")
    assert run("check", path)[0] == 0


def test_ten_megabyte_file(tmp_path: Path) -> None:
    path = tmp_path / "big.stl"
    path.write_text(("# " + "x" * 97 + "\n") * 100_000)  # 10,000,000 bytes of comments
    status, _, err = run("check", str(path))
    assert status == 1
    assert err.startswith("error[E0009]: file is too large (10,000,000 bytes)")


def test_internal_errors_exit_101(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args: object) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(check_command, "load_bytes", broken)
    out, err = io.StringIO(), io.StringIO()
    assert main(["check", write(tmp_path, "a.stl", "")], IOStreams(out, err)) == 101
    assert "internal error in stlc" in err.getvalue()


# --------------------------------------------------------------------------------------------
# stlc explain
# --------------------------------------------------------------------------------------------


def test_explain_prints_the_page() -> None:
    status, out, err = run("explain", "E0101")
    assert (status, err) == (0, "")
    assert out == (ROOT / "docs" / "errors" / "E0101.md").read_text(encoding="utf-8")
    assert run("explain", "e0305")[1].startswith("# E0305: ")


@pytest.mark.parametrize("page", sorted((ROOT / "docs" / "errors").glob("*.md")),
                         ids=lambda p: p.stem)
def test_explain_knows_every_page(page: Path) -> None:
    status, out, _ = run("explain", page.stem)
    assert status == 0 and out.startswith(f"# {page.stem}: ")


def test_explain_unknown_code() -> None:
    status, out, err = run("explain", "E0110")
    assert (status, out) == (2, "")
    assert "unknown error code `E0110`" in err and "did you mean" in err and "`E0101`" in err
    status, _, err = run("explain", "../../pyproject")
    assert status == 2 and "unknown error code" in err
