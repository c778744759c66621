"""`stlc eval`: standard input, every `--format` on errors, NaN in JSON, quiet kernels, and the
examples of the E05xx pages run as traces.
"""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import pytest
from cli_run import run_cli

from stlc.cli import IOStreams, main
from stlc.diagnostics import StlError, to_json
from stlc.schema import Schema
from stlc.traces import read_trace

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "tests" / "golden_eval" / "spec.stl"
DEMO = ROOT / "specs" / "traces" / "cartpole_demo.csv"


def run_with_stdin(data: bytes, *argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    status = main(list(argv), IOStreams(out, err, stdin=io.BytesIO(data)))
    return status, out.getvalue(), err.getvalue()


def strict_json(text: str) -> Any:
    def refuse(name: str) -> None:
        raise AssertionError(f"bare {name} in JSON output")
    return json.loads(text, parse_constant=refuse)


def test_trace_from_stdin_gives_the_file_s_values() -> None:
    spec = str(ROOT / "specs" / "cartpole.stl")
    from_file = run_cli("eval", spec, "--trace", str(DEMO), "--format", "json", "--signal")
    code, out, err = run_with_stdin(DEMO.read_bytes(), "eval", spec, "--trace", "-",
                                    "--format", "json", "--signal")
    assert code == 0 and err == "" and from_file[0] == 0
    assert strict_json(out)["specs"] == strict_json(from_file[1])["specs"]
    assert strict_json(out)["trace"] == "-"


def test_stdin_errors_are_located_in_stdin(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NO_COLOR", "1")
    code, out, err = run_with_stdin(b"x,y,ok\n0.2,0.5,1\r\n0.2,abc,1\n", "eval", str(SPEC),
                                    "--trace", "-")
    assert code == 1 and out == ""
    assert " --> <stdin>:3:5\n" in err and "3 | 0.2,abc,1" in err
    assert err.endswith("<stdin>: 1 error\n")


def test_json_reports_trace_errors_as_check_does(tmp_path: Path) -> None:
    trace = tmp_path / "t.csv"
    trace.write_text("x,yy,ok\n0.2,0.5,1\n0.4,nan,0\n")
    code, out, err = run_cli("eval", str(SPEC), "--trace", str(trace), "--format", "json")
    assert (code, err) == (1, "")
    with pytest.raises(StlError) as info:
        read_trace(trace, Schema.from_signals("spec", {"x": "float", "y": "float",
                                                        "ok": "bool"}), {"x", "y", "ok"})
    assert strict_json(out) == [to_json(d) for d in info.value.diagnostics]
    assert [d["code"] for d in strict_json(out)] == ["E0502", "E0501"]


def test_json_reports_spec_errors_exactly_as_check_does(tmp_path: Path) -> None:
    spec = tmp_path / "bad.stl"
    spec.write_text("signal x: float\nspec s = always (y < 1)\n")
    trace = tmp_path / "t.csv"
    trace.write_text("x\n0\n")
    code, out, err = run_cli("eval", str(spec), "--trace", str(trace), "--format", "json")
    check = run_cli("check", str(spec), "--format", "json")
    assert (code, err) == (1, "") and check[0] == 1
    assert strict_json(out) == strict_json(check[1]) and strict_json(out)[0]["code"] == "E0101"


def test_github_annotations(tmp_path: Path) -> None:
    trace = tmp_path / "t.csv"
    trace.write_text("x,y,ok\n0.2,abc,1\n")
    code, out, err = run_cli("eval", str(SPEC), "--trace", str(trace), "--format", "github")
    assert (code, err) == (1, "")
    (line,) = out.splitlines()
    assert line.startswith(f"::error file={trace},line=2,col=5,endLine=2,endColumn=8,"
                           "title=E0504::row 1: `abc` is not a number")


NAN_SPEC = ("signal x: float\nsignal y: float\nspec s = always (x / y > 0)\n"
            "spec big = always (x * x > 0)\n")


def test_nan_from_spec_arithmetic_is_a_json_string_and_warns_nothing(tmp_path: Path) -> None:
    spec = tmp_path / "n.stl"
    spec.write_text(NAN_SPEC)
    trace = tmp_path / "t.csv"
    trace.write_text("x,y\n0,0\n1e200,0\n-1,0\n2,1\n")  # 0/0, 1e200/0, 1e200 * 1e200
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code, out, err = run_cli("eval", str(spec), "--trace", str(trace), "--format", "json",
                                 "--signal")
        text = run_cli("eval", str(spec), "--trace", str(trace), "--signal")
    assert (code, err) == (0, "") and caught == []
    entry = strict_json(out)["specs"]["s"]
    assert entry["robustness"] == "nan"
    assert entry["signal"][0] == "nan" and entry["signal"][3] == 2.0
    assert text[1].splitlines()[:2] == ["step,s,big", "0,nan,0.0"]


def test_no_warning_reaches_stderr_of_a_real_process(tmp_path: Path) -> None:
    spec = tmp_path / "n.stl"
    spec.write_text(NAN_SPEC)
    trace = tmp_path / "t.csv"
    trace.write_text("x,y\n0,0\n1e200,1\n")
    done = subprocess.run([sys.executable, "-m", "stlc.cli", "eval", str(spec), "--trace",
                           str(trace)], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path, check=False)
    assert (done.returncode, done.stdout, done.stderr) == (0, "s: nan\nbig: 0.0\n", "")


# --- the examples of the E05xx pages, run as traces ------------------------------------------

PAGES = sorted((ROOT / "docs" / "errors").glob("E05*.md"))


def _csv_block(text: str, heading: str) -> str | None:
    section = re.search(rf"^## {heading}\s*$(.*?)(?=^## |\Z)", text, re.MULTILINE | re.DOTALL)
    assert section is not None
    block = re.search(r"^```csv\n(.*?)^```", section[1], re.MULTILINE | re.DOTALL)
    return block[1] if block else None


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.stem)
def test_page_examples(page: Path, tmp_path: Path) -> None:
    text = page.read_text(encoding="utf-8")
    wrong, fixed = _csv_block(text, "Wrong"), _csv_block(text, "Fixed")
    if wrong is None or fixed is None:
        pytest.skip("the examples are not CSV traces")
    trace = tmp_path / "t.csv"
    trace.write_text(wrong)
    code, out, _ = run_cli("eval", str(SPEC), "--trace", str(trace), "--format", "json")
    assert code == 1 and page.stem in [d["code"] for d in strict_json(out)]
    trace.write_text(fixed)
    code, _, err = run_cli("eval", str(SPEC), "--trace", str(trace))
    assert code == 0, err
