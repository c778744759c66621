"""Smoke test of benchmarks/bench_monitor_scalar.py: a tiny run of each width's row, whose
every engine's values must equal the offline kernel's (rtamt's to 1e-12). No timings asserted.
"""

from __future__ import annotations

import pytest
from shared_helpers import load_benchmark

pytest.importorskip("rtamt")
bench_monitor_scalar = load_benchmark("bench_monitor_scalar")


@pytest.mark.parametrize("w", [10, 100])
def test_a_row_checks_every_engine_against_the_kernel(w: int) -> None:
    row = bench_monitor_scalar.row(w, steps=3 * w, rounds=1)
    assert row.startswith(f"| {w} | ") and row.count("µs") == 3
