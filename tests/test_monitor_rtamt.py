"""Differential test of the streaming monitor against rtamt's discrete-time online monitor.

rtamt's `StlDiscreteTimeSpecification` is fed one sample at a time (`spec.update(t, ...)`) and
stlc's `Monitor` one sample a push, on the same random traces; random formulas are drawn from
what both support online, and every value is compared exactly (`np.array_equal`: both compute
the same float64 min, max and differences). How the two line up:

* Predicates: rtamt's robustness of `a < b` and `a <= b` is b - a, of `a > b` and `a >= b`
  a - b, as ours; `not` is negation, `and`/`or` min/max, `implies` max(-a, b), as ours. `iff`
  differs by design (rtamt: -|a - b|) and boolean constants are left out.
* Time: discrete, one step a sample, rtamt's default 1 s sampling period, so an interval
  `[a, b]` in steps is rtamt's `[a:b]`.
* Past operators (`historically`, `once`, `since`, bounded or over everything): rtamt runs
  them as they are. Its buffers start full of the operator's identity (+inf, -inf), which is
  our clipping of windows at step 0, so the value of step t comes with sample t in both
  (delay 0): push t returns exactly rtamt's `update(t)`.
* Bounded future operators (`always`, `eventually`, `until`, and `release` as
  `not ((not f) until (not g))`, stlc's definition): rtamt's online monitor only runs them
  after `spec.pastify()`, which rewrites them into past operators and returns the value of
  step t with sample t + H, H the sum of upper bounds along the worst path
  (`bench_monitor.rtamt_horizon`). stlc's delay is the same H here, so push t returns exactly
  rtamt's `update(t)` for t >= H, nothing before (rtamt's first H outputs belong to steps
  before 0), and the last H steps, which rtamt never completes, come from `close()`.

Where rtamt 0.4's online monitor is wrong, the drawn formulas avoid it, and
`test_rtamt_online_known_bugs` pins each case (so a fixed rtamt shows up here):

1. It keys each operator's state by the subformula's text, so a subformula written twice
   shares one state, updated twice a sample. Drawn formulas have no repeated subformula.
2. `pastify()` delays a predicate that sits under less look-ahead than its context twice
   (`(x > 0) and always[0, 2] (y < 1)`: the `x > 0` comes 4 samples late, not 2), and
   replaces `historically` in that position by a plain delay of its operand. Drawn formulas
   wrap such predicates and `historically`s in `once[0, 0]` (f itself, in both tools), which
   rtamt delays correctly.
3. Past operators over future ones: `pastify()` fills the steps before 0 with the partial
   windows at the start of the trace instead of leaving them out, so the first values differ
   (`once[0, 2] always[0, 1] x > 0` at step 0). Drawn formulas put no future operator under a
   past one.
4. `next` is not in its online monitor, and its pastifier does not count next's step in the
   horizon, so a pastified `next (x > 0)` gives x > 0 of the same step; left out.

NaN and infinities are left out of the traces: rtamt's Python `min`/`max` drop or keep a NaN
depending on argument order. Unbounded future operators are left out (rtamt's online monitor
refuses them); tests/test_monitor.py checks those against the offline kernel.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shared_helpers import load_benchmark
from temporal_nodes import Always, Eventually, Historically, Next, Once, Release, Since, Until

import stlc
from stlc import ast, operators
from stlc.program import Spec
from stlc.schema import Schema

rtamt = pytest.importorskip("rtamt")
bench_monitor = load_benchmark("bench_monitor")
rtamt_horizon = bench_monitor.rtamt_horizon
rtamt_online_spec = bench_monitor.rtamt_online_spec
rtamt_online_text = bench_monitor.rtamt_online_text

SCHEMA = Schema.from_signals("r", {"x": "float", "y": "float"})
X, Y = ast.Name("x"), ast.Name("y")


# ---- formulas both run online --------------------------------------------------------------

short = st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(0, 4), st.integers(0, 6))
long = st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(0, 3), st.integers(10, 30))
past_intervals = st.one_of(st.none(), short, short, long)  # long: windows past short traces
# Future windows stay short so that most traces outlast the horizon and values get compared.
future_intervals = st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(0, 3),
                             st.integers(0, 5))

terms = st.one_of(
    st.sampled_from([X, Y]),
    st.builds(ast.BinOp, st.sampled_from(["+", "-", "*"]), st.sampled_from([X, Y]),
              st.builds(ast.Num, st.sampled_from([0.5, -1.0, 2.0]))),
)
predicates = st.builds(ast.Compare, st.sampled_from(["<", "<=", ">", ">="]), terms,
                       st.one_of(terms, st.builds(ast.Num, st.sampled_from([-0.5, 0.0, 0.5]))))


def _connectives(f: st.SearchStrategy[ast.Node]) -> list[st.SearchStrategy[ast.Node]]:
    return [st.builds(ast.Not, f), st.builds(ast.And, f, f), st.builds(ast.Or, f, f),
            st.builds(ast.Implies, f, f)]


past_formulas = st.recursive(predicates, lambda f: st.one_of(
    *_connectives(f),
    st.builds(Historically, past_intervals, f), st.builds(Once, past_intervals, f),
    st.builds(Since, past_intervals, f, f),
), max_leaves=5)


def _future(f: st.SearchStrategy[ast.Node]) -> st.SearchStrategy[ast.Node]:
    ops = [st.builds(Always, future_intervals, f),
           st.builds(Eventually, future_intervals, f),
           st.builds(Until, future_intervals, f, f),
           st.builds(Release, future_intervals, f, f)]
    return st.one_of(*_connectives(f), *ops, *ops)


# Future operators over past-only operands (rtamt bug 3), at least one of them.
future_formulas = st.recursive(past_formulas, _future, max_leaves=5).filter(
    lambda f: rtamt_horizon(f) > 0)


def rtamt_safe(node: ast.Node, remaining: int | None = None) -> ast.Node:
    """`node` with every predicate and `historically` that rtamt's pastifier would reach with
    more look-ahead than its own (bug 2) wrapped in `once[0, 0]`, which means the same.

    `remaining` is the horizon the pastifier hands the node: the whole formula's at the top,
    minus the upper bound of each future operator on the way down; connectives and past
    operators hand their operands their own horizon."""
    own = rtamt_horizon(node)
    remaining = own if remaining is None else remaining
    match node:
        case ast.Compare() | ast.Temporal(op=operators.HISTORICALLY) if remaining > own:
            return Once(ast.Interval(0, 0), rtamt_safe(node, own))
        case ast.Temporal(op=operators.ALWAYS, interval=i, operand=o):
            assert i is not None
            return Always(i, rtamt_safe(o, remaining - int(i.hi)))
        case ast.Temporal(op=operators.EVENTUALLY, interval=i, operand=o):
            assert i is not None
            return Eventually(i, rtamt_safe(o, remaining - int(i.hi)))
        case ast.BinaryTemporal(op=operators.UNTIL, interval=i, left=a, right=b):
            assert i is not None
            inner = remaining - int(i.hi)
            return Until(i, rtamt_safe(a, inner), rtamt_safe(b, inner))
        case ast.BinaryTemporal(op=operators.RELEASE, interval=i, left=a, right=b):
            assert i is not None
            inner = remaining - int(i.hi)
            return Release(i, rtamt_safe(a, inner), rtamt_safe(b, inner))
        case ast.Not(operand=o):
            return ast.Not(rtamt_safe(o, own))
        case ast.Temporal(op=operators.HISTORICALLY, interval=i, operand=o):
            return Historically(i, rtamt_safe(o, own))
        case ast.Temporal(op=operators.ONCE, interval=i, operand=o):
            return Once(i, rtamt_safe(o, own))
        case ast.BinaryTemporal(op=operators.SINCE, interval=i, left=a, right=b):
            return Since(i, rtamt_safe(a, own), rtamt_safe(b, own))
        case ast.And(left=a, right=b):
            return ast.And(rtamt_safe(a, own), rtamt_safe(b, own))
        case ast.Or(left=a, right=b):
            return ast.Or(rtamt_safe(a, own), rtamt_safe(b, own))
        case ast.Implies(left=a, right=b):
            return ast.Implies(rtamt_safe(a, own), rtamt_safe(b, own))
    return node


def formulas_of(node: ast.Node) -> Iterator[ast.Node]:
    """Every subformula (predicates and up; not the arithmetic inside predicates)."""
    yield node
    if not isinstance(node, ast.Compare):
        for child in ast.children(node):
            yield from formulas_of(child)


def without_repeats(formula: ast.Node) -> bool:
    """No subformula written twice (rtamt bug 1)."""
    texts = [rtamt_online_text(f) for f in formulas_of(formula)]
    return len(set(texts)) == len(texts)


@st.composite
def traces(draw: st.DrawFn, batch: int = 1) -> np.ndarray:
    """`(batch, T, 2)` float64, T in 1..40: continuous values, or a coarse grid (ties)."""
    steps = draw(st.integers(1, 40))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if draw(st.booleans()):
        return rng.integers(-4, 5, size=(batch, steps, 2)) / 4
    return rng.normal(size=(batch, steps, 2))


# ---- the two monitors ----------------------------------------------------------------------


def rtamt_outputs(formula: ast.Node, trace: np.ndarray) -> list[float]:
    """rtamt's `update` of each sample of one `(T, 2)` trace, in order."""
    spec, _ = rtamt_online_spec(formula)
    return [float(spec.update(t, [("x", float(x)), ("y", float(y))]))
            for t, (x, y) in enumerate(trace.tolist())]


def check_online(formula: ast.Node, trace: np.ndarray) -> None:
    """Push t of stlc returns the value of step t - delay (nothing before), with delay at
    most rtamt's horizon H, and that value is rtamt's update(t - delay + H); close() returns
    the last `delay` steps."""
    mon = stlc.monitor(Spec("r", formula, SCHEMA))
    horizon, delay = rtamt_horizon(formula), int(mon.delay)
    assert delay == mon.delay <= horizon  # where they differ, stlc's is the true look-ahead
    theirs = rtamt_outputs(formula, trace)
    for t, row in enumerate(trace):
        ours = mon.push(row[None, :])
        step = t - delay
        if step < 0:
            assert ours.shape == (0,), (t, ours)
        else:
            assert ours.shape == (1,), (t, ours)
            if step + horizon < len(trace):
                assert ours[0] == theirs[step + horizon], (step, ours, theirs)
    assert mon.close().shape == (min(delay, len(trace)),)


SETTINGS = settings(max_examples=120, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@SETTINGS
@given(past_formulas, traces())
def test_past_formulas_agree_sample_by_sample(formula: ast.Node, trace: np.ndarray) -> None:
    assume(without_repeats(formula))
    check_online(formula, trace[0])


@SETTINGS
@given(future_formulas, traces())
def test_bounded_future_formulas_agree_after_the_delay(formula: ast.Node,
                                                       trace: np.ndarray) -> None:
    formula = rtamt_safe(formula)
    assume(without_repeats(formula))
    check_online(formula, trace[0])


@settings(max_examples=40, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(st.one_of(past_formulas, future_formulas), traces(batch=3), st.data())
def test_batched_streams_in_random_chunks_agree_with_rtamt_per_stream(
    formula: ast.Node, trace: np.ndarray, data: st.DataObject,
) -> None:
    """B = 3 streams in one batched monitor, pushed in random chunks: stream b's values, once
    past the delay, are rtamt's outputs on stream b."""
    formula = rtamt_safe(formula)
    assume(without_repeats(formula))
    mon = stlc.monitor(Spec("r", formula, SCHEMA), batch=3)
    steps, pieces, start = trace.shape[1], [], 0
    while start < steps:
        size = data.draw(st.integers(1, steps - start))
        pieces.append(mon.push(trace[:, start:start + size]))
        start += size
    ours = np.concatenate(pieces, axis=1)
    horizon, delay = rtamt_horizon(formula), int(mon.delay)
    assert ours.shape == (3, max(0, steps - delay))
    for b in range(3):
        theirs = rtamt_outputs(formula, trace[b])[horizon:]
        assert np.array_equal(ours[b, :len(theirs)], theirs), (b, ours[b], theirs)


# ---- what the drawing avoids ---------------------------------------------------------------


def _run_rtamt(text: str, x: list[float], y: list[float], pastify: bool) -> list[float]:
    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = text
    spec.parse()
    if pastify:
        spec.pastify()
    return [float(spec.update(t, [("x", a), ("y", b)]))
            for t, (a, b) in enumerate(zip(x, y, strict=True))]


def _stlc_signal(formula: ast.Node, x: list[float], y: list[float]) -> list[float]:
    out: list[float] = stlc.compile(Spec("r", formula, SCHEMA)).signal(
        np.array([x, y]).T).tolist()
    return out


def test_rtamt_online_known_bugs() -> None:
    def gt(name: ast.Name, c: float) -> ast.Compare:
        return ast.Compare(">", name, ast.Num(c))

    def lt(name: ast.Name, c: float) -> ast.Compare:
        return ast.Compare("<", name, ast.Num(c))

    falling, zeros = [-float(t) for t in range(8)], [0.0] * 8
    rising = [float(t) for t in range(8)]
    once = Once(ast.Interval(0, 2), gt(X, 0.0))
    # 1. a repeated subformula shares one state, updated twice a sample
    twice = ast.Or(once, once)
    ours = _stlc_signal(twice, falling, zeros)
    assert ours == _stlc_signal(once, falling, zeros) == [0, 0, 0, -1, -2, -3, -4, -5]
    assert _run_rtamt(rtamt_online_text(once), falling, zeros, False) == ours
    assert _run_rtamt(rtamt_online_text(twice), falling, zeros, False) == \
        [0, 0, -1, -2, -3, -4, -5, -6]
    # 2a. a predicate under less look-ahead than its context is delayed twice by pastify
    spare = ast.And(gt(X, 0.0), Always(ast.Interval(0, 2), lt(Y, 100.0)))
    assert _stlc_signal(spare, rising, zeros) == rising
    theirs = _run_rtamt(rtamt_online_text(spare), rising, zeros, True)
    assert theirs[2:] == [-math.inf, -math.inf, 0, 1, 2, 3]  # steps 0..5: late by 2 more
    assert _run_rtamt(rtamt_online_text(rtamt_safe(spare)), rising, zeros, True)[2:] == \
        rising[:6]
    # 2b. ... and a `historically` there becomes a plain delay of its operand
    hist = ast.And(Historically(ast.Interval(0, 2), gt(X, 0.0)),
                   Always(ast.Interval(0, 3), lt(Y, 100.0)))
    assert _stlc_signal(hist, rising, zeros) == [0, 0, 0, 1, 2, 3, 4, 5]
    theirs = _run_rtamt(rtamt_online_text(hist), rising, zeros, True)
    assert theirs[3:] == [0, 1, 2, 3, 4]  # x itself
    assert _run_rtamt(rtamt_online_text(rtamt_safe(hist)), rising, zeros, True)[3:] == \
        [0, 0, 0, 1, 2]
    # 3. a past operator over a future one reads partial windows before step 0
    nested = Once(ast.Interval(0, 2), Always(ast.Interval(0, 1), gt(X, 0.0)))
    assert _stlc_signal(nested, falling, zeros)[:3] == [-1, -1, -1]
    theirs = _run_rtamt(rtamt_online_text(nested), falling, zeros, True)
    assert theirs[1:4] == [0, 0, -1]  # steps 0..2: x(0) for steps 0 and 1
    # 4. `next` after pastify reads the sample of its own step, not the next one
    nxt = Next(gt(X, 0.0))
    assert _stlc_signal(nxt, rising, zeros) == [*rising[1:], -math.inf]
    assert rtamt_horizon(nxt) == 0  # as rtamt's pastifier counts it
    assert _run_rtamt("next (x > 0.0)", rising, zeros, True) == rising
