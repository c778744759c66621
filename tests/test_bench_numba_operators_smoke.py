"""benchmarks/bench_numba_operators.py runs end to end on a short trace: the rows asked for are
printed, each from its own process, with numba's values equal to numpy's (a cell exits
otherwise), a peak memory column, and the loop the numba backend documents (the tiled one,
for until and the past operators alike)."""

from __future__ import annotations

import pytest
from shared_helpers import load_benchmark

pytest.importorskip("numba")



def test_bench_numba_operators_prints_the_rows_asked(capsys: pytest.CaptureFixture[str]) -> None:
    module = load_benchmark("bench_numba_operators")
    asked = ["W3 until[0,20]", "since[0,20]", "once"]
    argv = ["--steps", "3000"] + [arg for row in asked for arg in ("--only", row)]
    assert module.main(argv) == 0
    cells = {line.split(" | ")[0].lstrip("| "): line.split(" | ")[1:]
             for line in capsys.readouterr().out.splitlines() if line.startswith("| ") and
             not line.startswith("| row")}
    assert list(cells) == asked
    for name in asked:
        assert cells[name][0] == "FusedSignal", name
        assert float(cells[name][4]) >= 0.0  # peak extra MB
