"""Until, release and the past operators on the numba backend, against numpy and the floor.

Each row is one whole-signal spec over a (1, T, 2) float64 trace, each cell (row, T) measured
in a fresh process (`--cell`), so that one cell's kept buffers and page faults cannot lend
another its memory. In the cell: the kernel is compiled and warmed on a short trace, then
its first call at T is the memory measurement: the peak resident set (`VmHWM`, reset through
`/proc/self/clear_refs` just before) less the resident set before the call and less the
output (8 T bytes); then its values are checked equal to numpy's, then timed. Columns: which
numba loop took the plan (tiled `FusedSignal` or row-at-a-time `StagedSignal`), its time,
its ratio to the floor, ns a step, the peak extra memory in MB, and numpy's time and ratio.
Floor: `np.min` over the same array, as in benchmarks/bench_kernels.py, measured in the same
process. Times: median of the process CPU time over repeated calls, best of 3 rounds, so a
box shared with other jobs moves them less than wall time would.

usage: OMP_NUM_THREADS=1 python benchmarks/bench_numba_operators.py [--steps T[,T...]]
           [--only ROW]... [--numpy-up-to T]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

ROWS = {
    "W3 until[0,20]": "(x > 0) until[0,20] (y > 0.5)",
    "until[5,20]": "(x > 0) until[5,20] (y > 0.5)",
    "release[0,20]": "(x > 0) release[0,20] (y > 0.5)",
    "since[0,20]": "(x > 0) since[0,20] (y > 0.5)",
    "since[5,20]": "(x > 0) since[5,20] (y > 0.5)",
    "historically[0,20]": "historically[0,20] (x > 0)",
    "once": "once (y > 0.5)",
    "since": "(x > 0) since (y > 0.5)",
    "always and once": "always (x > -3) and once (y > 0.5)",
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


def _status_kb(field: str) -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"no {field} in /proc/self/status")


def peak_extra(call: Callable[[], Any], output_bytes: int) -> int:
    """Bytes the peak resident set grows by during one `call`, beyond `output_bytes`."""
    before = _status_kb("VmRSS")
    with open("/proc/self/clear_refs", "w") as refs:
        refs.write("5")  # VmHWM := VmRSS
    call()
    return max(_status_kb("VmHWM") * 1024 - before * 1024 - output_bytes, 0)


def cell(name: str, steps: int, numpy_up_to: int = NUMPY_UP_TO) -> dict[str, Any]:
    """One (row, T) measurement, in this process."""
    import stlc

    source = f"signal x: float\nsignal y: float\nspec s = {ROWS[name]}\n"
    spec = stlc.check(stlc.parse(source, "<bench>")).spec("s")
    fast, plain = stlc.compile(spec, "numba"), stlc.compile(spec)
    rng = np.random.default_rng(0)
    trace = rng.normal(size=(1, steps, 2))
    fast.signal(rng.normal(size=(1, 1000, 2)))  # compiled and warm before the measurement
    peak = peak_extra(lambda: fast.signal(trace), 8 * steps)
    if not np.array_equal(fast.signal(trace), plain.signal(trace), equal_nan=True):
        raise SystemExit(f"{name}: numba's values differ from numpy's at T = {steps}")
    floor = cpu_median(lambda: np.min(trace))
    t_fast = cpu_median(lambda: fast.signal(trace))
    t_plain = cpu_median(lambda: plain.signal(trace)) if steps <= numpy_up_to else float("nan")
    return {"loop": type(getattr(fast, "_signal", None)).__name__, "floor": floor,
            "numba": t_fast, "numpy": t_plain, "peak": peak}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", default="100000",
                        help="comma-separated trace lengths T (default 100000)")
    parser.add_argument("--only", action="append", choices=list(ROWS), metavar="ROW",
                        help="run only this row (repeatable); rows: " + ", ".join(ROWS))
    parser.add_argument("--numpy-up-to", type=float, default=NUMPY_UP_TO,
                        help=f"numpy's column only up to this T (default {NUMPY_UP_TO:.0e})")
    parser.add_argument("--cell", nargs=3, metavar=("ROW", "T", "UP_TO"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.cell:
        print(json.dumps(cell(args.cell[0], int(args.cell[1]), int(float(args.cell[2])))))
        return 0
    steps = [int(float(s)) for s in args.steps.split(",") if s]
    rows = args.only or list(ROWS)
    print("load before:", " ".join(f"{v:.2f}" for v in os.getloadavg()))
    found = importlib.util.find_spec("stlc")
    print("stlc from", found.origin if found else "?")
    for T in steps:
        print(f"\nT = {T:,}")
        print("| row | numba loop | numba | × floor | ns/step | peak extra MB | numpy | "
              "× floor | floor |")
        print("|---|---|---|---|---|---|---|---|---|")
        for name in rows:
            done = subprocess.run([sys.executable, __file__, "--cell", name, str(T),
                                   str(args.numpy_up_to)],
                                  capture_output=True, text=True, env=os.environ)
            if done.returncode != 0:
                sys.stderr.write(done.stdout + done.stderr)
                raise SystemExit(f"{name} at T = {T}: the cell failed")
            c = json.loads(done.stdout.strip().splitlines()[-1])
            floor = c["floor"]
            print(f"| {name} | {c['loop']} | {c['numba'] * 1e6:.0f} us | "
                  f"{c['numba'] / floor:.1f} | {c['numba'] / T * 1e9:.2f} | "
                  f"{c['peak'] / 2**20:.1f} | {c['numpy'] * 1e6:.0f} us | "
                  f"{c['numpy'] / floor:.1f} | {floor * 1e6:.1f} us |", flush=True)
    print("\nload after:", " ".join(f"{v:.2f}" for v in os.getloadavg()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
