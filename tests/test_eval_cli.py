"""`stlc eval`: results on good traces, and golden diagnostics for bad ones.

Each bad trace `tests/golden_eval/<CODE>-<slug>.<ext>` is evaluated against
`tests/golden_eval/spec.stl`; `<CODE>-<slug>.out` beside it is the exact stderr, run from the
repository root with `NO_COLOR=1` (and `--interpolation constant` when the slug ends in
`-dense`). Regenerate after an intended change of wording, then
review the diff:

    STLC_UPDATE_GOLDEN=1 .venv/bin/python -m pytest -q -p no:xdist tests/test_eval_cli.py
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
from cli_run import run_cli

import stlc
from stlc.loader import load

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden_eval"
CASES = sorted(p for p in GOLDEN.iterdir() if re.match(r"E\d{4}-", p.name)
               and p.suffix != ".out")
UPDATE = os.environ.get("STLC_UPDATE_GOLDEN") == "1"


@pytest.mark.parametrize("case", CASES, ids=lambda p: p.name)
def test_golden_trace_errors(case: Path, at_root: None) -> None:
    relative = case.relative_to(ROOT).as_posix()
    # a case named `...-dense.<ext>` is read in dense time (timestamps as they are)
    dense = ["--interpolation", "constant"] if case.stem.endswith("-dense") else []
    code, out, err = run_cli("eval", "tests/golden_eval/spec.stl", "--trace", relative, *dense)
    expected = case.with_name(case.stem + ".out")
    if UPDATE:
        expected.write_text(err, encoding="utf-8")
    assert expected.is_file(), f"missing {expected.name}; run with STLC_UPDATE_GOLDEN=1"
    assert err == expected.read_text(encoding="utf-8")
    assert code == 1 and out == ""
    assert f"error[{case.name[:5]}]" in err
    assert relative in err  # every diagnostic names the file


def test_every_trace_code_has_a_golden_case_and_a_page() -> None:
    source = (ROOT / "stlc" / "traces.py").read_text(encoding="utf-8")
    raised = set(re.findall(r"\"(E05\d\d)\"", source))
    cased = {p.name[:5] for p in CASES}
    pages = {p.stem for p in (ROOT / "docs" / "errors").glob("E05*.md")}
    assert raised == cased == pages


def test_demo_trace(at_root: None) -> None:
    code, out, err = run_cli("eval", "specs/cartpole.stl", "--trace",
                             "specs/traces/cartpole_demo.csv")
    assert code == 0, err
    name, value = out.strip().split(": ")
    assert name == "balance" and 0 < float(value) <= 0.1
    # The same number as the Python API on the same columns.
    rows = np.loadtxt(ROOT / "specs/traces/cartpole_demo.csv", delimiter=",", comments="#",
                      skiprows=2)
    kernel = stlc.compile(load(ROOT / "specs/cartpole.stl").spec())
    assert float(value) == float(kernel(rows))


def test_json_keeps_infinities_and_evaluates_every_spec(tmp_path: Path) -> None:
    spec = tmp_path / "two.stl"
    spec.write_text("signal x: float\nsignal b: bool\n"
                    "spec flag = always b\n"
                    "spec late = eventually[5, 9] (x > 0)\n"
                    "spec near = always[0, 1] (x < 1)\n")
    trace = tmp_path / "t.csv"
    trace.write_text("x,b\n0.5,true\n0.25,1\n2,1\n")
    code, out, err = run_cli("eval", str(spec), "--trace", str(trace), "--format", "json",
                             "--signal")
    assert code == 0, err
    data = json.loads(out)
    assert data["steps"] == 3 and list(data["specs"]) == ["flag", "late", "near"]
    assert data["specs"]["flag"]["robustness"] == "+inf"
    assert data["specs"]["late"]["robustness"] == "-inf"  # the window starts past the end
    assert data["specs"]["near"]["signal"] == [0.5, -1.0, -1.0]
    assert float(data["specs"]["flag"]["robustness"]) == math.inf
    code, out, _ = run_cli("eval", str(spec), "--trace", str(trace), "--spec", "near")
    assert code == 0 and out == "near: 0.5\n"
    code, out, _ = run_cli("eval", str(spec), "--trace", str(trace), "--signal")
    assert out.splitlines() == ["step,flag,late,near", "0,+inf,-inf,0.5", "1,+inf,-inf,-1.0",
                                "2,+inf,-inf,-1.0"]


def test_npz_and_unread_columns(tmp_path: Path) -> None:
    trace = tmp_path / "t.npz"
    rng = np.random.default_rng(0)
    x, theta = rng.normal(0, 0.05, 20), rng.normal(0, 0.1, 20)
    np.savez(trace, x=x, theta=theta)  # x_dot and theta_dot are not read: may be left out
    code, out, err = run_cli("eval", str(ROOT / "specs/cartpole.stl"), "--trace", str(trace),
                             "--format", "json")
    assert code == 0, err
    want = min(0.1 - np.abs(x).max(), math.radians(12) - np.abs(theta).max())
    assert json.loads(out)["specs"]["balance"]["robustness"] == pytest.approx(want, abs=0)


def test_usage_errors(tmp_path: Path) -> None:
    code, _, err = run_cli("eval", str(ROOT / "specs/cartpole.stl"), "--trace",
                           str(tmp_path / "none.csv"))
    assert code == 2 and "cannot read" in err
    code, _, err = run_cli("eval", str(ROOT / "specs/cartpole.stl"), "--trace",
                           str(ROOT / "specs/traces/cartpole_demo.csv"), "--spec", "nope")
    assert code == 2 and "no spec `nope`" in err
    code, _, err = run_cli("eval", str(ROOT / "specs/cartpole.stl"))
    assert code == 2


@pytest.mark.parametrize("dense", [False, True], ids=["discrete", "dense"])
def test_fail_on_violation_exits_1_naming_each_violated_spec(tmp_path: Path,
                                                             dense: bool) -> None:
    spec = tmp_path / "s.stl"
    spec.write_text("signal x: float\nspec low = always (x < 0.5)\n"
                    "spec high = eventually (x > 0.7)\n", encoding="utf-8")
    trace = tmp_path / "t.csv"
    trace.write_text("time,x\n0,0.1\n1,0.2\n2,0.3\n", encoding="utf-8")
    flags = ["--interpolation", "linear"] if dense else []
    code, out, err = run_cli("eval", str(spec), "--trace", str(trace), *flags)
    assert code == 0 and err == ""  # without the flag a violation is only a value
    code, out2, err = run_cli("eval", str(spec), "--trace", str(trace), *flags,
                              "--fail-on-violation")
    assert code == 1 and out2 == out  # the same results on stdout
    assert err.startswith("error: spec `high` is violated: robustness -0.")
    assert err.endswith(" at the first step (--fail-on-violation)\n") and err.count("\n") == 1
    trace.write_text("time,x\n0,0.1\n1,0.8\n2,0.3\n", encoding="utf-8")
    code, _, err = run_cli("eval", str(spec), "--trace", str(trace), "--spec", "low", *flags,
                           "--fail-on-violation")
    assert code == 1 and "`low` is violated" in err
    code, _, err = run_cli("eval", str(spec), "--trace", str(trace), *flags,
                           "--fail-on-violation", "--spec", "high")
    assert (code, err) == (0, "")
