"""The streaming monitor (`stlc.monitor`) against the offline numpy kernel.

Whatever the cuts between pushes, what `push` and `close` return, concatenated, must equal
`stlc.compile(spec).signal(trace)` of the whole trace (NaN and +-inf included); each value
comes `delay` samples after its step; and the state stays bounded on a long stream.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from formula_strategies import SCHEMA, expressions, traces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import stlc
from stlc import ast, ir
from stlc.backends import window
from stlc.monitor import Monitor, monitor
from stlc.program import Spec

bounded = st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(0, 6),
                    st.integers(0, 9))
long_bounded = st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(20, 40),
                         st.integers(0, 40))
future_intervals = st.one_of(bounded, long_bounded)
past_intervals = st.one_of(st.none(), bounded, long_bounded,
                           st.builds(lambda lo: ast.Interval(lo, math.inf), st.integers(0, 6)))


def supported_formulas(*, past_only: bool = False) -> st.SearchStrategy[ast.Node]:
    """Formulas over every operator the monitor supports: connectives, bounded `always` /
    `eventually`, `next`, and the past operators over any interval."""
    expr = expressions()
    compare = st.builds(ast.Compare, st.sampled_from(["<", "<=", ">", ">="]), expr, expr)
    atoms = st.one_of(compare, compare, st.builds(ast.BoolConst, st.booleans()),
                      st.just(ast.Name("b")))

    def extend(f: st.SearchStrategy[ast.Node]) -> st.SearchStrategy[ast.Node]:
        temporal = [
            st.builds(ast.Historically, past_intervals, f),
            st.builds(ast.Once, past_intervals, f),
            st.builds(ast.Since, past_intervals, f, f),
        ]
        if not past_only:
            temporal += [st.builds(ast.Always, future_intervals, f),
                         st.builds(ast.Eventually, future_intervals, f),
                         st.builds(ast.Next, f)]
        return st.one_of(st.builds(ast.Not, f), st.builds(ast.And, f, f),
                         st.builds(ast.Or, f, f), st.builds(ast.Implies, f, f),
                         st.builds(ast.Iff, f, f), *temporal, *temporal)

    return st.recursive(atoms, extend, max_leaves=6)


@st.composite
def special_traces(draw: st.DrawFn) -> np.ndarray:
    """`traces()` with NaN, +inf and -inf put into x and y at random steps."""
    trace = draw(traces())
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    for value in (math.nan, math.inf, -math.inf):
        hit = rng.random((trace.shape[0], 2)) < draw(st.sampled_from([0.0, 0.05, 0.2]))
        trace[:, :2][hit] = value
    return trace


def spec_of(formula: ast.Node) -> Spec:
    return Spec("prop", formula, SCHEMA)


def offline(spec: Spec, trace: np.ndarray) -> np.ndarray:
    """`Kernel.signal(trace)`, except where a `since` window is longer than the trace.

    There the offline `until` (under the time reversal) reads f(0) at every step but the last
    one (`window.until` pads only windows that run past the end, and for w >= T - 1 its
    window at the first reversed step is the whole trace, unpadded), and the monitor, which
    cannot know which step is the last, reads it at every step. For those specs the expected
    signal is the kernel's with `until` computed on the trace padded by one identity step,
    which reads f(0) wherever the window is clipped (docs/monitor.md).
    """
    kernel = stlc.compile(spec)
    steps = trace.shape[-2]
    if not any(n.kind == "until" and float(n.arg[0]) > steps - 1 for n in ir.nodes(kernel.ir)):
        return np.asarray(kernel.signal(trace))
    original = window.PRIMITIVES["until"]

    def padded(ops: object, f: np.ndarray, g: np.ndarray, w: float) -> np.ndarray:
        f = np.concatenate([f, np.full((*f.shape[:-1], 1), math.inf, dtype=f.dtype)], -1)
        g = np.concatenate([g, np.full((*g.shape[:-1], 1), -math.inf, dtype=g.dtype)], -1)
        return np.asarray(original(ops, f, g, w))[..., :-1]

    window.PRIMITIVES["until"] = padded
    try:
        return np.asarray(stlc.compile(spec).signal(trace))
    finally:
        window.PRIMITIVES["until"] = original


def streamed(mon: Monitor, trace: np.ndarray, cuts: list[int]) -> np.ndarray:
    """Push `trace` cut at `cuts` (steps, along the time axis), then close."""
    parts = np.split(trace, sorted(cuts), axis=-2)
    out = [mon.push(part) for part in parts] + [mon.close()]
    return np.concatenate(out, axis=-1)


def cut_points(trace_steps: int) -> st.SearchStrategy[list[int]]:
    return st.lists(st.integers(0, trace_steps), max_size=6)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formula=supported_formulas(), trace=special_traces(), data=st.data())
def test_any_cuts_give_the_offline_signal(formula: ast.Node, trace: np.ndarray,
                                          data: st.DataObject) -> None:
    spec = spec_of(formula)
    cuts = data.draw(cut_points(trace.shape[0]))
    expected = offline(spec, trace)
    mon = Monitor(spec)
    np.testing.assert_array_equal(streamed(mon, trace, cuts), expected)
    assert mon.emitted == trace.shape[0]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formula=supported_formulas(), trace=special_traces())
def test_one_sample_at_a_time_each_value_after_the_delay(formula: ast.Node,
                                                         trace: np.ndarray) -> None:
    spec = spec_of(formula)
    expected = offline(spec, trace)
    mon = Monitor(spec)
    got = []
    for t in range(trace.shape[0]):
        got.append(mon.push(trace[t: t + 1]))
        assert mon.emitted == max(0, t + 1 - mon.delay)  # step t - delay is final now
    got.append(mon.close())
    np.testing.assert_array_equal(np.concatenate(got), expected)


def test_a_past_shift_absorbs_the_delay_it_shifts() -> None:
    # once[3, 5] (eventually[0, 2] x > 0) at t reads x up to t - 3 + 2: final at t.
    inner = ast.Eventually(ast.Interval(0, 2), ast.Compare(">", ast.Name("x"), ast.Num(0.0)))
    assert Monitor(spec_of(ast.Once(ast.Interval(3, 5), inner))).delay == 0
    assert Monitor(spec_of(ast.Once(ast.Interval(1, 5), inner))).delay == 1


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formula=supported_formulas(past_only=True), trace=special_traces())
def test_past_only_specs_have_no_delay(formula: ast.Node, trace: np.ndarray) -> None:
    mon = Monitor(spec_of(formula))
    assert mon.delay == 0
    expected = offline(mon.spec, trace)
    for t in range(trace.shape[0]):
        np.testing.assert_array_equal(mon.push(trace[t: t + 1]), expected[t: t + 1])
    assert mon.close().shape == (0,)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formula=supported_formulas(), data=st.data())
def test_batched_streams_and_float32(formula: ast.Node, data: st.DataObject) -> None:
    batch = np.stack([data.draw(traces(13)) for _ in range(3)]).astype(np.float32)
    batch[0, 3, 0] = math.nan
    spec = spec_of(formula)
    expected = offline(spec, batch)
    mon = monitor(spec, batch=3)
    got = streamed(mon, batch, data.draw(cut_points(13)))
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got, expected)


def test_the_one_step_where_the_offline_kernel_reads_less() -> None:
    # (x > -1) since b on two steps, x(0) NaN: at t = 1 the definition reads f(1) and g(0..1)
    # only; the offline kernel gives that number, the monitor NaN (it reads f(0) too, as the
    # offline kernel itself does at t = 0, and at every t < T - 1 of a longer trace).
    spec = spec_of(ast.Since(None, ast.Compare(">", ast.Name("x"), ast.Num(-1.0)),
                             ast.Name("b")))
    trace = np.array([[math.nan, 0.0, 1.0], [0.5, 0.0, 0.0]])
    np.testing.assert_array_equal(stlc.compile(spec).signal(trace), [math.nan, 1.5])
    mon = Monitor(spec)
    np.testing.assert_array_equal(streamed(mon, trace, [1]), [math.nan, math.nan])
    np.testing.assert_array_equal(offline(spec, trace), [math.nan, math.nan])


def test_samples_by_name() -> None:
    spec = spec_of(ast.Always(ast.Interval(0, 2), ast.Compare("<", ast.Name("x"),
                                                              ast.Name("y"))))
    trace = np.array([[0.0, 1.0, 0.0], [2.0, 1.0, 1.0], [0.0, 3.0, 0.0], [1.0, 1.5, 1.0]])
    mon = Monitor(spec)
    first = mon.push({"x": trace[:3, 0], "y": trace[:3, 1], "b": trace[:3, 2]})
    rest = mon.close()
    np.testing.assert_array_equal(np.concatenate([first, rest]),
                                  stlc.compile(spec).signal(trace[:3]))
    assert mon.delay == 2 and first.shape == (1,)


@pytest.mark.parametrize(("formula", "operator"), [
    (ast.Until(None, ast.Name("b"), ast.Name("b")), "until"),
    (ast.Release(ast.Interval(0, 3), ast.Name("b"), ast.Name("b")), "until"),
    (ast.Always(None, ast.Name("b")), "always"),
    (ast.Eventually(ast.Interval(2, math.inf), ast.Name("b")), "eventually"),
    (ast.Historically(None, ast.Always(None, ast.Name("b"))), "always"),
])
def test_unsupported_operators_are_refused_by_name(formula: ast.Node, operator: str) -> None:
    with pytest.raises(NotImplementedError, match=f"`{operator}"):
        Monitor(spec_of(formula))


def test_misuse_is_an_error() -> None:
    mon = Monitor(spec_of(ast.Historically(None, ast.Name("b"))))
    with pytest.raises(ValueError, match="at least one sample"):
        mon.close()
    with pytest.raises(ValueError, match="shape"):
        mon.push(np.zeros((4, 2)))
    mon.push(np.zeros((4, 3)))
    mon.close()
    with pytest.raises(ValueError, match="closed"):
        mon.push(np.zeros((1, 3)))


def test_a_long_stream_keeps_the_state_bounded() -> None:
    x, y = ast.Name("x"), ast.Name("y")
    formula = ast.And(
        ast.Always(ast.Interval(3, 100), ast.Compare("<", x, ast.Num(0.5))),
        ast.Or(ast.Historically(ast.Interval(0, 50), ast.Compare(">", y, ast.Num(-1.0))),
               ast.Eventually(ast.Interval(0, 7), ast.Next(ast.Compare(">", x, y)))))
    spec = spec_of(formula)
    rng = np.random.default_rng(1)
    steps, chunk = 1_000_000, 10_000
    trace = rng.normal(size=(steps, 3))
    trace[rng.random(steps) < 1e-4, 0] = math.nan
    mon = Monitor(spec)
    assert mon.delay == 100
    held = []
    out = []
    for start in range(0, steps, chunk):
        out.append(mon.push(trace[start: start + chunk]))
        held.append(mon.buffered)
    out.append(mon.close())
    # Constant in the length of the stream: the windows' blocks and the alignment of
    # operands with different delays, never a chunk or the trace.
    assert max(held) <= 2 * (101 + 51 + 8) + 3 + 2 * 100
    assert held[-1] == held[len(held) // 2]
    np.testing.assert_array_equal(np.concatenate(out), stlc.compile(spec).signal(trace))


def test_public_entry_points() -> None:
    """`stlc.monitor(spec)` and `Kernel.monitor()` are the same monitor as `Monitor(spec)`."""
    import stlc

    spec = stlc.check(stlc.parse("signal x: float\nspec s = always[0, 3] (x < 1)")).spec("s")
    kernel = stlc.compile(spec)
    trace = np.random.default_rng(0).normal(size=(50, 1))
    for mon in (stlc.monitor(spec), kernel.monitor(), stlc.Monitor(spec)):
        assert mon.delay == 3
        got = np.concatenate([mon.push(trace[:17]), mon.push(trace[17:]), mon.close()])
        np.testing.assert_array_equal(got, kernel.signal(trace))
