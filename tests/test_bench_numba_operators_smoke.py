"""benchmarks/bench_numba_operators.py runs end to end on a short trace: every row is printed,
numba's values equal numpy's (the script exits otherwise), and the loops named are the ones
the numba backend documents (until on the tiled loop, the past operators on the staged one)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_numba_operators.py"


def test_bench_numba_operators_prints_every_row(capsys: pytest.CaptureFixture[str]) -> None:
    spec = importlib.util.spec_from_file_location("bench_numba_operators", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    assert module.main(["--steps", "3000"]) == 0
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ")[1]
            for line in capsys.readouterr().out.splitlines() if line.startswith("| ") and
            not line.startswith("| row")}
    assert set(rows) == set(module.ROWS)
    assert rows["W3 until[0,20]"] == "FusedSignal"
    assert rows["since[0,20]"] == "StagedSignal"
