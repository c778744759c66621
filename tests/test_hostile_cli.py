"""The `stlc` CLI's conventions (issue 10) and its outputs under hostile conditions (issue 11).

`-V`, `--color` and `FORCE_COLOR`/`NO_COLOR`, `-` for standard input with
`--stdin-filename`, `--format github`; `stlc compile -o` and `stlc fmt --write` publish through
`stlc.files` (no special file replaced, no dangling link followed, the umask or the file's
own mode kept); names from the command line are escaped before they reach the terminal.
Everything that writes does so in `tmp_path`; no test touches a system file.
"""

from __future__ import annotations

import io
import os
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest

from stlc.cli import IOStreams, main
from stlc.commands.fmt import rewrite
from stlc.files import OutputError
from stlc.source import MAX_SOURCE_BYTES

GOOD = "signal x: float\nspec s = always (x < 1)\n"
BAD = "signal x: float\nspec s = always (y < 1)\n"


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def run(*argv: str, stdin: bytes = b"", tty: bool = False) -> tuple[int, str, str]:
    out, err = io.StringIO(), (_Tty() if tty else io.StringIO())
    status = main(list(argv), IOStreams(out, err, io.BytesIO(stdin)))
    assert "Traceback" not in err.getvalue()
    return status, out.getvalue(), err.getvalue()


@pytest.fixture(autouse=True)
def plain_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("NO_COLOR", raising=False)
    monkeypatch.delenv("FORCE_COLOR", raising=False)


@pytest.fixture
def umask_022() -> Iterator[None]:
    old = os.umask(0o022)
    try:
        yield
    finally:
        os.umask(old)


# --------------------------------------------------------------------------------------------
# -V, --color, FORCE_COLOR, NO_COLOR
# --------------------------------------------------------------------------------------------


def test_short_version_flag(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["-V"]) == 0
    assert capsys.readouterr().out.startswith("stlc ")


@pytest.mark.parametrize(("argv", "env", "tty", "coloured"), [
    ([], {}, False, False),
    ([], {}, True, True),
    ([], {"NO_COLOR": "1"}, True, False),
    ([], {"FORCE_COLOR": "1"}, False, True),
    ([], {"FORCE_COLOR": ""}, False, False),          # empty means unset (force-color.org)
    ([], {"FORCE_COLOR": "1", "NO_COLOR": "1"}, False, True),
    (["--color", "never"], {"FORCE_COLOR": "1"}, True, False),
    (["--color", "always"], {"NO_COLOR": "1"}, False, True),
    (["--color", "auto"], {}, True, True),
])
def test_colour_choice(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, argv: list[str],
                       env: dict[str, str], tty: bool, coloured: bool) -> None:
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    bad = tmp_path / "bad.stl"
    bad.write_text(BAD, encoding="utf-8")
    for placed in ([*argv, "check", str(bad)], ["check", *argv, str(bad)]):
        status, _, err = run(*placed, tty=tty)
        assert status == 1
        assert ("\x1b[" in err) is coloured, placed


def test_colour_flag_before_the_subcommand_is_not_undone(tmp_path: Path) -> None:
    bad = tmp_path / "bad.stl"
    bad.write_text(BAD, encoding="utf-8")
    assert "\x1b[" not in run("--color", "never", "check", str(bad), tty=True)[2]
    assert "\x1b[" in run("--color", "always", "compile", str(bad))[2]
    assert "\x1b[" in run("--color", "always", "fmt", "-", stdin=b"spec = ")[2]


def test_bad_colour_value_is_usage() -> None:
    assert main(["--color", "sometimes", "check", "x.stl"]) == 2


# --------------------------------------------------------------------------------------------
# `-` reads standard input
# --------------------------------------------------------------------------------------------


def test_check_reads_stdin() -> None:
    assert run("check", "-", stdin=GOOD.encode()) == (
        0, "<stdin>: ok (1 spec, 1 inline signal)\n", "")
    status, out, err = run("check", "-", stdin=BAD.encode())
    assert status == 1 and out == ""
    assert " --> <stdin>:2:18" in err and "<stdin>: 1 error" in err


def test_stdin_filename_names_the_input_and_finds_its_schema(tmp_path: Path) -> None:
    (tmp_path / "mine.schema.toml").write_text(
        'name = "mine"\n[[signals]]\nname = "speed"\n', encoding="utf-8")
    name = str(tmp_path / "a.stl")
    text = b"schema mine\nspec fast = eventually (speed > 3)\n"
    assert run("check", "-", "--stdin-filename", name, stdin=text) == (
        0, f"{name}: ok (1 spec, schema mine)\n", "")
    # without the name, the schema is looked for in the working folder (and the shipped)
    status, _, err = run("check", "-", stdin=text)
    assert status == 1 and "E0403" in err
    status, out, _ = run("check", "-", "--stdin-filename", name, "--format", "json",
                         stdin=b"schema mine\nspec s = always (sped > 0)\n")
    assert status == 1 and f'"path": "{name}"' in out


def test_stdin_with_files_and_crlf(tmp_path: Path) -> None:
    good = tmp_path / "good.stl"
    good.write_text(GOOD, encoding="utf-8")
    status, out, err = run("check", str(good), "-", stdin=BAD.replace("\n", "\r\n").encode())
    assert status == 1 and out == f"{good}: ok (1 spec, 1 inline signal)\n"
    assert "<stdin>:2:18" in err and "2 | spec s = always (y < 1)\n" in err


def test_stdin_only_once_and_capped() -> None:
    assert run("check", "-", "-", stdin=GOOD.encode())[0] == 2
    assert run("fmt", "-", "-", stdin=GOOD.encode())[0] == 2
    status, _, err = run("check", "-", stdin=b"#" * (MAX_SOURCE_BYTES + 1))
    assert status == 1 and "E0009" in err and "over 65,536 bytes" in err


def test_fmt_reads_stdin_with_a_name() -> None:
    assert run("fmt", "-", stdin=b"signal x:float\nspec s=G(x<1)\n") == (
        0, "signal x: float\nspec s = always x < 1\n", "")
    status, out, err = run("fmt", "-", "--stdin-filename", "specs/a.stl", stdin=b"spec s = &&")
    assert status == 1 and out == "" and " --> specs/a.stl:1:10" in err
    assert run("fmt", "--check", "-", "--stdin-filename", "a.stl",
               stdin=b"spec s=true\n") == (1, "", "would reformat a.stl\n")
    assert run("fmt", "--write", "-", stdin=GOOD.encode())[0] == 2


# --------------------------------------------------------------------------------------------
# --format github
# --------------------------------------------------------------------------------------------


def test_check_format_github(tmp_path: Path) -> None:
    bad = tmp_path / "bad.stl"
    bad.write_text(BAD + "spec t = x > 1 / 0 and z\n", encoding="utf-8")
    status, out, err = run("check", "--format", "github", str(bad))
    assert status == 1 and err == ""
    lines = out.splitlines()
    assert len(lines) == 2 and all(line.startswith("::error file=") for line in lines)
    assert lines[0].startswith(f"::error file={bad},line=2,col=18,endLine=2,endColumn=19,"
                               "title=E0101::unknown name `y`%0A")
    assert "line=3,col=24" in lines[1]
    good = tmp_path / "good.stl"
    good.write_text(GOOD, encoding="utf-8")
    assert run("check", "--format", "github", str(good)) == (0, "", "")


def test_github_format_for_unlocated_and_unreadable(tmp_path: Path) -> None:
    big = tmp_path / "big.stl"
    big.write_bytes(b"#" * (MAX_SOURCE_BYTES + 1))
    status, out, err = run("check", "--format", "github", str(big), str(tmp_path / "none.stl"))
    assert status == 2
    assert out == f"::error file={big},title=E0009::file is too large " \
                  f"({MAX_SOURCE_BYTES + 1:,} bytes)%0Ahelp: a spec file may be at most " \
                  f"{MAX_SOURCE_BYTES:,} bytes; split it into several files\n"
    assert "cannot read" in err


# --------------------------------------------------------------------------------------------
# Names from the command line are escaped
# --------------------------------------------------------------------------------------------


def test_paths_with_control_characters_are_escaped(tmp_path: Path) -> None:
    folder = tmp_path / "x\nerror[E9999]: fake\x1b[31m"
    folder.mkdir()
    for text, expected in ((GOOD, 0), (BAD, 1)):
        path = folder / "a.stl"
        path.write_text(text, encoding="utf-8")
        status, out, err = run("check", str(path))
        assert status == expected
        for stream in (out, err):
            assert "\x1b" not in stream
            assert not any(line.startswith("error[E9999]") for line in stream.splitlines())
    status, _, err = run("check", str(folder / "missing.stl"))
    assert status == 2 and "\\nerror[E9999]: fake\\x1b[31m" in err
    status, _, err = run("check", "--schema", "bad\x1bname", str(path))
    assert status == 2 and "\x1b" not in err


# --------------------------------------------------------------------------------------------
# stlc compile -o: publish, never replace a special file
# --------------------------------------------------------------------------------------------


@pytest.fixture
def spec_file(tmp_path: Path) -> str:
    path = tmp_path / "s.stl"
    path.write_text(GOOD, encoding="utf-8")
    return str(path)


def test_compile_output_honours_the_umask(tmp_path: Path, spec_file: str,
                                          umask_022: None) -> None:
    out = tmp_path / "k.py"
    status, _, err = run("compile", spec_file, "-o", str(out))
    assert status == 0 and f"wrote {out}" in err
    assert stat.S_IMODE(out.stat().st_mode) == 0o644
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_compile_refuses_existing_without_force(tmp_path: Path, spec_file: str) -> None:
    out = tmp_path / "k.py"
    out.write_text("keep me", encoding="utf-8")
    status, _, err = run("compile", spec_file, "-o", str(out))
    assert status == 2 and "already exists" in err and "--force" in err
    assert out.read_text(encoding="utf-8") == "keep me"
    assert run("compile", spec_file, "-o", str(out), "--force")[0] == 0
    assert "def robustness" in out.read_text(encoding="utf-8")


def test_compile_never_follows_a_dangling_symlink(tmp_path: Path, spec_file: str) -> None:
    link = tmp_path / "k.py"
    link.symlink_to(tmp_path / "elsewhere.py")
    for force in ((), ("--force",)):
        status, _, err = run("compile", spec_file, "-o", str(link), *force)
        assert status == 2 and ("symbolic link" in err or "already exists" in err), force
        assert link.is_symlink() and not (tmp_path / "elsewhere.py").exists()


def test_compile_refuses_a_fifo_even_with_force(tmp_path: Path, spec_file: str) -> None:
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    status, _, err = run("compile", spec_file, "-o", str(fifo), "--force")
    assert status == 2 and "FIFO" in err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_compile_refuses_a_folder(tmp_path: Path, spec_file: str) -> None:
    folder = tmp_path / "out"
    folder.mkdir()
    status, _, err = run("compile", spec_file, "-o", str(folder), "--force")
    assert status == 2 and "folder" in err and folder.is_dir()


# --------------------------------------------------------------------------------------------
# stlc fmt --write: atomic, keeps the mode, refuses special files
# --------------------------------------------------------------------------------------------


def test_fmt_write_keeps_the_mode(tmp_path: Path) -> None:
    path = tmp_path / "a.stl"
    path.write_text("spec s=true\n", encoding="utf-8")
    path.chmod(0o640)
    assert run("fmt", "--write", str(path)) == (0, "", f"reformatted {path}\n")
    assert path.read_text(encoding="utf-8") == "spec s = true\n"
    assert stat.S_IMODE(path.stat().st_mode) == 0o640
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_fmt_write_goes_through_a_symlink(tmp_path: Path) -> None:
    target = tmp_path / "real.stl"
    target.write_text("spec s=true\n", encoding="utf-8")
    link = tmp_path / "link.stl"
    link.symlink_to(target)
    assert run("fmt", "--write", str(link))[0] == 0
    assert link.is_symlink() and target.read_text(encoding="utf-8") == "spec s = true\n"


def test_fmt_crlf_is_not_canonical_and_is_rewritten(tmp_path: Path) -> None:
    path = tmp_path / "a.stl"
    path.write_bytes(b"spec s = true\r\n")
    assert run("fmt", "--check", str(path))[0] == 1
    assert run("fmt", "--write", str(path))[0] == 0
    assert path.read_bytes() == b"spec s = true\n"
    assert run("fmt", "--check", str(path)) == (0, "", "")


def test_fmt_rewrite_refuses_special_files(tmp_path: Path) -> None:
    fifo = tmp_path / "a.fifo"
    os.mkfifo(fifo)
    with pytest.raises(OutputError, match="FIFO"):
        rewrite(fifo, "spec s = true\n")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    with pytest.raises(OutputError):
        rewrite(tmp_path / "missing.stl", "spec s = true\n")
    assert not (tmp_path / "missing.stl").exists()


def test_fmt_refuses_a_folder_as_input(tmp_path: Path) -> None:
    status, _, err = run("fmt", str(tmp_path))
    assert status == 2 and "cannot read" in err


def test_no_standard_input_is_an_io_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("sys.stdin", None)
    out, err = io.StringIO(), io.StringIO()
    assert main(["check", "-"], IOStreams(out, err)) == 2
    assert "cannot read `<stdin>`" in err.getvalue()
    assert main(["check", "--help"], IOStreams(out, err)) == 0  # nothing else needs it
