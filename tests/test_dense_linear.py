"""The exact linear-interpolation engine of dense time (`stlc.dense_linear`), by hand.

Every expected value is worked out in the test from the definition (DENSE.md, the "Dense
time" section of docs/semantics.md) on small irregular traces: x(t) is the straight line
between samples, a bool signal holds its sample until the next one, windows are clipped at
t_end and empty windows give +-inf. The independent reference evaluator and the random
differential tests live elsewhere (tests/dense_reference.py); these pin the cases a reader
can check with a pencil.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from temporal_nodes import (
    Always,
    Eventually,
    Historically,
    Next,
    Once,
    Release,
    Since,
    Until,
)

from stlc import ast, dense_linear
from stlc.program import Spec
from stlc.schema import Schema

INF = math.inf
X = ast.Name("x")
Y = ast.Name("y")
B = ast.Name("b")
C = ast.Name("c")
KINDS = {"x": "float", "y": "float", "b": "bool", "c": "bool"}


def pos(e: ast.Node) -> ast.Node:
    """`e > 0`, whose robustness is e(t)."""
    return ast.Compare(">", e, ast.Num(0.0))


def s(lo: float, hi: float) -> ast.Interval:
    """An interval in seconds."""
    return ast.Interval(lo, hi, seconds=True)


def seconds(interval: ast.Interval) -> tuple[float, float]:
    return interval.lo, interval.hi


def rho(formula: ast.Node, time: list[float], **columns: list[float]) -> list[float]:
    cols = {name: np.array(v, dtype=np.float64) for name, v in columns.items()}
    out = dense_linear.evaluate(formula, cols, KINDS, np.array(time, dtype=np.float64),
                                seconds)
    assert out.shape == (len(time),) and out.dtype == np.float64
    return [float(v) for v in out]


def close(got: list[float], want: list[float]) -> bool:
    return all((g == w) if math.isinf(w) else math.isclose(g, w, abs_tol=1e-12)
               for g, w in zip(got, want, strict=True)) and len(got) == len(want)


# --------------------------------------------------------------------------------------------
# Predicates, arithmetic and connectives between samples
# --------------------------------------------------------------------------------------------


def test_a_predicate_is_its_samples() -> None:
    assert rho(ast.Compare("<", X, ast.Num(1.0)), [0.0, 0.3, 1.0], x=[2.0, -1.0, 0.5]) == \
        [-1.0, 2.0, 0.5]


def test_a_spike_between_two_samples_is_kept_at_its_sample() -> None:
    # x rises from 0 (t = 0) to 4 (t = 1) and falls back to 0 at t = 3. F[0.25s, 0.75s] at
    # t = 0 reads x on [0.25, 0.75]: the largest is x(0.75) = 3; at t = 1 it reads [1.25,
    # 1.75], largest x(1.25) = 4 - 0.25 * 2 = 3.5; at t = 3 the window starts past t_end.
    f = Eventually(s(0.25, 0.75), pos(X))
    assert rho(f, [0.0, 1.0, 3.0], x=[0.0, 4.0, 0.0]) == [3.0, 3.5, -INF]
    # the peak itself: F[0s, 2s] from t = 0 covers the sample t = 1 where x = 4
    assert rho(Eventually(s(0, 2), pos(X)), [0.0, 1.0, 3.0], x=[0.0, 4.0, 0.0]) == \
        [4.0, 4.0, 0.0]


def test_min_of_two_signals_crosses_inside_a_segment() -> None:
    # x goes 0 -> 2 and y goes 2 -> 0 on [0, 1]: min(x, y) peaks where they cross, at
    # t = 0.5 with value 1, which no sample shows; F[0s, 1s] finds it.
    f = Eventually(s(0, 1), pos(ast.Call("min", (X, Y))))
    assert rho(f, [0.0, 1.0], x=[0.0, 2.0], y=[2.0, 0.0]) == [1.0, 0.0]
    # the same crossing through `and`: min(x, y) as robustness
    g = Eventually(s(0, 1), ast.And(pos(X), pos(Y)))
    assert rho(g, [0.0, 1.0], x=[0.0, 2.0], y=[2.0, 0.0]) == [1.0, 0.0]
    # and `max`'s dip: max(x, y) is lowest at the crossing
    h = Always(s(0, 1), ast.Or(pos(X), pos(Y)))
    assert rho(h, [0.0, 1.0], x=[0.0, 2.0], y=[2.0, 0.0]) == [1.0, 2.0]


def test_abs_adds_its_zero_crossing() -> None:
    # x goes -1 -> 3 on [0, 2]: |x| is 0 at t = 0.5, so G[0s, 2s] (|x| > 0) at t = 0 is 0
    # (its samples 1 and 3 would say 1); from t = 2 only x(2) = 3 is left.
    f = Always(s(0, 2), pos(ast.Call("abs", (X,))))
    assert rho(f, [0.0, 2.0], x=[-1.0, 3.0]) == [0.0, 3.0]


def test_a_product_of_two_signals_is_the_interpolant_through_its_breakpoints() -> None:
    # x * y is 0 at both samples (x = 0 at t = 0, y = 0 at t = 1): by the contract its value
    # signal is the line through those, 0 everywhere (the true product peaks at 1).
    f = Eventually(s(0, 1), pos(ast.BinOp("*", X, Y)))
    assert rho(f, [0.0, 1.0], x=[0.0, 2.0], y=[2.0, 0.0]) == [0.0, 0.0]
    # min(x, y) carries its crossing t = 0.5, so min(x, y) * y is sampled there too:
    # 0 * 2, 1 * 1, 0 * 0 -> the interpolant peaks at 1.
    g = Eventually(s(0, 1), pos(ast.BinOp("*", ast.Call("min", (X, Y)), Y)))
    assert rho(g, [0.0, 1.0], x=[0.0, 2.0], y=[2.0, 0.0]) == [1.0, 0.0]
    # a constant factor is exact: 2 * x is 2 x everywhere
    h = Always(s(0.5, 0.5), pos(ast.BinOp("*", ast.Num(2.0), X)))
    assert rho(h, [0.0, 1.0], x=[0.0, 2.0]) == [2.0, INF]


def test_a_product_samples_every_pairwise_crossing_of_a_min() -> None:
    # x = 2t, y = 2 - 2t, z = -1 - x on [0, 1]: min(x, y, z) is z throughout, but x and y
    # cross at t = 0.5, a breakpoint min carries (docs/semantics.md: every pair's crossing).
    # min(x, y, z) * x is then sampled at 0, 0.5, 1: 0, -2 * 1, -3 * 2, so at t = 0.5 it is
    # -2 (the line from 0 to -6 alone would say -3).
    low = ast.Call("min", (X, Y, ast.BinOp("-", ast.Num(-1.0), X)))
    f = Always(s(0.5, 0.5), ast.Compare(">", ast.BinOp("*", low, X), ast.Num(-10.0)))
    assert rho(f, [0.0, 1.0], x=[0.0, 2.0], y=[2.0, 0.0]) == [8.0, INF]


def test_arithmetic_follows_ieee_at_every_sample() -> None:
    f = ast.Compare(">", ast.BinOp("/", X, Y), ast.Num(0.0))
    got = rho(f, [0.0, 1.0, 2.0], x=[1.0, 0.0, -3.0], y=[0.0, 0.0, 2.0])
    assert got[0] == INF and math.isnan(got[1]) and got[2] == -1.5
    g = ast.Compare("<", ast.Neg(ast.BinOp("-", X, ast.Num(1.0))), ast.Num(0.0))
    assert rho(g, [0.0, 1.0], x=[3.0, -1.0]) == [2.0, -2.0]  # 0 - (-(x - 1)) = x - 1


def test_connectives_pointwise() -> None:
    time, x, y = [0.0, 0.5, 2.0], [1.0, -2.0, 3.0], [0.5, 1.0, -4.0]
    assert rho(ast.Not(pos(X)), time, x=x) == [-1.0, 2.0, -3.0]
    assert rho(ast.Implies(pos(X), pos(Y)), time, x=x, y=y) == [0.5, 2.0, -3.0]
    # iff = min(max(-x, y), max(-y, x))
    assert rho(ast.Iff(pos(X), pos(Y)), time, x=x, y=y) == [0.5, -1.0, -3.0]
    assert rho(ast.BoolConst(True), time) == [INF] * 3
    assert rho(ast.BoolConst(False), time) == [-INF] * 3


# --------------------------------------------------------------------------------------------
# Windows
# --------------------------------------------------------------------------------------------


def test_always_of_a_ramp() -> None:
    # x(t) = 2 t on irregular samples 0, 0.3, 1, 1.2: G[0s, 0.5s] at t is x(t) (a ramp's inf
    # is at the window's start) while the window is inside D, so 2 t at every sample.
    time = [0.0, 0.3, 1.0, 1.2]
    assert rho(Always(s(0, 0.5), pos(X)), time, x=[2 * t for t in time]) == [0.0, 0.6, 2.0, 2.4]
    # a falling ramp: the inf is at the window's end, x(t + 0.5), clipped at t_end = 1.2
    falling = [-2 * t for t in time]
    assert close(rho(Always(s(0, 0.5), pos(X)), time, x=falling), [-1.0, -1.6, -2.4, -2.4])


def test_a_window_past_the_end_is_empty_and_jumps_at_t_end_minus_a() -> None:
    # G[1s, 2s] with t_end = 2: at t = 1 the window is {2}; after it, empty (+inf).
    time, x = [0.0, 0.5, 1.0, 1.5, 2.0], [3.0, 1.0, -1.0, 2.0, 4.0]
    # t = 0: [1, 2] -> min(-1, 2, 4) = -1; t = 0.5: [1.5, 2] -> 2; t = 1: {2} -> 4
    assert rho(Always(s(1, 2), pos(X)), time, x=x) == [-1.0, 2.0, 4.0, INF, INF]
    assert rho(Eventually(s(1, 2), pos(X)), time, x=x) == [4.0, 4.0, 4.0, -INF, -INF]
    # the jump between samples is seen by an outer window: F[0s, 0.25s] of G[1s, 2s] at
    # t = 1 reads (1, 1.25], where G is +inf
    outer = Eventually(s(0, 0.25), Always(s(1, 2), pos(X)))
    assert rho(outer, time, x=x)[2] == INF


def test_a_point_window_reads_between_samples() -> None:
    # G[0.25s, 0.25s] x (t) = x(t + 0.25)
    f = Always(s(0.25, 0.25), pos(X))
    assert rho(f, [0.0, 0.5, 1.5], x=[0.0, 1.0, -1.0]) == [0.5, 0.5, INF]


def test_unbounded_windows() -> None:
    time, x = [0.0, 0.4, 1.0], [1.0, -3.0, 2.0]
    assert rho(Always(None, pos(X)), time, x=x) == [-3.0, -3.0, 2.0]
    assert rho(Eventually(s(0.2, INF), pos(X)), time, x=x) == [2.0, 2.0, -INF]
    # x(0.2) = -1 starts the window of t = 0: the inf is still the sample -3
    assert close(rho(Always(s(0.2, INF), pos(X)), time, x=x), [-3.0, -3.0 + 0.2 / 0.6 * 5.0, INF])


def test_past_windows() -> None:
    time, x = [0.0, 1.0, 1.5, 3.0], [0.0, 2.0, -1.0, 2.0]
    # H[0.5s, 1s] at t reads [t - 1, t - 0.5] ∩ D: t = 0, 0 -> empty; t = 1 -> [0, 0.5], min
    # x(0) = 0; t = 1.5 -> [0.5, 1], min x(0.5) = 1; t = 3 -> [2, 2.5], min x(2) = 0
    assert rho(Historically(s(0.5, 1), pos(X)), time, x=x) == [INF, 0.0, 1.0, 0.0]
    # O at t = 3: max x(2.5) = 1
    assert rho(Once(s(0.5, 1), pos(X)), time, x=x) == [-INF, 1.0, 2.0, 1.0]
    # a window that starts before t_0 is clipped there: H[0s, 5s] is the running min
    assert rho(Historically(s(0, 5), pos(X)), time, x=x) == [0.0, 0.0, -1.0, -1.0]


def test_bool_signals_hold_and_jump() -> None:
    # b is true on [1, 2.5) only: held, whatever the interpolation
    time, b = [0.0, 1.0, 2.5, 3.0], [0.0, 1.0, 0.0, 0.0]
    assert rho(B, time, b=b) == [-INF, INF, -INF, -INF]
    # F[0.5s, 1s]: t = 0 reads [0.5, 1] (b(1) true); t = 1 reads [1.5, 2]; t = 2.5 reads {3}
    assert rho(Eventually(s(0.5, 1), B), time, b=b) == [INF, INF, -INF, -INF]
    # G[0s, 1.4s] at t = 1 reads [1, 2.4]: true throughout
    assert rho(Always(s(0, 1.4), B), time, b=b) == [-INF, INF, -INF, -INF]
    # H[0.1s, 1s]: t = 0 -> empty; t = 1 reads [0, 0.9] (false); t = 2.5 reads [1.5, 2.4]
    # (true); t = 3 reads [2, 2.9] (false from 2.5)
    assert rho(Historically(s(0.1, 1), B), time, b=b) == [INF, -INF, INF, -INF]
    # O[0.2s, 0.6s] at t = 3 reads [2.4, 2.8]: true on [2.4, 2.5)
    assert rho(Once(s(0.2, 0.6), B), time, b=b)[3] == INF
    # a bool jump against a float: x - 0 and b's +-inf
    assert rho(ast.And(B, pos(X)), time, b=b, x=[5.0, 6.0, 7.0, 8.0]) == [-INF, 6.0, -INF, -INF]


def test_a_trace_constant_on_each_segment_agrees_with_its_held_values() -> None:
    # x repeats each value at the start and end of a long segment, with short ramps between:
    # x = 1 on [0, 1], 3 on [1.1, 2], -2 on [2.1, 3]. Windows that miss the ramps see exactly
    # the held values, as constant interpolation of (0: 1, 1.1: 3, 2.1: -2) would.
    time = [0.0, 1.0, 1.1, 2.0, 2.1, 3.0]
    x = [1.0, 1.0, 3.0, 3.0, -2.0, -2.0]
    assert rho(Always(s(0, 0.9), pos(X)), time, x=x)[0] == 1.0
    assert rho(Eventually(s(1.1, 1.9), pos(X)), time, x=x)[0] == 3.0
    assert rho(Always(s(0, 2), pos(X)), time, x=x)[2] == -2.0
    assert rho(Once(s(0.05, 0.85), pos(X)), time, x=x)[3] == 3.0
    # the held value is also what the same held signal gives as a bool-free until
    assert rho(Until(s(0, 0.5), pos(X), pos(X)), time, x=x)[0] == 1.0


# --------------------------------------------------------------------------------------------
# until, release, since
# --------------------------------------------------------------------------------------------


def test_until_whose_witness_lies_between_samples() -> None:
    # phi = x falls 2 -> -2 and psi = y rises -1 -> 3 on [0, 1]: min(y(t'), inf of x over
    # [0, t')) = min(4 t' - 1, 2 - 4 t') is largest where they meet, t' = 3/8, value 0.5.
    f = Until(s(0, 1), pos(X), pos(Y))
    assert rho(f, [0.0, 1.0], x=[2.0, -2.0], y=[-1.0, 3.0]) == [0.5, 3.0]
    # with a window [0.25s, 0.75s] the witness 3/8 is inside it; with [0.5s, 1s] the best is
    # its start t' = 0.5: min(y(0.5), x(0.5)) = min(1, 0) = 0
    assert rho(Until(s(0.25, 0.75), pos(X), pos(Y)), [0.0, 1.0], x=[2.0, -2.0],
               y=[-1.0, 3.0]) == [0.5, -INF]
    assert rho(Until(s(0.5, 1), pos(X), pos(Y)), [0.0, 1.0], x=[2.0, -2.0],
               y=[-1.0, 3.0]) == [0.0, -INF]


def test_until_inner_range_is_strict_at_the_witness() -> None:
    # b false only at t = 1 (held on [1, 2)), c true only at t = 1: b until c at t = 0 can
    # take t' = 1, whose inner range [0, 1) is all true -> +inf. With the witness moved to
    # t = 2 (c2), the inner range [0, 2) meets b's false stretch -> -inf.
    time = [0.0, 1.0, 2.0]
    assert rho(Until(s(0, 2), B, C), time, b=[1.0, 0.0, 1.0], c=[0.0, 1.0, 0.0]) == \
        [INF, INF, -INF]
    assert rho(Until(s(0, 2), B, C), time, b=[1.0, 0.0, 1.0], c=[0.0, 0.0, 1.0]) == \
        [-INF, -INF, INF]


def test_until_with_an_empty_window_and_at_t_end() -> None:
    time, x, y = [0.0, 0.5, 2.0], [1.0, 1.0, 1.0], [-1.0, 0.0, 5.0]
    # at t_end only t' = t_end is left (inner range empty): y(2) = 5
    assert rho(Until(None, pos(X), pos(Y)), time, x=x, y=y)[2] == 5.0
    assert rho(Until(s(0.5, 1), pos(X), pos(Y)), time, x=x, y=y)[2] == -INF
    # t = 0, unbounded: y reaches 5 at t = 2, x = 1 before: min(5, 1) = 1
    assert rho(Until(None, pos(X), pos(Y)), time, x=x, y=y) == [1.0, 1.0, 5.0]


def test_release_is_the_dual_of_until() -> None:
    time, x, y = [0.0, 0.4, 1.0, 1.3], [1.0, -2.0, 0.5, 3.0], [2.0, 1.0, -1.0, 0.0]
    for interval in (None, s(0, 0.5), s(0.2, 0.9)):
        released = rho(Release(interval, pos(X), pos(Y)), time, x=x, y=y)
        dual = rho(ast.Not(Until(interval, ast.Not(pos(X)), ast.Not(pos(Y)))), time, x=x, y=y)
        assert released == dual


def test_since_mirrors_until_with_its_inner_range_open_at_the_witness() -> None:
    # b since c at t = 2: c is true only at t = 1, and b, false at 1, holds false on [1, 2):
    # the inner range (1, 2] meets it -> -inf (discrete time reads only sample 2 there and
    # says +inf: the one place dense time differs). At t = 1 the inner range is empty.
    time = [0.0, 1.0, 2.0]
    assert rho(Since(None, B, C), time, b=[1.0, 0.0, 1.0], c=[0.0, 1.0, 0.0]) == \
        [-INF, INF, -INF]
    # b true from t = 1 on: the same witness now holds
    assert rho(Since(None, B, C), time, b=[0.0, 1.0, 1.0], c=[0.0, 1.0, 0.0]) == \
        [-INF, INF, INF]
    # linear: x rises -2 -> 2 on [0, 1], y falls 3 -> -1. x since y at t = 1: the witness t'
    # maximises min(y(t'), inf x over (t', 1]) = min(3 - 4 t', 4 t' - 2): t' = 5/8, 0.5
    assert rho(Since(s(0, 1), pos(X), pos(Y)), [0.0, 1.0], x=[-2.0, 2.0], y=[3.0, -1.0]) == \
        [3.0, 0.5]


def test_next_has_no_dense_meaning() -> None:
    with pytest.raises(ValueError, match="next has no meaning in dense time"):
        rho(Next(pos(X)), [0.0, 1.0], x=[0.0, 1.0])


# --------------------------------------------------------------------------------------------
# Shapes and one-sample traces
# --------------------------------------------------------------------------------------------


def test_one_sample() -> None:
    assert rho(Always(s(0, 1), pos(X)), [3.0], x=[2.0]) == [2.0]
    assert rho(Always(s(0.5, 1), pos(X)), [3.0], x=[2.0]) == [INF]
    assert rho(Until(s(0, 1), pos(X), pos(Y)), [3.0], x=[2.0], y=[-1.0]) == [-1.0]
    assert rho(Once(None, B), [3.0], b=[1.0]) == [INF]


def test_any_start_time_and_negative_times() -> None:
    # the same trace shifted by -100 s gives the same values
    time = [0.0, 0.3, 1.0, 1.2]
    x, y = [1.0, -2.0, 0.5, 3.0], [-1.0, 2.0, 0.0, 1.0]
    f = Until(s(0.1, 0.8), Always(s(0, 0.25), pos(X)), Eventually(s(0, 0.4), pos(Y)))
    shifted = [t - 100.0 for t in time]
    assert close(rho(f, shifted, x=x, y=y), rho(f, time, x=x, y=y))


# --------------------------------------------------------------------------------------------
# Through the public API (stlc.dense), once it is there
# --------------------------------------------------------------------------------------------


def _dense() -> Any:
    return pytest.importorskip("stlc.dense")


SCHEMA = Schema.from_signals("lin", {"x": "float", "y": "float", "b": "bool", "c": "bool"})


def test_dense_signal_linear_is_this_engine_per_trace() -> None:
    dense = _dense()
    f = Until(s(0.1, 0.6), Always(s(0, 0.25), pos(X)), ast.Or(pos(Y), B))
    rng = np.random.default_rng(7)
    time = np.array([0.0, 0.1, 0.35, 0.5, 0.9, 1.0, 1.6])
    trace = rng.normal(size=(3, len(time), 4))
    trace[..., 2:] = trace[..., 2:] > 0
    got = dense.signal(Spec("lin", f, SCHEMA), trace, time, interpolation="linear")
    assert got.shape == (3, len(time))
    for row in range(3):
        cols = {name: trace[row, :, k] for k, name in enumerate(SCHEMA.names)}
        assert np.array_equal(got[row], dense_linear.evaluate(f, cols, KINDS, time, seconds))
    # the worked spike example through the API: F[0.25s, 0.75s] x at t_0
    spike = Spec("lin", Eventually(s(0.25, 0.75), pos(X)), SCHEMA)
    zeros = np.zeros(3)
    value = dense.value(spike, {"x": np.array([0.0, 4.0, 0.0]), "y": zeros, "b": zeros,
                                "c": zeros}, np.array([0.0, 1.0, 3.0]), interpolation="linear")
    assert float(value) == 3.0


def test_bool_only_formulas_agree_with_constant_interpolation() -> None:
    # a bool signal is held whatever the interpolation, so on formulas of bools alone the two
    # engines compute the same signal, between the samples too (nested windows read there)
    constant = pytest.importorskip("stlc.dense_constant")
    time = np.array([0.0, 0.1, 0.2, 0.3, 0.45, 0.5, 0.8])  # 0.1 steps that round in binary
    b = np.array([1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0])
    c = np.array([0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0])
    formulas = [
        Eventually(s(0.1, 0.2), Always(s(0, 0.1), B)),
        Until(s(0, 0.3), B, Historically(s(0.1, 0.1), C)),
        Release(s(0.1, INF), Once(s(0, 0.2), C), B),
        Since(s(0.1, 0.4), Eventually(s(0.1, 0.1), B), ast.Iff(B, C)),
        Historically(s(0, 0.3), Until(s(0.1, 0.2), C, B)),
    ]
    cols = {"b": b, "c": c}
    kinds = {"b": "bool", "c": "bool"}
    for f in formulas:
        assert np.array_equal(dense_linear.evaluate(f, cols, kinds, time, seconds),
                              constant.evaluate(f, cols, kinds, time, seconds)), f
