"""Differential property tests for dense time: random formulas x random irregular timestamps,
both interpolations, `stlc.dense.signal` (and `Kernel.signal(trace, time=...)`) against the
reference `tests/dense_reference.py` (docs/semantics.md, "Dense time", as brute force).

How they are compared:
- `constant`: **exactly** (bit for bit). Nothing is interpolated: every value is a sample value
  through min/max and the same IEEE arithmetic, and windows compare times. Every timestamp and
  bound drawn is a multiple of 2^-20 s (coarse ones of 1/8 s, so ties such as t_j = t_k + b
  really happen; fine ones at random, so they rarely do), so every sum and difference of
  times is exact in float64 and the engines' tolerance for near-ties (docs/semantics.md,
  "Times in floating point") never meets a pair of instants that differ without being equal:
  exact real comparison, which the reference does, and the engines' agree. (Random floats
  such as 0.99999 and 1.49999 = fl(0.99999 + 0.5) are 2^-53 short of a tie: the engines call
  that a tie and the literal definition does not.)
- `linear`: within 1e-9 (relative, and absolute near 0). The reference is exact rational
  arithmetic; an engine computes crossing points and interpolated values in float64, so a
  value read at a crossing point or between samples is rounded there, and a predicate's
  arithmetic at the samples is IEEE in the engine and exact in the reference.

Formulas: `formula_strategies.formulas()` over its SCHEMA without `next` (no dense meaning),
with the intervals either in steps (schema `dt` = 0.25 s) or rescaled into seconds. Traces:
`traces()`, values on a quarter grid (ties) or Gaussian. The run over thousands of formulas
is `test_thousands_of_formulas`, in the slow tier (tests/slow_tier.py).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from dense_reference import evaluate, seconds_bounds, step_bounds
from formula_strategies import SCHEMA, as_mapping, expressions, formulas, intervals, traces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from temporal_nodes import Always, Eventually, Release, Since, Until, has_op

import stlc
from stlc import ast, dense, operators
from stlc.program import Spec
from stlc.schema import Schema

DT = 0.25
STEPS_SCHEMA = Schema.from_signals("props", {"x": "float", "y": "float", "b": "bool"}, dt=DT)
KINDS = {s.name: s.type for s in SCHEMA.signals}
FAST = settings(max_examples=120, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])


def _uses_next(node: ast.Node) -> bool:
    return has_op(node, operators.NEXT) or any(_uses_next(c) for c in ast.children(node))


def in_seconds(node: ast.Node, scale: float) -> ast.Node:
    """node with every interval [lo, hi] (steps) rewritten as [lo * scale s, hi * scale s]."""
    match node:
        case ast.Temporal(op=op, interval=i, operand=o):
            return ast.Temporal(op, _scaled(i, scale), in_seconds(o, scale))
        case ast.BinaryTemporal(op=op, interval=i, left=a, right=b):
            return ast.BinaryTemporal(op, _scaled(i, scale), in_seconds(a, scale),
                                      in_seconds(b, scale))
        case ast.Not(operand=o):
            return ast.Not(in_seconds(o, scale))
        case ast.And(left=a, right=b) | ast.Or(left=a, right=b) | ast.Implies(left=a, right=b) \
                | ast.Iff(left=a, right=b):
            return type(node)(in_seconds(a, scale), in_seconds(b, scale))
    return node


def _scaled(interval: ast.Interval | None, scale: float) -> ast.Interval | None:
    if interval is None:
        return None
    return ast.Interval(interval.lo * scale, interval.hi * scale, seconds=True)


dense_formulas = formulas().filter(lambda f: not _uses_next(f))
dyadic_gaps = st.sampled_from([0.125, 0.25, 0.375, 0.5, 1.0, 2.0])
FINE = 2.0 ** -20
real_gaps = st.integers(round(0.01 / FINE), round(2.0 / FINE)).map(lambda k: k * FINE)


@st.composite
def timestamps(draw: st.DrawFn, steps: int) -> np.ndarray:
    """Strictly increasing times: random start (negative too), random gaps, on a grid of
    1/8 s or of 2^-20 s (see the module docstring)."""
    if draw(st.booleans()):
        start = draw(st.integers(-32, 32)) * 0.125
        gaps = draw(st.lists(dyadic_gaps, min_size=steps - 1, max_size=steps - 1))
    else:
        start = draw(st.integers(round(-10 / FINE), round(10 / FINE))) * FINE
        gaps = draw(st.lists(real_gaps, min_size=steps - 1, max_size=steps - 1))
    time = np.cumsum([start, *gaps])
    assert np.all(np.diff(time) > 0)
    return time


@st.composite
def cases(draw: st.DrawFn) -> tuple[Spec, np.ndarray, np.ndarray, Any]:
    """A spec (step bounds with the schema's dt, or seconds bounds without a dt), a (T, 3)
    trace, its (T,) times, and the reference's `bounds`."""
    formula = draw(dense_formulas)
    steps = draw(st.integers(1, 12))
    trace = draw(traces(steps))
    time = draw(timestamps(steps))
    if draw(st.booleans()):
        return Spec("prop", formula, STEPS_SCHEMA), trace, time, step_bounds(DT)
    scale = draw(st.sampled_from([0.125, 0.25, 0.5, 1.0, 0.375, 0.625]))
    return Spec("prop", in_seconds(formula, scale), SCHEMA), trace, time, seconds_bounds


def reference(spec: Spec, trace: np.ndarray, time: np.ndarray, bounds: Any,
              interpolation: str) -> np.ndarray:
    return evaluate(spec.formula, as_mapping(trace), KINDS, time.tolist(), bounds,
                    interpolation)  # type: ignore[arg-type]


def agree(got: np.ndarray, want: np.ndarray, interpolation: str) -> None:
    if interpolation == "constant":
        np.testing.assert_array_equal(got, want)
    else:
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def check_case(case: tuple[Spec, np.ndarray, np.ndarray, Any], interpolation: str) -> None:
    spec, trace, time, bounds = case
    want = reference(spec, trace, time, bounds, interpolation)
    got = np.asarray(dense.signal(spec, trace, time, interpolation))
    assert got.shape == want.shape and got.dtype == np.float64
    agree(got, want, interpolation)
    agree(np.asarray(dense.value(spec, trace, time, interpolation)), want[0], interpolation)


@pytest.mark.parametrize("interpolation", ["constant", "linear"])
def test_dense_signal_equals_the_reference(interpolation: str) -> None:
    @FAST
    @given(cases())
    def check(case: tuple[Spec, np.ndarray, np.ndarray, Any]) -> None:
        check_case(case, interpolation)

    check()


@pytest.mark.parametrize("interpolation", ["constant", "linear"])
def test_kernel_signal_with_time_equals_the_reference(interpolation: str) -> None:
    """`stlc.compile(spec).signal(trace, time=ts, interpolation=...)`, step bounds via `dt`,
    a batch of three traces with one time axis each ((B, T) times), and `kernel(...)` at t_0."""
    @settings(FAST, max_examples=40)
    @given(dense_formulas, st.integers(1, 9), st.data())
    def check(formula: ast.Node, steps: int, data: st.DataObject) -> None:
        spec = Spec("prop", formula, STEPS_SCHEMA)
        batch = np.stack([data.draw(traces(steps)) for _ in range(3)])
        times = np.stack([data.draw(timestamps(steps)) for _ in range(3)])
        want = np.stack([reference(spec, tr, ts, step_bounds(DT), interpolation)
                         for tr, ts in zip(batch, times, strict=True)])
        kernel = stlc.compile(spec)
        agree(np.asarray(kernel.signal(batch, time=times, interpolation=interpolation)), want,
              interpolation)
        agree(np.asarray(kernel(batch, time=times, interpolation=interpolation)), want[:, 0],
              interpolation)
        shared = np.stack([reference(spec, tr, times[0], step_bounds(DT), interpolation)
                           for tr in batch])
        agree(np.asarray(dense.signal(spec, batch, times[0], interpolation)), shared,
              interpolation)

    check()


names = st.sampled_from([ast.Name("x"), ast.Name("y")])
shifted = st.one_of(names, st.builds(lambda n, c: ast.BinOp("-", n, ast.Num(c)), names,
                                     st.sampled_from([0.25, -0.5, 1.0])))
kinked = st.one_of(  # a crossing point or a product's interpolant between samples
    st.builds(lambda f, a, b: ast.Call(f, (a, b)), st.sampled_from(["min", "max"]), names,
              shifted),
    st.builds(lambda a: ast.Call("abs", (a,)), shifted),
    st.builds(lambda a, b: ast.BinOp("*", a, b), names, shifted))
compare = st.builds(ast.Compare, st.sampled_from(["<", ">"]), st.one_of(kinked, expressions()),
                    st.builds(ast.Num, st.sampled_from([-0.5, 0.0, 0.25, 1.0])))
windowed = st.one_of(
    st.builds(Always, intervals, compare), st.builds(Eventually, intervals, compare),
    st.builds(Until, intervals, compare, compare), st.builds(Release, intervals, compare, compare),
    st.builds(Since, intervals, compare, compare))


@st.composite
def arithmetic_cases(draw: st.DrawFn) -> tuple[Spec, np.ndarray, np.ndarray, Any]:
    """One temporal operator over predicates on arithmetic (abs, min, max, products): where a
    crossing point or a product's interpolant decides the value."""
    steps = draw(st.integers(2, 8))
    return (Spec("prop", draw(windowed), STEPS_SCHEMA), draw(traces(steps)),
            draw(timestamps(steps)), step_bounds(DT))


@pytest.mark.parametrize("interpolation", ["constant", "linear"])
def test_arithmetic_under_one_operator_equals_the_reference(interpolation: str) -> None:
    @FAST
    @given(arithmetic_cases())
    def check(case: tuple[Spec, np.ndarray, np.ndarray, Any]) -> None:
        check_case(case, interpolation)

    check()


@pytest.mark.parametrize("interpolation", ["constant", "linear"])
def test_thousands_of_formulas(interpolation: str) -> None:
    """The same property as `test_dense_signal_equals_the_reference`, 2500 formulas each."""
    @settings(FAST, max_examples=2500)
    @given(cases())
    def check(case: tuple[Spec, np.ndarray, np.ndarray, Any]) -> None:
        check_case(case, interpolation)

    check()


def test_in_seconds_keeps_the_formula() -> None:
    f = ast.Temporal(operators.ALWAYS, ast.Interval(2, math.inf), ast.BoolConst(True))
    assert in_seconds(f, 0.5) == ast.Temporal(operators.ALWAYS,
                                              ast.Interval(1.0, math.inf, seconds=True),
                                              ast.BoolConst(True))
