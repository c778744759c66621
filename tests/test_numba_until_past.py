"""The numba backend's compiled whole signal of until, release and the past operators (the
tiled loop, `stlc.backends.numba_signal`, and the staged one it falls back on,
`stlc.backends.numba_staged`) computes the numpy backend's values.

Random formulas with until/release/since and historically/once/always/eventually/next over
bounded, unbounded, point and past-the-end intervals, on random traces with ties, NaN and
+-inf, float32 and float64, one trace or a batch (with two batch axes), as a C-ordered
array, a strided view and a mapping, tiles of 1 to 65536 steps (tiny ones so that tile
boundaries, past windows reaching back across them included, are exercised); and the
until kernel on its own against `stlc.backends.window.until` for every window length around
the block and trace sizes.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from formula_strategies import SCHEMA, states, traces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from temporal_nodes import Always, Eventually, Historically, Next, Once, Release, Since, Until

import stlc
from stlc import ast
from stlc.backends import numba_signal, numba_staged, numba_windows, window
from stlc.backends.numpy_backend import NumpyOps
from stlc.program import Spec

pytest.importorskip("numba")

# each example compiles three loops (float64 in both layouts, float32 on arrays), ~1-4 s
# each on a loaded box: few examples, small formulas
FEW = settings(max_examples=8, deadline=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

intervals = st.one_of(
    st.none(),
    st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(0, 4), st.integers(0, 12)),
    st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(20, 60), st.integers(0, 9)),
    st.builds(lambda lo: ast.Interval(lo, math.inf), st.integers(0, 3)))


def until_past_formulas() -> st.SearchStrategy[ast.Node]:
    """Formulas over states with at least one until, release, since or past window."""
    two = [Until, Release, Since]
    one = [Always, Eventually, Historically, Once]

    def extend(f: st.SearchStrategy[ast.Node]) -> st.SearchStrategy[ast.Node]:
        return st.one_of(
            *(st.builds(op, intervals, f, f) for op in two),
            *(st.builds(op, intervals, f) for op in one),
            st.builds(Next, f), st.builds(ast.Not, f), st.builds(ast.And, f, f),
            st.builds(ast.Or, f, f))

    head = st.one_of(*(st.builds(op, intervals, states(), states()) for op in two),
                     st.builds(Historically, intervals, states()),
                     st.builds(Once, intervals, states()))
    return st.recursive(head, extend, max_leaves=3)


def spec(formula: ast.Node) -> Spec:
    return Spec("prop", formula, SCHEMA)


def unbounded_both_ways(formula: ast.Node) -> bool:
    """Whether the formula has an unbounded future and an unbounded past operator: the plans
    the tiled loop leaves to the staged one (one sweep cannot carry both scans)."""
    found: set[str] = set()

    def walk(node: ast.Node) -> None:
        if isinstance(node, ast.Temporal | ast.BinaryTemporal) and node.op.interval == "window" \
                and (node.interval is None or node.interval.hi == math.inf):
            found.add(str(node.op.direction))
        for field in dataclasses.fields(node):  # type: ignore[arg-type]
            child = getattr(node, field.name)
            if isinstance(child, ast.Node):
                walk(child)

    walk(formula)
    return found == {"past", "future"}


def same(got: np.ndarray, want: np.ndarray, what: str = "") -> None:
    np.testing.assert_array_equal(np.asarray(got), np.asarray(want), err_msg=what)


@FEW
@given(until_past_formulas(), st.sampled_from([1, 2, 3, 7, 22, 61, 130]),
       st.sampled_from([1, 3]), st.sampled_from([1, 5, 16, 65536]), st.data())
def test_until_and_past_signals_equal_numpy(formula: ast.Node, steps: int, rows: int,
                                            tile: int, data: st.DataObject) -> None:
    k_np, k_nb = stlc.compile(spec(formula)), stlc.compile(spec(formula), "numba")
    if isinstance(k_nb._signal, numba_staged.StagedSignal):
        assert unbounded_both_ways(formula)
    else:
        assert isinstance(k_nb._signal, numba_signal.FusedSignal)
        k_nb._signal.tile = tile
    batch = np.stack([data.draw(traces(steps)) for _ in range(rows)])
    for value in data.draw(st.lists(st.sampled_from([math.nan, math.inf, -math.inf]),
                                    max_size=3)):
        batch[data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, steps - 1)),
              data.draw(st.integers(0, 1))] = value
    for dtype in (np.float64, np.float32):
        typed = batch.astype(dtype)
        want = k_np.signal(typed)
        got = k_nb.signal(typed)
        assert got.dtype == dtype
        same(got, want, f"array {dtype.__name__}")
        same(k_nb.signal(typed[0]), want[0], "one trace")
    mapping = {n: batch[..., i] for i, n in enumerate(SCHEMA.names)}  # the columns apart
    same(k_nb.signal(mapping), k_np.signal(batch), "mapping")
    flipped = batch[:, ::-1]  # strided: the columns as views
    same(k_nb.signal(flipped), k_np.signal(flipped), "strided")
    two_axes = np.stack([batch, -batch])  # (2, rows, T, 3)
    same(k_nb.signal(two_axes), k_np.signal(two_axes), "two batch axes")


def zero_based_until_formulas() -> st.SearchStrategy[ast.Node]:
    """Formulas over states with until/release over [0, b] or [0, inf) (no reversal), under
    and over future windows: the plans the tiled loop takes."""
    zero = st.one_of(st.none(), st.just(ast.Interval(0, math.inf)),
                     st.builds(lambda w: ast.Interval(0, w), st.integers(0, 12)),
                     st.builds(lambda w: ast.Interval(0, w), st.integers(20, 70)))

    def extend(f: st.SearchStrategy[ast.Node]) -> st.SearchStrategy[ast.Node]:
        return st.one_of(st.builds(Until, zero, f, f), st.builds(Release, zero, f, f),
                         st.builds(Always, intervals, f),
                         st.builds(Eventually, intervals, f), st.builds(Next, f),
                         st.builds(ast.Not, f), st.builds(ast.And, f, f))

    head = st.one_of(st.builds(Until, zero, states(), states()),
                     st.builds(Release, zero, states(), states()))
    return st.recursive(head, extend, max_leaves=3)


@settings(FEW, max_examples=6)
@given(zero_based_until_formulas(), st.sampled_from([1, 2, 7, 40, 97, 250]),
       st.sampled_from([1, 3]), st.sampled_from([1, 5, 16, 1000]), st.data())
def test_tiled_until_equals_numpy(formula: ast.Node, steps: int, rows: int, tile: int,
                                  data: st.DataObject) -> None:
    """Until on the tiled loop, across tile boundaries (small tiles) and windows that run
    past the end, with NaN, +-inf and float32."""
    k_np, k_nb = stlc.compile(spec(formula)), stlc.compile(spec(formula), "numba")
    if isinstance(k_nb._signal, numba_staged.StagedSignal):
        assert unbounded_both_ways(formula)
    else:
        assert isinstance(k_nb._signal, numba_signal.FusedSignal)
        k_nb._signal.tile = tile
    batch = np.stack([data.draw(traces(steps)) for _ in range(rows)])
    for value in data.draw(st.lists(st.sampled_from([math.nan, math.inf, -math.inf]),
                                    max_size=3)):
        batch[data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, steps - 1)),
              data.draw(st.integers(0, 1))] = value
    same(k_nb.signal(batch), k_np.signal(batch), "float64")
    f32 = batch.astype(np.float32)
    same(k_nb.signal(f32), k_np.signal(f32), "float32")
    mapping = {n: batch[..., i] for i, n in enumerate(SCHEMA.names)}
    same(k_nb.signal(mapping), k_np.signal(batch), "mapping")


def test_until_and_past_specs_take_the_compiled_loops() -> None:
    def kernel(text: str) -> stlc.Kernel:
        source = "signal x: float\nsignal y: float\nspec s = " + text + "\n"
        return stlc.compile(stlc.check(stlc.parse(source, "<test>")).spec("s"), "numba")

    tiled = ["(x > 0) until[0,20] (y > 0.5)", "(x > 0) until (y > 0.5)",
             "(x > 0) release[0,5] (y > 0.5)", "(x > 0) release (y > 0.5)",
             "always[0,100] (x < 0.5)", "eventually[0,9] ((x > 0) until[0,3] (y > x))",
             "(x > 0) until[3,9] (y > 0.5)", "(x > 0) release[1,5] (y > 0.5)",
             "historically[0,3] (x > 0)", "once (x > y)", "once[2,7] (x > 0)",
             "always[0,3] (x > 0) since[2,5] (y > 0)", "(x > 0) since (y > 0)",
             "eventually[0,4] historically[1,2] (x < y)", "always (x > 0) and once[0,9] (y > 0)",
             "once (x > 0) and always[0,9] (y > 0)"]
    for text in tiled:
        assert isinstance(kernel(text)._signal, numba_signal.FusedSignal), text
    for text in ("always (x > 0) and once (y > 0)", "(x > 0) since (y > 0) or eventually (x > 1)"):
        assert isinstance(kernel(text)._signal, numba_staged.StagedSignal), text  # both ways
    for text in ("(x > 0.125) until[0,3] (y > 0)", "(x > 0.125) since[0,3] (y > 0)"):
        assert "0.125" not in kernel(text)._signal.source  # constants travel in `k`


def test_staged_loop_equals_numpy() -> None:
    """The row-at-a-time loop, which the tiled one now leaves nothing to in a lowered spec,
    still computes numpy's values where it is built (every form, both dtypes)."""
    text = ("(x > 0) since[1,4] (y > 0) and once[2,6] (x > y) or "
            "((x > 0) until[2,5] (y > x))")
    source = "signal x: float\nsignal y: float\nsignal b: bool\nspec s = " + text + "\n"
    s = stlc.check(stlc.parse(source, "<test>")).spec("s")
    k_np, k_nb = stlc.compile(s), stlc.compile(s, "numba")
    plan = k_nb.signal_plan
    loop = numba_staged.staged_source(plan, 3)
    assert loop is not None
    staged = numba_staged.StagedSignal(loop, 3, k_np.signal)
    rng = np.random.default_rng(3)
    batch = rng.integers(-4, 5, size=(2, 57, 3)) / 4
    batch[1, 20, 0], batch[0, 3, 1] = math.nan, math.inf
    for dtype in (np.float64, np.float32):
        same(staged(batch.astype(dtype)), k_np.signal(batch.astype(dtype)), dtype.__name__)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_until_kernel_equals_window_until(dtype: type) -> None:
    """Every window length around the block size and the trace length, both kernels."""
    kernels = numba_windows.untils()
    rng = np.random.default_rng(7)
    ops = NumpyOps()
    for steps in (*range(1, 14), 40, 97):
        for w in sorted({0, 1, 2, 3, 5, 8, steps - 2, steps - 1, steps, steps + 3, math.inf}):
            if w < 0:
                continue
            f = (rng.integers(-3, 4, size=steps) / 2).astype(dtype)
            g = (rng.integers(-3, 4, size=steps) / 2).astype(dtype)
            length = int(w) + 1 if w <= steps - 1 else steps + 1
            for name, nan in (("UNTIL", False), ("UNTIL_NAN", True)):
                if nan:
                    f[rng.integers(steps)] = math.nan
                    g[rng.integers(steps)] = math.nan
                out, scratch = np.empty(steps, dtype), np.empty(steps, dtype)
                kernels[name](f, g, steps, length, out, scratch, dtype(-math.inf))
                same(out, window.until(ops, f, g, w), f"{name} T={steps} w={w}")
