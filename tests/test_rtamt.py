"""Differential test against rtamt's discrete-time offline monitor (a test-only dependency).

On the fragment where the two semantics agree, rtamt's robustness signal must equal ours at
every step: predicates, `not`, `and`, `or`, `implies`, and the bounded and unbounded
`always`, `eventually`, `until` (strict in both), `historically`, `once`, `since`. Outside it
they differ by design, and the tests below pin the differences down:

* `next` at the last step: rtamt gives +inf (a weak next), we give -inf (docs/semantics.md).
* `iff`: rtamt uses -|a - b|; we use (a -> b) and (b -> a).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from temporal_nodes import Always, Eventually, Historically, Next, Once, Since, Until

import stlc
from stlc import ast, operators
from stlc.program import Spec
from stlc.schema import Schema

rtamt = pytest.importorskip("rtamt")

SCHEMA = Schema.from_signals("r", {"x": "float", "y": "float"})
BINARY = {ast.And: "and", ast.Or: "or", ast.Implies: "->"}


def to_rtamt(node: ast.Node) -> str:
    """Our AST in rtamt's syntax, for the shared fragment."""
    match node:
        case ast.Compare(op=op, left=ast.Name(id=name), right=ast.Num(value=v)):
            return f"({name} {op} {v!r})"
        case ast.Not(operand=o):
            return f"(not {to_rtamt(o)})"
        case ast.And() | ast.Or() | ast.Implies():
            return f"({to_rtamt(node.left)} {BINARY[type(node)]} {to_rtamt(node.right)})"
        case ast.Temporal(op=op, interval=i, operand=o) if op.interval == "window":
            return f"({op.keyword}{_interval(i)} {to_rtamt(o)})"
        case ast.BinaryTemporal(op=operators.UNTIL, interval=i, left=a, right=b):
            return f"({to_rtamt(a)} until{_interval(i)} {to_rtamt(b)})"
        case ast.BinaryTemporal(op=operators.SINCE, interval=i, left=a, right=b):
            return f"({to_rtamt(a)} since{_interval(i)} {to_rtamt(b)})"
    raise AssertionError(f"outside the shared fragment: {node}")


def _interval(i: ast.Interval | None) -> str:
    if i is None or (i.lo == 0 and math.isinf(i.hi)):
        return ""
    return f"[{int(i.lo)},{int(i.hi)}]"


def rtamt_signal(formula: ast.Node, trace: np.ndarray) -> list[float]:
    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = to_rtamt(formula)
    spec.parse()
    steps = trace.shape[0]
    result = spec.evaluate({"time": list(range(steps)), "x": trace[:, 0].tolist(),
                            "y": trace[:, 1].tolist()})
    return [float(v) for _, v in result]


intervals = st.one_of(
    st.none(),
    st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(0, 5), st.integers(0, 8)),
)
atoms = st.builds(ast.Compare, st.sampled_from(["<", ">"]),
                  st.sampled_from([ast.Name("x"), ast.Name("y")]),
                  st.builds(ast.Num, st.sampled_from([-0.5, 0.0, 0.5])))
shared = st.recursive(atoms, lambda f: st.one_of(
    st.builds(ast.Not, f), st.builds(ast.And, f, f), st.builds(ast.Or, f, f),
    st.builds(ast.Implies, f, f),
    *(st.builds(op, intervals, f) for op in (Always, Eventually, Historically, Once)),
    st.builds(Until, intervals, f, f), st.builds(Since, intervals, f, f),
), max_leaves=5)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(shared, st.sampled_from([2, 5, 12, 25]), st.integers(0, 2**32 - 1))  # rtamt fails at T=1
def test_agrees_with_rtamt(formula: ast.Node, steps: int, seed: int) -> None:
    trace = np.random.default_rng(seed).normal(size=(steps, 2))
    ours = stlc.compile(Spec("r", formula, SCHEMA)).signal(trace)
    np.testing.assert_allclose(ours, rtamt_signal(formula, trace), rtol=1e-12, atol=1e-12)


def test_known_differences() -> None:
    trace = np.array([[1.0, -2.0], [3.0, 0.5], [-1.0, 2.0]])
    x_pos = ast.Compare(">", ast.Name("x"), ast.Num(0.0))
    y_pos = ast.Compare(">", ast.Name("y"), ast.Num(0.0))
    nxt = rtamt.StlDiscreteTimeSpecification()
    nxt.declare_var("x", "float")
    nxt.spec = "next (x > 0.0)"
    nxt.parse()
    theirs = [v for _, v in nxt.evaluate({"time": [0, 1, 2], "x": trace[:, 0].tolist()})]
    ours = stlc.compile(Spec("n", Next(x_pos), SCHEMA)).signal(trace).tolist()
    assert ours[:-1] == theirs[:-1] == [3.0, -1.0]
    assert (ours[-1], theirs[-1]) == (-math.inf, math.inf)
    iff = stlc.compile(Spec("i", ast.Iff(x_pos, y_pos), SCHEMA)).signal(trace).tolist()
    assert iff == [-1.0, 0.5, -1.0]  # min(max(-x, y), max(-y, x)), not -|x - y|
