"""One-sample pushes of one stream: the per-sample engine against the numpy engine and rtamt.

What goes in: nothing (`--steps`, `--rounds` to change the sizes). What comes out: a table on
stdout, µs a one-sample push for `historically[0, w] (x < 0.5) and once[0, w/2] (y > 0.2)` at
w = 10, 100, 1000 (issue 14's workload): `Monitor(spec)` (float64, the per-sample engine,
`stlc.monitor_scalar`), `Monitor(spec, batch=1)` (the numpy engine, which `Monitor(spec)`
was before), and rtamt's discrete-time online `update`, all in one run, the best of
`--rounds` by CPU time (`time.process_time`; the engines take turns within a round), with
`os.getloadavg()` before and after; every engine's values are checked equal to the offline
kernel's (rtamt's to 1e-12).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_monitor_scalar.py
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import stlc
from stlc.monitor import Monitor

TEXT = "historically[0, {w}] (x < 0.5) and once[0, {h}] (y > 0.2)"


def timed_pushes(push: Callable[[Any], Any], rows: list[Any]) -> tuple[float, list[Any]]:
    """µs a `push(row)` over `rows` (CPU time), and what each returned."""
    out = []
    start = time.process_time()
    for r in rows:
        out.append(push(r))
    return (time.process_time() - start) / len(rows) * 1e6, out


def row(w: int, steps: int, rounds: int) -> str:
    """The table row of window width w: µs a push, best of `rounds`; the three engines take
    turns within a round, so that they see the same load."""
    import rtamt

    text = TEXT.format(w=w, h=w // 2)
    spec = stlc.check(stlc.parse(f"signal x: float\nsignal y: float\nspec s = {text}")).spec("s")
    trace = np.random.default_rng(0).random((steps, 2))
    expected = stlc.compile(spec).signal(trace)
    few = steps // 10  # the slow ones: a tenth of the steps
    rows = [trace[t: t + 1] for t in range(steps)]
    batched = [trace[None, t: t + 1] for t in range(few)]
    pairs = [(t, [("x", x), ("y", y)]) for t, (x, y) in enumerate(trace[:few].tolist())]

    def scalar() -> tuple[float, list[Any]]:  # the first push builds the engine: untimed
        push = Monitor(spec).push
        head = push(rows[0])
        seconds, out = timed_pushes(push, rows[1:])
        return seconds, [head, *out]

    def vector() -> tuple[float, list[Any]]:
        push = Monitor(spec, batch=1).push
        head = push(batched[0])
        seconds, out = timed_pushes(push, batched[1:])
        return seconds, [head, *out]

    def online() -> tuple[float, list[Any]]:
        mon = rtamt.StlDiscreteTimeSpecification()
        mon.declare_var("x", "float")
        mon.declare_var("y", "float")
        mon.spec = text.replace(", ", ":")
        mon.parse()
        update, out = mon.update, []
        start = time.process_time()  # the same loop as `timed_pushes`, two arguments
        for t, pair in pairs:
            out.append(update(t, pair))
        return (time.process_time() - start) / len(pairs) * 1e6, out

    best = {name: float("inf") for name in ("scalar", "vector", "online")}
    for _ in range(rounds):
        for name, run in (("scalar", scalar), ("vector", vector), ("online", online)):
            seconds, out = run()
            best[name] = min(best[name], seconds)
            got = np.concatenate([np.ravel(v) for v in out])
            if name == "online":
                np.testing.assert_allclose(got, expected[:few], rtol=0, atol=1e-12)
            else:
                np.testing.assert_array_equal(got, expected[: got.shape[0]])
    a, b, c = best["scalar"], best["vector"], best["online"]
    return f"| {w} | {a:.2f} µs | {b:.1f} µs | {c:.1f} µs | {c / a:.1f}x |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    row(10, args.steps // 10, 1)  # a warm-up, not shown: the first run of a process is slow
    print(f"loadavg {os.getloadavg()}")
    print("| w | per-sample engine | numpy engine (batch=1) | rtamt update | rtamt / per-sample |")
    print("|---|---|---|---|---|")
    for w in (10, 100, 1000):
        print(row(w, args.steps, args.rounds))
    print(f"loadavg {os.getloadavg()}")


if __name__ == "__main__":
    main()
