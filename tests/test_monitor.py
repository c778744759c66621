"""The streaming monitor (`stlc.monitor`) against the offline numpy kernel.

Whatever the cuts between pushes, what `push` and `close` return, concatenated, must equal
`stlc.compile(spec).signal(trace)` of the whole trace (NaN and +-inf included); each value
comes `delay` samples after its step; and the state stays bounded on a long stream. The
property tests run on both engines: the per-sample one (`stlc.monitor_scalar`, what a float64
`Monitor(spec)` uses) and the numpy one (`batch=1`, seen as one stream by `OneStream`); a
differential test compares the two push by push.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from formula_strategies import SCHEMA, expressions, traces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from temporal_nodes import (
    Always,
    Eventually,
    Historically,
    Next,
    Once,
    Release,
    Since,
    Until,
    node_name,
)

import stlc
from stlc import ast
from stlc.monitor import Monitor, monitor
from stlc.program import Spec

ENGINES = ["scalar", "numpy"]


class OneStream:
    """`Monitor(spec, batch=1)`, the numpy engine, seen as one stream: `(n, S)` in, `(m,)`
    out, as `Monitor(spec)` (the per-sample engine) is used."""

    def __init__(self, spec: Spec, *, first_only: bool = False) -> None:
        self.mon = Monitor(spec, batch=1, first_only=first_only)

    def push(self, samples: np.ndarray) -> np.ndarray:
        return np.asarray(self.mon.push(samples[None]))[0]

    def close(self) -> np.ndarray:
        return np.asarray(self.mon.close())[0]

    def provisional(self) -> np.ndarray:
        return np.asarray(self.mon.provisional())[0]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lower, upper = self.mon.bounds()
        return lower[0], upper[0]

    def __getattr__(self, name: str) -> object:  # delay, emitted, buffered, spec, samples
        if name == "mon":  # not set yet (a copy being made)
            raise AttributeError(name)
        return getattr(self.mon, name)


def open_monitor(spec: Spec, engine: str, *, first_only: bool = False) -> Monitor:
    """A one-stream monitor on `engine`; both answer as `Monitor(spec)` does."""
    if engine == "numpy":
        return OneStream(spec, first_only=first_only)  # type: ignore[return-value]
    return Monitor(spec, first_only=first_only)

bounded = st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(0, 6),
                    st.integers(0, 9))
long_bounded = st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(20, 40),
                         st.integers(0, 40))
unbounded = st.one_of(st.none(), st.builds(lambda lo: ast.Interval(lo, math.inf),
                                           st.integers(0, 6)))
future_intervals = st.one_of(bounded, long_bounded)
any_intervals = st.one_of(unbounded, bounded, long_bounded)


def supported_formulas(*, past_only: bool = False,
                       unbounded_future: bool = True) -> st.SearchStrategy[ast.Node]:
    """Formulas over every operator: connectives, `always` / `eventually` / `until` /
    `release` (bounded, and unless `unbounded_future=False` unbounded), `next`, and the past
    operators over any interval."""
    expr = expressions()
    compare = st.builds(ast.Compare, st.sampled_from(["<", "<=", ">", ">="]), expr, expr)
    atoms = st.one_of(compare, compare, st.builds(ast.BoolConst, st.booleans()),
                      st.just(ast.Name("b")))
    future = any_intervals if unbounded_future else future_intervals

    def extend(f: st.SearchStrategy[ast.Node]) -> st.SearchStrategy[ast.Node]:
        temporal = [
            st.builds(Historically, any_intervals, f),
            st.builds(Once, any_intervals, f),
            st.builds(Since, any_intervals, f, f),
        ]
        if not past_only:
            temporal += [st.builds(Always, future, f),
                         st.builds(Eventually, future, f),
                         st.builds(Until, future, f, f),
                         st.builds(Release, future, f, f),
                         st.builds(Next, f)]
        return st.one_of(st.builds(ast.Not, f), st.builds(ast.And, f, f),
                         st.builds(ast.Or, f, f), st.builds(ast.Implies, f, f),
                         st.builds(ast.Iff, f, f), *temporal, *temporal)

    return st.recursive(atoms, extend, max_leaves=6)


@st.composite
def special_traces(draw: st.DrawFn, steps: int | None = None) -> np.ndarray:
    """`traces()` with NaN, +inf and -inf put into x and y at random steps."""
    trace = draw(traces(steps))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    for value in (math.nan, math.inf, -math.inf):
        hit = rng.random((trace.shape[0], 2)) < draw(st.sampled_from([0.0, 0.05, 0.2]))
        trace[:, :2][hit] = value
    return trace


def spec_of(formula: ast.Node) -> Spec:
    return Spec("prop", formula, SCHEMA)


def offline(spec: Spec, trace: np.ndarray) -> np.ndarray:
    return np.asarray(stlc.compile(spec).signal(trace))


def streamed(mon: Monitor, trace: np.ndarray, cuts: list[int]) -> np.ndarray:
    """Push `trace` cut at `cuts` (steps, along the time axis), then close."""
    parts = np.split(trace, sorted(cuts), axis=-2)
    out = [mon.push(part) for part in parts] + [mon.close()]
    return np.concatenate(out, axis=-1)


def cut_points(trace_steps: int) -> st.SearchStrategy[list[int]]:
    return st.lists(st.integers(0, trace_steps), max_size=6)


@pytest.mark.parametrize("engine", ENGINES)
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formula=supported_formulas(), trace=special_traces(), data=st.data())
def test_any_cuts_give_the_offline_signal(formula: ast.Node, trace: np.ndarray,
                                          data: st.DataObject, engine: str) -> None:
    spec = spec_of(formula)
    cuts = data.draw(cut_points(trace.shape[0]))
    expected = offline(spec, trace)
    mon = open_monitor(spec, engine)
    np.testing.assert_array_equal(streamed(mon, trace, cuts), expected)
    assert mon.emitted == trace.shape[0]


@pytest.mark.parametrize("engine", ENGINES)
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formula=supported_formulas(), trace=special_traces())
def test_one_sample_at_a_time_each_value_after_the_delay(formula: ast.Node,
                                                         trace: np.ndarray,
                                                         engine: str) -> None:
    spec = spec_of(formula)
    expected = offline(spec, trace)
    mon = open_monitor(spec, engine)
    got = []
    for t in range(trace.shape[0]):
        got.append(mon.push(trace[t: t + 1]))
        assert mon.emitted == max(0, t + 1 - mon.delay)  # step t - delay is final now
    got.append(mon.close())
    np.testing.assert_array_equal(np.concatenate(got), expected)


def test_a_past_shift_absorbs_the_delay_it_shifts() -> None:
    # once[3, 5] (eventually[0, 2] x > 0) at t reads x up to t - 3 + 2: final at t.
    inner = Eventually(ast.Interval(0, 2), ast.Compare(">", ast.Name("x"), ast.Num(0.0)))
    assert Monitor(spec_of(Once(ast.Interval(3, 5), inner))).delay == 0
    assert Monitor(spec_of(Once(ast.Interval(1, 5), inner))).delay == 1


@pytest.mark.parametrize("engine", ENGINES)
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formula=supported_formulas(past_only=True), trace=special_traces())
def test_past_only_specs_have_no_delay(formula: ast.Node, trace: np.ndarray,
                                      engine: str) -> None:
    mon = open_monitor(spec_of(formula), engine)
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


def test_every_clipped_window_reads_its_edge_alike() -> None:
    # (x > -1) since b on two steps, x(0) NaN: both windows are clipped at step 0, and both
    # the offline kernel and the monitor read f(0) there (the extra NaN docs/semantics.md
    # allows), also at the last step, where the window is the whole trace.
    spec = spec_of(Since(None, ast.Compare(">", ast.Name("x"), ast.Num(-1.0)),
                             ast.Name("b")))
    trace = np.array([[math.nan, 0.0, 1.0], [0.5, 0.0, 0.0]])
    np.testing.assert_array_equal(stlc.compile(spec).signal(trace), [math.nan, math.nan])
    np.testing.assert_array_equal(streamed(Monitor(spec), trace, [1]), [math.nan, math.nan])
    # The same for until at the end of the trace: f(T - 1) is read by every clipped window.
    spec = spec_of(Until(ast.Interval(0, 5), ast.Compare(">", ast.Name("x"),
                                                             ast.Num(-1.0)), ast.Name("b")))
    trace = np.array([[0.5, 0.0, 1.0], [math.nan, 0.0, 0.0]])
    np.testing.assert_array_equal(stlc.compile(spec).signal(trace), [math.nan, math.nan])
    np.testing.assert_array_equal(streamed(Monitor(spec), trace, [1]), [math.nan, math.nan])


def test_samples_by_name() -> None:
    spec = spec_of(Always(ast.Interval(0, 2), ast.Compare("<", ast.Name("x"),
                                                              ast.Name("y"))))
    trace = np.array([[0.0, 1.0, 0.0], [2.0, 1.0, 1.0], [0.0, 3.0, 0.0], [1.0, 1.5, 1.0]])
    mon = Monitor(spec)
    first = mon.push({"x": trace[:3, 0], "y": trace[:3, 1], "b": trace[:3, 2]})
    rest = mon.close()
    np.testing.assert_array_equal(np.concatenate([first, rest]),
                                  stlc.compile(spec).signal(trace[:3]))
    assert mon.delay == 2 and first.shape == (1,)


def test_misuse_is_an_error() -> None:
    mon = Monitor(spec_of(Historically(None, ast.Name("b"))))
    with pytest.raises(ValueError, match="at least one sample"):
        mon.close()
    with pytest.raises(ValueError, match="shape"):
        mon.push(np.zeros((4, 2)))
    mon.push(np.zeros((4, 3)))
    mon.close()
    with pytest.raises(ValueError, match="closed"):
        mon.push(np.zeros((1, 3)))


@pytest.mark.parametrize("engine", ENGINES)
def test_a_long_stream_keeps_the_state_bounded(engine: str) -> None:
    x, y = ast.Name("x"), ast.Name("y")
    formula = ast.And(
        Always(ast.Interval(3, 100), ast.Compare("<", x, ast.Num(0.5))),
        ast.Or(Historically(ast.Interval(0, 50), ast.Compare(">", y, ast.Num(-1.0))),
               Eventually(ast.Interval(0, 7), Next(ast.Compare(">", x, y)))))
    spec = spec_of(formula)
    rng = np.random.default_rng(1)
    steps, chunk = 1_000_000, 10_000
    trace = rng.normal(size=(steps, 3))
    trace[rng.random(steps) < 1e-4, 0] = math.nan
    mon = open_monitor(spec, engine)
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


@pytest.mark.parametrize("engine", ENGINES)
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formula=supported_formulas(), trace=special_traces(), data=st.data())
def test_first_only_gives_the_robustness_of_the_trace(formula: ast.Node, trace: np.ndarray,
                                                      data: st.DataObject, engine: str) -> None:
    spec = spec_of(formula)
    mon = open_monitor(spec, engine, first_only=True)
    got = streamed(mon, trace, data.draw(cut_points(trace.shape[0])))
    np.testing.assert_array_equal(got, [stlc.compile(spec)(trace)])
    assert mon.emitted == 1


@pytest.mark.parametrize("engine", ENGINES)
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formula=supported_formulas(), trace=special_traces(), data=st.data(),
       first_only=st.booleans())
def test_provisional_is_the_prefix_and_bounds_hold(formula: ast.Node, trace: np.ndarray,
                                                   data: st.DataObject,
                                                   first_only: bool, engine: str) -> None:
    """After any prefix, `provisional()` is what the offline kernel gives on that prefix for
    the steps not yet final, the monitor goes on unchanged, and `bounds()` contain the final
    values of those steps (for traces without NaN, which no bound covers)."""
    spec = spec_of(formula)
    clean = np.nan_to_num(trace, nan=0.5)
    cut = data.draw(st.integers(1, trace.shape[0]))
    mon = open_monitor(spec, engine, first_only=first_only)
    early = mon.push(clean[:cut])
    kernel = stlc.compile(spec)
    prefix = kernel.signal(clean[:cut])
    wanted = prefix[:1] if first_only else prefix
    np.testing.assert_array_equal(mon.provisional(), wanted[early.shape[0]:])
    lower, upper = mon.bounds()
    final = np.concatenate([early, mon.push(clean[cut:]), mon.close()])
    np.testing.assert_array_equal(final, kernel.signal(clean)[: final.shape[0]])
    pending = final[early.shape[0]: (1 if first_only else cut)]
    assert lower.shape == upper.shape == pending.shape
    # a NaN that the trace's ±inf make (inf - inf) is covered by no bound, as a NaN in the trace
    covered = np.isnan(pending) | ((lower <= pending) & (pending <= upper))
    assert np.all(covered), (lower, pending, upper)


def test_bounds_of_always_and_eventually_are_one_sided() -> None:
    x = ast.Name("x")
    always = spec_of(Always(None, ast.Compare("<", x, ast.Num(1.0))))
    mon = Monitor(always, first_only=True)
    mon.push(np.array([[0.5, 0.0, 0.0], [0.25, 0.0, 0.0]]))
    lower, upper = mon.bounds()
    np.testing.assert_array_equal(upper, [0.5])  # min(1 - 0.5, 1 - 0.25): it can only fall
    np.testing.assert_array_equal(lower, [-math.inf])
    eventually = spec_of(Eventually(None, ast.Compare(">", x, ast.Num(1.0))))
    mon = Monitor(eventually)
    mon.push(np.array([[0.5, 0.0, 0.0], [0.25, 0.0, 0.0]]))
    lower, upper = mon.bounds()
    np.testing.assert_array_equal(lower, [-0.5, -0.75])  # each step's best so far
    np.testing.assert_array_equal(upper, [math.inf, math.inf])
    # Mixed directions bound nothing rather than something wrong.
    mixed = spec_of(ast.And(Always(None, ast.Name("b")), Eventually(None, ast.Name("b"))))
    mon = Monitor(mixed, first_only=True)
    mon.push(np.zeros((3, 3)))
    assert mon.bounds() == (np.array([-math.inf]), np.array([math.inf]))


def test_unbounded_future_values_come_at_close_and_first_only_keeps_o1_state() -> None:
    x, y = ast.Name("x"), ast.Name("y")
    formula = ast.And(Always(None, ast.Compare("<", x, ast.Num(3.0))),
                      Until(ast.Interval(2, math.inf), ast.Compare(">", y, ast.Num(-3.0)),
                                ast.Compare(">", x, ast.Num(2.5))))
    spec = spec_of(formula)
    trace = np.random.default_rng(3).normal(size=(5000, 3))
    whole, first = Monitor(spec), Monitor(spec, first_only=True)
    assert whole.delay == first.delay == math.inf
    held = []
    for start in range(0, 5000, 500):
        assert whole.push(trace[start: start + 500]).shape == (0,)
        assert first.push(trace[start: start + 500]).shape == (0,)
        held.append(first.buffered)
    assert whole.buffered >= 5000  # every step's inputs, until close says where the end is
    assert max(held) <= 32 and held[-1] == held[0]
    np.testing.assert_array_equal(whole.close(), stlc.compile(spec).signal(trace))
    np.testing.assert_array_equal(first.close(), [stlc.compile(spec)(trace)])


def test_ten_million_samples_in_constant_memory() -> None:
    """A 10^7-sample stream, generated chunk by chunk: the monitor's state and Python's peak
    allocation stay flat, and values far into the stream equal the offline kernel's on a
    slice around them (the spec's windows are bounded, so a slice with margins suffices)."""
    import tracemalloc

    x, y = ast.Name("x"), ast.Name("y")
    formula = ast.And(
        Historically(ast.Interval(0, 50), ast.Compare("<", x, ast.Num(2.5))),
        ast.Or(Until(ast.Interval(0, 20), ast.Compare(">", y, ast.Num(-1.0)),
                         ast.Compare(">", x, y)),
               Since(ast.Interval(1, 30), ast.Compare(">", x, ast.Num(-1.0)),
                         Eventually(ast.Interval(0, 9), ast.Compare("<", y, x)))))
    spec = spec_of(formula)
    mon = OneStream(spec)  # the vectorised engine: big chunks of one stream
    assert mon.delay == 20
    steps, chunk, margin = 10_000_000, 100_000, 100
    kernel = stlc.compile(spec)
    held, peaks = [], []
    tracemalloc.start()
    try:
        previous = None
        for k in range(steps // chunk):
            part = np.random.default_rng(k).normal(size=(chunk, 3))
            out = mon.push(part)
            held.append(mon.buffered)
            peaks.append(tracemalloc.get_traced_memory()[1])
            tracemalloc.reset_peak()
            if k in (1, steps // chunk - 1):  # check the values against a slice around them
                around = np.concatenate([previous, part])
                start = (k + 1) * chunk - mon.delay - out.shape[0]  # the first step `out` holds
                lo = start - (k - 1) * chunk
                expected = kernel.signal(around)[lo: lo + out.shape[0]]
                keep = slice(margin, out.shape[0] - margin)
                np.testing.assert_array_equal(out[keep], expected[keep])
            previous = part
    finally:
        tracemalloc.stop()
    assert mon.samples == steps and mon.emitted == steps - mon.delay
    assert max(held) == held[-1] == held[len(held) // 2]
    assert max(peaks[5:]) <= 1.5 * max(peaks[1:5])  # a chunk's work, never the stream's


def test_the_per_sample_engine_runs_float64_streams() -> None:
    spec = spec_of(Always(ast.Interval(0, 2), ast.Name("b")))
    trace = np.zeros((4, 3))
    for samples, scalar in ((trace, True), (trace.astype(np.float32), False),
                            (trace.astype(np.int64), True)):
        mon = Monitor(spec)
        mon.push(samples)
        assert (mon._scalar is not None) == scalar
    mon = Monitor(spec, batch=1)
    mon.push(trace[None])
    assert mon._scalar is None
    mon = Monitor(spec)
    mon.push(trace)
    with pytest.raises(ValueError, match="dtype"):
        mon.push(trace.astype(np.float32))


def test_a_long_one_sample_stream_on_the_per_sample_engine() -> None:
    """10^5 one-sample pushes: the state stays flat and the values are the kernel's."""
    x, y = ast.Name("x"), ast.Name("y")
    formula = ast.Or(Until(ast.Interval(2, 30), ast.Compare(">", x, ast.Num(-1.0)),
                               ast.Compare(">", y, x)),
                     Since(ast.Interval(1, 40), ast.Compare("<", y, ast.Num(1.5)),
                               Next(ast.Compare(">", x, ast.Num(0.5)))))
    spec = spec_of(formula)
    trace = np.random.default_rng(5).normal(size=(100_000, 3))
    trace[::997, 1] = math.nan
    mon = Monitor(spec)
    held, out = [], []
    for t in range(trace.shape[0]):
        out.append(mon.push(trace[t: t + 1]))
        if t % 1000 == 999:
            held.append(mon.buffered)
    out.append(mon.close())
    assert max(held) == held[-1] == held[1]
    np.testing.assert_array_equal(np.concatenate(out), stlc.compile(spec).signal(trace))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formula=supported_formulas(), data=st.data(), first_only=st.booleans())
def test_the_two_engines_agree_push_by_push(formula: ast.Node, data: st.DataObject,
                                            first_only: bool) -> None:
    """Per-sample and numpy engine on the same pushes (NaN and +-inf in the trace, traces
    long enough for many blocks of a window): the same values from every push, the same
    `provisional()` and `bounds()` between pushes, the same `emitted`, and the same
    `close()`."""
    spec = spec_of(formula)
    trace = data.draw(special_traces(data.draw(st.sampled_from([1, 4, 21, 64, 130]))))
    scalar, vector = Monitor(spec, first_only=first_only), OneStream(spec, first_only=first_only)
    cuts = sorted(data.draw(cut_points(trace.shape[0])))
    for part in np.split(trace, cuts):
        if not part.shape[0]:
            continue
        got, want = scalar.push(part), vector.push(part)
        assert got.shape == want.shape
        np.testing.assert_array_equal(got, want)
        assert scalar.emitted == vector.emitted
        np.testing.assert_array_equal(scalar.provisional(), vector.provisional())
        for a, b in zip(scalar.bounds(), vector.bounds(), strict=True):
            np.testing.assert_array_equal(a, b)
    assert scalar._scalar is not None
    np.testing.assert_array_equal(scalar.close(), vector.close())


_x, _y = ast.Name("x"), ast.Name("y")
_f, _g = ast.Compare(">", _x, ast.Num(-0.5)), ast.Compare("<", _y, ast.Num(0.3))
EVERY_OPERATOR = [
    Always(ast.Interval(0, 3), _f), Always(ast.Interval(2, 7), _f),
    Always(None, _f), Eventually(ast.Interval(1, 4), _g),
    Eventually(ast.Interval(3, math.inf), _g),
    Until(ast.Interval(0, 4), _f, _g), Until(ast.Interval(2, 6), _f, _g),
    Until(None, _f, _g), Release(ast.Interval(1, 5), _f, _g),
    Historically(ast.Interval(0, 3), _f), Historically(ast.Interval(2, 6), _f),
    Historically(None, _f), Once(ast.Interval(1, 5), _g),
    Since(ast.Interval(0, 3), _f, _g), Since(ast.Interval(2, 6), _f, _g),
    Since(None, _f, _g), Since(ast.Interval(1, math.inf), _f, _g),
    Next(_g), Once(ast.Interval(2, 4), Eventually(ast.Interval(0, 3), _g)),
    ast.And(Eventually(ast.Interval(0, 6), _f), Next(Historically(None, _g))),
]


@pytest.mark.parametrize("formula", EVERY_OPERATOR, ids=lambda f: node_name(f))
def test_every_operator_on_long_traces(formula: ast.Node) -> None:
    """Each operator alone, on traces that roll a window's blocks over many times, with NaN
    and +-inf: one-sample pushes, random chunks and first_only give the offline values."""
    spec = spec_of(formula)
    kernel = stlc.compile(spec)
    rng = np.random.default_rng(7)
    for k in range(8):
        trace = rng.normal(size=(int(rng.integers(1, 90)), 3))
        for value, rate in ((math.nan, 0.05), (math.inf, 0.03), (-math.inf, 0.03)):
            trace[:, :2][rng.random((trace.shape[0], 2)) < rate] = value
        if k < 4:  # NaN where a window is clipped: at step 0, or at the end
            trace[-(k // 2), k % 2] = math.nan
        expected = kernel.signal(trace)
        ones = list(range(1, trace.shape[0]))
        cuts = sorted(rng.integers(0, trace.shape[0] + 1, size=4).tolist())
        for split in (ones, cuts):
            np.testing.assert_array_equal(streamed(Monitor(spec), trace, split), expected)
        for steps in {1, 2, 3, 5, trace.shape[0]}:  # step 0 alone: where each sample counts
            first = Monitor(spec, first_only=True)
            np.testing.assert_array_equal(streamed(first, trace[:steps], ones[: steps - 1]),
                                          [kernel(trace[:steps])])


@pytest.mark.parametrize("engine", ENGINES)
def test_a_copied_monitor_goes_on_alone(engine: str) -> None:
    """`copy.deepcopy` and pickle of a monitor mid-stream: the copy and the original each
    give the offline values of their own continuation."""
    import copy
    import pickle

    spec = spec_of(ast.And(Historically(ast.Interval(0, 4), ast.Compare("<", _x, _y)),
                           Eventually(ast.Interval(1, 6), _g)))
    rng = np.random.default_rng(11)
    head, tails = rng.normal(size=(9, 3)), rng.normal(size=(3, 17, 3))
    mon = open_monitor(spec, engine)
    first = [mon.push(head[t: t + 1]) for t in range(9)]
    copies = [copy.deepcopy(mon), pickle.loads(pickle.dumps(mon)), mon]
    for copied, tail in zip(copies, tails, strict=True):
        rest = [copied.push(tail[t: t + 1]) for t in range(17)] + [copied.close()]
        np.testing.assert_array_equal(np.concatenate(first + rest),
                                      stlc.compile(spec).signal(np.concatenate([head, tail])))
