"""The dense-time reference (`tests/dense_reference.py`) against values worked out by hand from
docs/semantics.md ("Dense time"), and against today's discrete kernels: constant
interpolation on a uniform trace equals discrete time for every operator but `since` wherever
each temporal operator's operands are held (sample-and-hold), dense `since` is never above
discrete `since`, and the one case the docs name where nesting makes them differ.

Each hand-worked case names its trace and says in a comment how the numbers follow from the
definitions, for both interpolations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from dense_reference import evaluate, seconds_bounds, step_bounds
from formula_strategies import SCHEMA, as_mapping, formulas, intervals, traces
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
    has_op,
)

import stlc
from stlc import ast, operators
from stlc.program import Spec

INF = math.inf
x, y, b = ast.Name("x"), ast.Name("y"), ast.Name("b")
KINDS = {"x": "float", "y": "float", "b": "bool"}
FAST = settings(max_examples=200, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def secs(lo: float, hi: float) -> ast.Interval:
    return ast.Interval(lo, hi, seconds=True)


def gt(e: ast.Node, c: float) -> ast.Compare:
    return ast.Compare(">", e, ast.Num(c))


def rho(formula: ast.Node, time: list[float], interpolation: str, **columns: list[float]
        ) -> list[float]:
    return evaluate(formula, columns, KINDS, time, seconds_bounds,
                    interpolation).tolist()  # type: ignore[arg-type]


# Trace A: t = [0, 1, 3], x = [0, 2, -2], y = [1, -1, 1]. Constant: x = 0 on [0, 1), 2 on
# [1, 3), -2 at 3. Linear: x = 2t on [0, 1], 2 - 2(t - 1) on [1, 3]; y = 1 - 2t, then t - 2.
A = {"time": [0.0, 1.0, 3.0], "x": [0.0, 2.0, -2.0], "y": [1.0, -1.0, 1.0]}
P, Q = gt(x, 0.5), gt(y, 0.0)

CASES_A = [
    # the predicate itself: the samples
    (P, [-0.5, 1.5, -2.5], [-0.5, 1.5, -2.5]),
    # G[0,1.5] at 1: constant x = 2 on [1, 2.5]; linear min at 2.5, x = -1 -> -1.5
    (Always(secs(0, 1.5), P), [-0.5, 1.5, -2.5], [-0.5, -1.5, -2.5]),
    # F[0.5,1] at 0: x(1) = 2 in [0.5, 1]; at 1 linear x(1.5) = 1; at 3 [3.5, 4] misses D
    (Eventually(secs(0.5, 1), P), [1.5, 1.5, -INF], [1.5, 0.5, -INF]),
    # H[0,1] at 3: [2, 3]: constant {2, -2}, linear from 0 to -2 -> -2.5 both
    (Historically(secs(0, 1), P), [-0.5, -0.5, -2.5], [-0.5, -0.5, -2.5]),
    # O[1,2] at 0: [-2, -1] misses D; at 1 only s = 0; at 3 [1, 2]: max x = 2
    (Once(secs(1, 2), P), [-INF, -0.5, 1.5], [-INF, -0.5, 1.5]),
    # U at 1, linear: min(t' - 2, 3.5 - 2t') peaks at t' = 11/6 with -1/6; constant: witness
    # t' = 3 (y = 1), inner x - 0.5 = 1.5 on [1, 3)
    (Until(None, P, Q), [1.0, 1.0, 1.0], [1.0, -1 / 6, 1.0]),
    # S at 1, constant: t' in [0, 1) has inner (t', 1] reading x = 0 -> -0.5; t' = 1 gives
    # y = -1. Linear: min(1 - 2t', 2t' - 0.5) peaks at t' = 3/8 with 0.25
    (Since(None, P, Q), [1.0, -0.5, 1.0], [1.0, 0.25, 1.0]),
    # R at 0 = inf over t' of max(y(t'), sup over [0, t') of x - 0.5). Constant: t' = 1 gives
    # max(-1, -0.5). Linear: max(1 - 2t', 2t' - 0.5) is least at t' = 3/8, 0.25. At 1: the
    # witness t' = 1 itself, y = -1 (sup over the empty [1, 1) is -inf)
    (Release(None, P, Q), [-0.5, -1.0, 1.0], [0.25, -1.0, 1.0]),
    # U[1,1] at 0: t' = 1, y = -1; at 1: t' = 2, constant y = -1; linear y(2) = 0, and the
    # inner inf over [1, 2) of x - 0.5 (falling from 1.5) is its limit at 2, -0.5; at 3 the
    # witness 4 is outside D
    (Until(secs(1, 1), P, Q), [-1.0, -1.0, -INF], [-1.0, -0.5, -INF]),
]


@pytest.mark.parametrize(("formula", "constant", "linear"), CASES_A,
                         ids=[str(i) for i in range(len(CASES_A))])
def test_hand_worked_trace_a(formula: ast.Node, constant: list[float],
                             linear: list[float]) -> None:
    cols = {"x": A["x"], "y": A["y"]}
    assert rho(formula, A["time"], "constant", **cols) == constant
    np.testing.assert_allclose(rho(formula, A["time"], "linear", **cols), linear,
                               rtol=0, atol=1e-15)


def test_bool_is_sample_and_hold_under_both() -> None:
    # b = [1, 0, 1] at [0, 1, 3]: b(1.5) = 0 under linear interpolation too
    time, cols = [0.0, 1.0, 3.0], {"b": [1.0, 0.0, 1.0]}
    for interp in ("constant", "linear"):
        assert rho(Eventually(secs(0.5, 0.5), b), time, interp, **cols) == [INF, -INF, -INF]
        assert rho(Always(secs(0, 2), b), time, interp, **cols) == [-INF, -INF, INF]
        # the last sample's truth holds at t_end only
        assert rho(Once(secs(0, 0.5), b), time, interp, **cols) == [INF, INF, INF]


def test_product_and_quotient_are_interpolated_between_breakpoints() -> None:
    # x = [0, 1], y = [1, 2] at [0, 1]. Linear: (x*x)(0.5) is the interpolant of 0 and 1,
    # 0.5 (the product of the interpolants would be 0.25); (x/y)(0.5) interpolates 0 and 0.5,
    # 0.25 (not 0.5 / 1.5); x*2 is exact, 1. Constant: x(0.5) = 0.
    time, cols = [0.0, 1.0], {"x": [0.0, 1.0], "y": [1.0, 2.0]}
    at_half = secs(0.5, 0.5)
    square = Eventually(at_half, gt(ast.BinOp("*", x, x), 0.25))
    ratio = Eventually(at_half, gt(ast.BinOp("/", x, y), 0.0))
    double = Eventually(at_half, gt(ast.BinOp("*", x, ast.Num(2.0)), 0.0))
    assert rho(square, time, "linear", **cols) == [0.25, -INF]
    assert rho(ratio, time, "linear", **cols) == [0.25, -INF]
    assert rho(double, time, "linear", **cols) == [1.0, -INF]
    assert rho(square, time, "constant", **cols) == [-0.25, -INF]


def test_crossing_points_are_breakpoints() -> None:
    # x = [-1, 1] at [0, 2]: linear abs(x) = |t - 1| is 0 at t = 1, not a sample time.
    # x = [0, 2], y = [2, 0]: min(x, y) peaks at t = 1 with 1; so does (x > 0) and (y > 0).
    time = [0.0, 2.0]
    assert rho(Always(None, gt(ast.Call("abs", (x,)), 0.25)), time, "linear",
               x=[-1.0, 1.0]) == [-0.25, 0.75]
    assert rho(Always(None, gt(ast.Call("abs", (x,)), 0.25)), time, "constant",
               x=[-1.0, 1.0]) == [0.75, 0.75]
    cols = {"x": [0.0, 2.0], "y": [2.0, 0.0]}
    peak = Eventually(None, gt(ast.Call("min", (x, y)), 0.0))
    assert rho(peak, time, "linear", **cols) == [1.0, 0.0]
    assert rho(peak, time, "constant", **cols) == [0.0, 0.0]
    both = Eventually(None, ast.And(gt(x, 0.0), gt(y, 0.0)))
    assert rho(both, time, "linear", **cols) == [1.0, 0.0]
    # and a product of a crossing: (min(x, y) * 2)(1) = 2, read at the crossing point
    assert rho(Eventually(secs(1, 1), gt(ast.BinOp("*", ast.Call("min", (x, y)), ast.Num(2.0)),
                                          0.0)), time, "linear", **cols) == [2.0, -INF]


def test_empty_windows_and_one_sample() -> None:
    # one sample at t = 5: D = {5}; a window missing D is empty (+inf / -inf)
    time, cols = [5.0], {"x": [2.0], "y": [-1.0]}
    for interp in ("constant", "linear"):
        assert rho(Always(secs(0, 1), gt(x, 0)), time, interp, **cols) == [2.0]
        assert rho(Always(secs(1, 2), gt(x, 0)), time, interp, **cols) == [INF]
        assert rho(Eventually(secs(1, 2), gt(x, 0)), time, interp, **cols) == [-INF]
        assert rho(Historically(secs(0.5, INF), gt(x, 0)), time, interp, **cols) == [INF]
        assert rho(Until(None, gt(x, 0), gt(y, 0)), time, interp, **cols) == [-1.0]
        assert rho(Since(None, gt(x, 0), gt(y, 0)), time, interp, **cols) == [-1.0]
        assert rho(Release(secs(1, 2), gt(x, 0), gt(y, 0)), time, interp, **cols) == [INF]


def test_until_inner_range_is_strict() -> None:
    # t = [0, 2], x = [1, -1], y = [-1, 1], constant: at 0 the witness t' = 2 has y = 1, and
    # x = 1 on [0, 2) -- x = -1 at t' itself is not read -- so 1 (non-strict would be -1)
    time, cols = [0.0, 2.0], {"x": [1.0, -1.0], "y": [-1.0, 1.0]}
    assert rho(Until(None, gt(x, 0), gt(y, 0)), time, "constant", **cols) == [1.0, 1.0]


def test_since_at_a_jump_differs_from_discrete() -> None:
    # t = [0, 1, 2], x = [-1, 1, 1], y = [1, -1, -1], constant. At t = 2 the only witness
    # with y > 0 is t' in [0, 1), and (t', 2] holds x = -1 on (t', 1): dense -1. Discrete:
    # witness step 0, inner steps 1..2 read x = 1, 1: min(1, 1, 1) = 1.
    formula = Since(None, gt(x, 0), gt(y, 0))
    time, cols = [0.0, 1.0, 2.0], {"x": [-1.0, 1.0, 1.0], "y": [1.0, -1.0, -1.0]}
    assert rho(formula, time, "constant", **cols) == [1.0, -1.0, -1.0]
    trace = np.array([cols["x"], cols["y"], [0.0, 0.0, 0.0]]).T
    assert stlc.compile(Spec("s", formula, SCHEMA)).signal(trace).tolist() == [1.0, 1.0, 1.0]


def test_next_is_refused() -> None:
    with pytest.raises(ValueError, match="`next` has no meaning in dense time"):
        rho(Next(gt(x, 0)), [0.0, 1.0], "constant", x=[1.0, 2.0])


def _uses(node: ast.Node, op: operators.Operator) -> bool:
    return has_op(node, op) or any(_uses(c, op) for c in ast.children(node))


def _unheld(node: ast.Node) -> bool:
    """Whether node's robustness may fail to be constant on [t_j, t_j+1) of a uniform trace
    (constant interpolation): it has a `since`, or a future operator with a lower bound > 0
    (empty just after t_end - a), anywhere in it."""
    if isinstance(node, ast.Temporal | ast.BinaryTemporal) and (
            node.op == operators.SINCE or (node.op.direction == "future" and node.interval
                                           is not None and node.interval.lo > 0)):
        return True
    return any(_unheld(c) for c in ast.children(node))


def _held_operands(node: ast.Node) -> bool:
    """Whether every temporal operator in node has held operands (docs/semantics.md, "Agreement
    with discrete time"): then the dense value at each sample time is the discrete one."""
    if isinstance(node, ast.Temporal | ast.BinaryTemporal):
        return not any(_unheld(c) for c in ast.children(node))
    return all(_held_operands(c) for c in ast.children(node))


KINDS_SCHEMA = {s.name: s.type for s in SCHEMA.signals}
uniform = st.tuples(st.sampled_from([0.125, 0.5, 1.0, 2.0]), st.integers(-16, 16))
agreeing = formulas().filter(lambda f: not (_uses(f, operators.NEXT) or _uses(
    f, operators.SINCE)) and _held_operands(f))


@FAST
@given(agreeing, st.integers(1, 12), uniform, st.data())
def test_constant_on_a_uniform_trace_is_discrete(formula: ast.Node, steps: int,
                                                 grid: tuple[float, int],
                                                 data: st.DataObject) -> None:
    """Constant interpolation, t_k = t_0 + k dt (any start), bounds k dt: exactly the discrete
    numpy kernel's signal, for every operator but `since` (and `next`, refused), whenever
    every temporal operator's operands are held."""
    trace = data.draw(traces(steps))
    dt, start = grid
    time = [start * 0.25 + k * dt for k in range(steps)]  # exact in binary
    want = stlc.compile(Spec("p", formula, SCHEMA)).signal(trace)
    got = evaluate(formula, as_mapping(trace), KINDS_SCHEMA, time, step_bounds(dt), "constant")
    np.testing.assert_array_equal(got, want)


def test_an_operand_emptied_between_samples_is_not_discrete() -> None:
    """The exception docs/semantics.md names: at t = 0.5, b is false and `eventually[1, 1]`
    has run off D, so `always[0, 1]` reads -inf there, which no sample holds."""
    formula = Always(ast.Interval(0, 1), ast.Or(b, Eventually(ast.Interval(1, 1), gt(x, 0))))
    trace = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 1.0]])
    assert stlc.compile(Spec("p", formula, SCHEMA)).signal(trace).tolist() == [3.0, INF]
    got = evaluate(formula, as_mapping(trace), KINDS_SCHEMA, [0.0, 1.0], step_bounds(1.0),
                   "constant")
    assert got.tolist() == [-INF, INF]


held = formulas(max_leaves=3).filter(
    lambda f: not _uses(f, operators.NEXT) and not _unheld(f))


@FAST
@given(intervals, held, held, st.integers(1, 12), st.data())
def test_dense_since_is_at_most_discrete(interval: ast.Interval | None, f: ast.Node,
                                         g: ast.Node, steps: int, data: st.DataObject) -> None:
    """On a uniform trace, dense `f since g` <= discrete (the inner range (t', t] also reads
    the witness's own segment), for held operands (which agree exactly)."""
    formula = Since(interval, f, g)
    trace = data.draw(traces(steps))
    time = [k * 0.5 for k in range(steps)]
    want = stlc.compile(Spec("p", formula, SCHEMA)).signal(trace)
    got = evaluate(formula, as_mapping(trace), KINDS_SCHEMA, time, step_bounds(0.5), "constant")
    assert np.all(got <= want)


def _no_product_no_bool(node: ast.Node) -> bool:
    if (isinstance(node, ast.BinOp) and node.op == "*") or has_op(node, operators.NEXT) or (
            isinstance(node, ast.Name) and node.id == "b"):
        return False
    return all(_no_product_no_bool(c) for c in ast.children(node))


def _lipschitz(node: ast.Node, slope: dict[str, float]) -> float:
    """A Lipschitz constant in t of node's signal (linear interpolation, no bool, no product):
    sums for + and -, scaled for / c, the largest operand's for everything else (a window's
    inf or sup of an L-Lipschitz signal is L-Lipschitz in t)."""
    match node:
        case ast.Num():
            return 0.0
        case ast.Name(id=name):
            return slope[name]
        case ast.BinOp(op="+" | "-", left=a, right=c) | ast.Compare(left=a, right=c):
            return _lipschitz(a, slope) + _lipschitz(c, slope)
        case ast.BinOp(op="/", left=a, right=ast.Num(value=v)):
            return _lipschitz(a, slope) / abs(v)
    return max((_lipschitz(c, slope) for c in ast.children(node)), default=0.0)


def _count(node: ast.Node) -> int:
    return 1 + sum(_count(c) for c in ast.children(node))


def _rescaled(node: ast.Node, k: int) -> ast.Node:
    """node with every (step) interval multiplied by k."""
    match node:
        case ast.Temporal(op=op, interval=i, operand=o):
            return ast.Temporal(op, None if i is None else ast.Interval(i.lo * k, i.hi * k),
                                _rescaled(o, k))
        case ast.BinaryTemporal(op=op, interval=i, left=a, right=c):
            return ast.BinaryTemporal(op, None if i is None else ast.Interval(i.lo * k, i.hi * k),
                                      _rescaled(a, k), _rescaled(c, k))
        case ast.Not(operand=o):
            return ast.Not(_rescaled(o, k))
        case ast.And(left=a, right=c) | ast.Or(left=a, right=c) | ast.Implies(left=a, right=c) \
                | ast.Iff(left=a, right=c):
            return type(node)(_rescaled(a, k), _rescaled(c, k))
    return node


@settings(FAST, max_examples=60)
@given(formulas(bools=False, max_leaves=4).filter(_no_product_no_bool), st.integers(2, 7),
       st.data())
def test_linear_is_the_limit_of_fine_resampling(formula: ast.Node, steps: int,
                                                data: st.DataObject) -> None:
    """An independent check of the reference's linear interpolation: resample the linear
    trace every h = 1/512 s and evaluate in discrete time (bounds in steps of h); the two
    differ by at most a few Lipschitz constants times h (a window end, a crossing point, the
    inner range's strict end each move by less than h), so they agree as h -> 0."""
    trace = data.draw(traces(steps))
    ticks = np.cumsum([0, *data.draw(st.lists(st.integers(1, 8), min_size=steps - 1,
                                              max_size=steps - 1))])  # eighths of a second
    time = ticks / 8.0
    want = evaluate(formula, as_mapping(trace), KINDS_SCHEMA, time.tolist(), step_bounds(0.125),
                    "linear")
    m = 64
    grid = np.arange(ticks[-1] * m + 1) / (8.0 * m)
    fine = np.stack([np.interp(grid, time, trace[:, i]) for i in range(3)], axis=1)
    got = stlc.compile(Spec("p", _rescaled(formula, m), SCHEMA)).signal(fine)[ticks * m]
    slope = {name: float(np.max(np.abs(np.diff(trace[:, i]) / np.diff(time))))
             for i, name in enumerate(("x", "y"))}
    tol = 2 * _count(formula) * _lipschitz(formula, slope) / (8.0 * m) + 1e-9
    finite_ = ~np.isinf(want)
    assert np.array_equal(got[~finite_], want[~finite_]) and np.all(np.isfinite(got[finite_]))
    assert np.all(np.abs(got[finite_] - want[finite_]) <= tol), (got, want, tol)
