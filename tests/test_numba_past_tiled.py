"""The past operators on the numba backend's tiled loop (`stlc.backends.numba_signal`): what
the plan-level pieces do that the property tests of tests/test_numba_until_past.py cannot
see from outside: shifts with finite fills both ways in time, the mirrored ranges of past
windows, the plans left to the staged loop, and buffers whose size does not grow with T.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import stlc
from stlc import ir, lower
from stlc.backends import numba_signal, numba_staged
from stlc.plan import schedule

pytest.importorskip("numba")


def kernel(text: str) -> stlc.Kernel:
    source = "signal x: float\nsignal y: float\nspec s = " + text + "\n"
    return stlc.compile(stlc.check(stlc.parse(source, "<test>")).spec("s"), "numba")


def test_finite_fill_shifts_forward_and_back() -> None:
    """x(t + 2) (0.5 past the end) and y(t - 3) (-1 before the start), min of the two, and
    the max of that over [t - 4, t]: built as IR (no lowering makes finite fills)."""
    x, y = ir.signal(0, "x"), ir.signal(1, "y")
    ahead = lower.shift(x, 2, 0.5)
    behind = lower.rev(lower.shift(lower.rev(y), 3, -1.0))
    both = lower.lattice("min", ahead, behind)
    root = ir.Op.make("add", (both, lower.rev(lower.window("winmax", lower.rev(both), 4))))
    loop = numba_signal.signal_source(schedule(root, at_zero=False), 2)
    assert loop is not None
    fused = numba_signal.FusedSignal(loop, 2, None, tile=1)
    rng = np.random.default_rng(5)
    for steps in (1, 2, 4, 9, 60):
        trace = rng.integers(-4, 5, size=(2, steps, 2)) / 4
        trace[0, steps // 2, 0] = math.nan
        xs, ys = trace[..., 0], trace[..., 1]
        a = np.full_like(xs, 0.5)
        a[:, :max(steps - 2, 0)] = xs[:, 2:]
        b = np.full_like(ys, -1.0)
        b[:, 3:] = ys[:, :max(steps - 3, 0)]
        m = np.minimum(a, b)
        want = m + np.stack([np.maximum.reduce(m[:, max(t - 4, 0): t + 1], axis=1)
                             for t in range(steps)], axis=1)
        for dtype in (np.float64, np.float32):
            got = fused(trace.astype(dtype))
            assert got.dtype == dtype
            np.testing.assert_array_equal(got, want.astype(dtype), err_msg=f"T={steps}")


def test_a_value_needed_in_both_times_is_left_to_the_staged_loop() -> None:
    x = ir.signal(0, "x")
    w = lower.window("winmin", x, 2)
    plan = schedule(ir.Op.make("min", (w, lower.rev(w))), at_zero=False)
    assert numba_signal.time_frames(plan) is None
    assert numba_signal.signal_source(plan, 1) is None
    assert numba_staged.staged_source(plan, 1) is not None


def test_past_windows_need_their_operands_back_in_time() -> None:
    """once[0,3] over eventually[0,2]: the result reads the past window over the tile, and
    that needs the future window from 3 steps before the tile's start (mirrored ranges);
    since[2,5] reads back 5 steps."""
    signal = kernel("once[0,3] eventually[0,2] (x > 0)")._signal
    assert isinstance(signal, numba_signal.FusedSignal)
    kinds = [(w.kind, w.past) for w in signal.loop.windows]
    assert kinds == [("max", True), ("max", False)]
    lo, ext = signal.ranges([4, 3], 1000)
    assert (lo, ext) == ([0, -3], [0, 0])
    since = kernel("(x > 0) since[2,5] (y > 0)")._signal
    assert any(w.kind == "until" and w.past for w in since.loop.windows)


@pytest.mark.parametrize("text", ["(x > 0) since[2,5] (y > 0)", "historically[1,6] (x > y)",
                                  "(x > 0) until[3,9] (y > 0.5)",
                                  "eventually[0,4] once[1,2] (x < y)"])
def test_bounded_past_buffers_do_not_grow_with_the_trace(text: str) -> None:
    k = kernel(text)
    reference = stlc.compile(k.spec)
    assert isinstance(k._signal, numba_signal.FusedSignal)
    k._signal.tile = 64
    sizes = set()
    for steps in (3000, 12000):
        trace = np.random.default_rng(steps).normal(size=(steps, 2))
        np.testing.assert_array_equal(k.signal(trace), reference.signal(trace))
        sizes |= {size for _, size in k._signal._pool._spare}
    assert len(sizes) == 1 and sizes.pop() < 3000


@pytest.mark.parametrize(("text", "carries"), [
    ("next (once[4,12] (y >= -(x / 0.5)))", False),  # a future shift over a past window
    ("always[2,5] once (x > 0)", True),  # a carried past window needed from step 2 on
    ("historically[2,5] always (x > 0)", True),  # a carried future one ending before T - 2
    ("once[3,inf] (x > y) and (x > 0) since (y > 0)", True),
    ("eventually[4,inf] (x > 0) or x > y", True),
    ("(x > 0) until (y > 0) and always[0,3] (y > x)", True)])
def test_unbounded_windows_carry_their_state_across_tiles(text: str, carries: bool) -> None:
    """Unbounded windows are scans whose state goes from tile to tile (forward for past
    ones, backward for future ones), with tiles of 1 step (4 x the reach) and more."""
    k = kernel(text)
    reference = stlc.compile(k.spec)
    signal = k._signal
    assert isinstance(signal, numba_signal.FusedSignal)
    assert any(signal.carried) == carries
    rng = np.random.default_rng(11)
    for tile in (1, 9, 65536):
        signal.tile = tile
        for steps in (1, 3, 8, 41, 130):
            batch = rng.integers(-4, 5, size=(2, steps, 2)) / 4
            batch[1, steps // 3, rng.integers(2)] = math.nan
            for dtype in (np.float64, np.float32):
                np.testing.assert_array_equal(signal(batch.astype(dtype)),
                                              reference.signal(batch.astype(dtype)),
                                              err_msg=f"tile {tile}, T={steps}")


def test_unbounded_windows_both_ways_are_left_to_the_staged_loop() -> None:
    """`always x and once y` would need a sweep each way: the staged loop computes it."""
    k = kernel("always (x > -0.5) and once (y > 0.5)")
    assert isinstance(k._signal, numba_staged.StagedSignal)
    trace = np.random.default_rng(2).integers(-4, 5, size=(3, 50, 2)) / 4
    np.testing.assert_array_equal(k.signal(trace), stlc.compile(k.spec).signal(trace))


def test_unbounded_buffers_do_not_grow_with_the_trace() -> None:
    k = kernel("once (x > 0) and (x > 0) since (y > 0.5)")
    k._signal.tile = 64
    for steps in (3000, 12000):
        trace = np.random.default_rng(steps).normal(size=(steps, 2))
        np.testing.assert_array_equal(k.signal(trace), stlc.compile(k.spec).signal(trace))
    assert {size for _, size in k._signal._pool._spare} == {65}
