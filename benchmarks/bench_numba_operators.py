"""Until, release and the past operators on the numba backend, against numpy and the floor.

Each row is one whole-signal spec over a (1, T, 2) float64 trace; the numba kernel's values
are checked equal to numpy's before timing. Columns: which numba loop took the plan (tiled
`FusedSignal` or row-at-a-time `StagedSignal`), its time, its ratio to the floor, ns a step,
the peak extra memory of one call beyond the output (tracemalloc: numpy arrays, including the
staged loop's buffers, report their allocations to it), and numpy's time and ratio.
Floor: `np.min` over the same array, as in benchmarks/bench_kernels.py. Times: median of the
process CPU time over repeated calls, best of 3 rounds, so a box shared with other jobs moves
them less than wall time would.

usage: OMP_NUM_THREADS=1 python benchmarks/bench_numba_operators.py [--steps T[,T...]]
"""

from __future__ import annotations

import argparse
import os
import time
import tracemalloc
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

import stlc

ROWS = {
    "W3 until[0,20]": "(x > 0) until[0,20] (y > 0.5)",
    "until[5,20]": "(x > 0) until[5,20] (y > 0.5)",
    "since[0,20]": "(x > 0) since[0,20] (y > 0.5)",
    "historically[0,20]": "historically[0,20] (x > 0)",
    "once": "once (y > 0.5)",
    "release[0,20]": "(x > 0) release[0,20] (y > 0.5)",
}
NUMPY_UP_TO = 1_000_000
"""numpy's column is skipped above this many steps (its op table is slow and memory-hungry)."""


def cpu_median(call: Callable[[], Any], budget: float = 0.4) -> float:
    call()
    best = float("inf")
    for _ in range(3):
        times: list[float] = []
        end = time.process_time() + budget
        while time.process_time() < end or len(times) < 5:
            t0 = time.process_time()
            call()
            times.append(time.process_time() - t0)
        best = min(best, float(np.median(times)))
    return best


def peak_extra(call: Callable[[], Any], output_bytes: int) -> int:
    call()
    tracemalloc.start()
    call()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return max(peak - output_bytes, 0)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", default="100000",
                        help="comma-separated trace lengths T (default 100000)")
    args = parser.parse_args(argv)
    steps = [int(float(s)) for s in args.steps.split(",") if s]
    print("load before:", " ".join(f"{v:.2f}" for v in os.getloadavg()))
    source = "signal x: float\nsignal y: float\n" + "".join(
        f"spec s{i} = {text}\n" for i, text in enumerate(ROWS.values()))
    program = stlc.check(stlc.parse(source, "<bench>"))
    rng = np.random.default_rng(0)
    for T in steps:
        trace = rng.normal(size=(1, T, 2))
        floor = cpu_median(lambda trace=trace: np.min(trace))
        print(f"\nT = {T:,}, floor {floor * 1e6:.1f} us")
        print("| row | numba loop | numba | × floor | ns/step | peak extra MB | numpy | × floor |")
        print("|---|---|---|---|---|---|---|---|")
        for i, name in enumerate(ROWS):
            fast = stlc.compile(program.spec(f"s{i}"), "numba")
            plain = stlc.compile(program.spec(f"s{i}"))
            if not np.array_equal(fast.signal(trace), plain.signal(trace), equal_nan=True):
                raise SystemExit(f"{name}: numba's values differ from numpy's")
            t_fast = cpu_median(lambda k=fast, trace=trace: k.signal(trace))
            t_plain = (cpu_median(lambda k=plain, trace=trace: k.signal(trace))
                       if T <= NUMPY_UP_TO else float("nan"))
            peak = peak_extra(lambda k=fast, trace=trace: k.signal(trace), 8 * T) / 2**20
            loop = type(getattr(fast, "_signal", None)).__name__
            print(f"| {name} | {loop} | {t_fast * 1e6:.0f} us | {t_fast / floor:.1f} | "
                  f"{t_fast / T * 1e9:.2f} | {peak:.1f} | {t_plain * 1e6:.0f} us | "
                  f"{t_plain / floor:.1f} |")
    print("\nload after:", " ".join(f"{v:.2f}" for v in os.getloadavg()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
