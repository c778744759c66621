"""One-sample pushes of one stream: the per-sample engine against the numpy engine and rtamt.

What goes in: nothing (`--steps`, `--rounds` to change the sizes). What comes out: a table on
stdout, µs a one-sample push for `historically[0, w] (x < 0.5) and once[0, w/2] (y > 0.2)` at
w = 10, 100, 1000 (issue 14's workload): `Monitor(spec)` (float64, the per-sample engine,
`stlc.monitor_scalar`), `Monitor(spec, batch=1)` (the numpy engine, which `Monitor(spec)`
was before), and rtamt's discrete-time online `update`, all in one run, the best of
`--rounds` by CPU time (`time.process_time`), with `os.getloadavg()` before and after; every
engine's values are checked equal to the offline kernel's (rtamt's to 1e-12).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_monitor_scalar.py
"""

from __future__ import annotations

import argparse
import functools
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import stlc
from stlc.monitor import Monitor

TEXT = "historically[0, {w}] (x < 0.5) and once[0, {h}] (y > 0.2)"


def best_per_push(run: Callable[[], list[Any]], steps: int,
                  rounds: int) -> tuple[float, np.ndarray]:
    """Best µs a push of `rounds` runs of `run` (each `steps` pushes, the monitor made
    untimed: `run` returns the timed pushes' raw results), and their values."""
    best, values = float("inf"), np.empty(0)
    for _ in range(rounds):
        pushes = run()
        start = time.process_time()
        out = [push() for push in pushes]
        best = min(best, (time.process_time() - start) / steps * 1e6)
        values = np.concatenate([np.ravel(v) for v in out])
    return best, values


def row(w: int, steps: int, rounds: int) -> str:
    """The table row of window width w."""
    import rtamt

    text = TEXT.format(w=w, h=w // 2)
    spec = stlc.check(stlc.parse(f"signal x: float\nsignal y: float\nspec s = {text}")).spec("s")
    trace = np.random.default_rng(0).random((steps, 2))
    expected = stlc.compile(spec).signal(trace)
    rows = [trace[t: t + 1] for t in range(steps)]
    few = steps // 10  # the slow ones: a tenth of the steps
    batched = [trace[None, t: t + 1] for t in range(few)]
    pairs = [[("x", x), ("y", y)] for x, y in trace[:few].tolist()]

    def scalar() -> list[Any]:
        push = Monitor(spec).push
        return [functools.partial(push, r) for r in rows]

    def vector() -> list[Any]:
        push = Monitor(spec, batch=1).push
        return [functools.partial(push, r) for r in batched]

    def online() -> list[Any]:
        mon = rtamt.StlDiscreteTimeSpecification()
        mon.declare_var("x", "float")
        mon.declare_var("y", "float")
        mon.spec = text.replace(", ", ":")
        mon.parse()
        return [functools.partial(mon.update, t, pair) for t, pair in enumerate(pairs)]

    a, got = best_per_push(scalar, steps, rounds)
    np.testing.assert_array_equal(got, expected)
    b, got = best_per_push(vector, few, max(1, rounds // 2))
    np.testing.assert_array_equal(got, expected[:few])
    c, got = best_per_push(online, few, max(1, rounds // 2))
    np.testing.assert_allclose(got, expected[:few], rtol=0, atol=1e-12)
    return f"| {w} | {a:.2f} µs | {b:.1f} µs | {c:.1f} µs | {c / a:.1f}x |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    print(f"loadavg {os.getloadavg()}")
    print("| w | per-sample engine | numpy engine (batch=1) | rtamt update | rtamt / per-sample |")
    print("|---|---|---|---|---|")
    for w in (10, 100, 1000):
        print(row(w, args.steps, args.rounds))
    print(f"loadavg {os.getloadavg()}")


if __name__ == "__main__":
    main()
