"""A naive robustness evaluator written straight from docs/semantics.md, for tests only.

What goes in: a resolved formula (`stlc.ast` nodes), a schema and one trace as a mapping
`name -> list of T floats`.
What comes out: the robustness signal as a list of T Python floats.

Deliberately slow and literal: every window is a loop over the steps the definition names,
on the AST (not the IR), so it shares no code with the kernels. min and max propagate NaN.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

from stlc import ast, operators

INF = math.inf


def nmin(values: Iterable[float]) -> float:
    """min with NaN propagation; +inf for no values."""
    out = INF
    for v in values:
        if math.isnan(v):
            return math.nan
        out = min(out, v)
    return out


def nmax(values: Iterable[float]) -> float:
    out = -INF
    for v in values:
        if math.isnan(v):
            return math.nan
        out = max(out, v)
    return out


def evaluate(node: ast.Node, trace: Mapping[str, Sequence[float]], steps: int) -> list[float]:
    """The robustness (or, for an arithmetic node, the value) of `node` at t = 0..steps-1."""
    return [rho(node, trace, steps, t) for t in range(steps)]


def _bounds(interval: ast.Interval | None) -> tuple[int, float]:
    if interval is None:
        return 0, INF
    return int(interval.lo), interval.hi


def arith(node: ast.Node, trace: Mapping[str, Sequence[float]], t: int) -> float:
    match node:
        case ast.Num(value=v):
            return float(v)
        case ast.Name(id=name):
            return float(trace[name][t])
        case ast.Neg(operand=o):
            return -arith(o, trace, t)
        case ast.BinOp(op=op, left=a, right=b):
            x, y = arith(a, trace, t), arith(b, trace, t)
            if op == "+":
                return x + y
            if op == "-":
                return x - y
            if op == "*":
                return x * y
            if y == 0:  # IEEE division, as numpy and torch do it
                return math.nan if x == 0 or math.isnan(x) else math.copysign(INF, x) * (
                    math.copysign(1.0, y))
            return x / y
        case ast.Call(func="abs", args=(a,)):
            return abs(arith(a, trace, t))
        case ast.Call(func="min", args=args):
            return nmin(arith(a, trace, t) for a in args)
        case ast.Call(func="max", args=args):
            return nmax(arith(a, trace, t) for a in args)
    raise AssertionError(f"not arithmetic: {node}")


def rho(node: ast.Node, trace: Mapping[str, Sequence[float]], steps: int, t: int) -> float:
    """Robustness of `node` at step t, each case one line of docs/semantics.md."""
    last = steps - 1

    def r(n: ast.Node, at: int) -> float:
        return rho(n, trace, steps, at)

    match node:
        case ast.BoolConst(value=v):
            return INF if v else -INF
        case ast.Name(id=name):
            v = float(trace[name][t])
            return v if math.isnan(v) else (INF if v != 0 else -INF)
        case ast.Compare(op="<" | "<=", left=a, right=b):
            return arith(b, trace, t) - arith(a, trace, t)
        case ast.Compare(op=">" | ">=", left=a, right=b):
            return arith(a, trace, t) - arith(b, trace, t)
        case ast.Not(operand=o):
            return -r(o, t)
        case ast.And(left=a, right=b):
            return nmin([r(a, t), r(b, t)])
        case ast.Or(left=a, right=b):
            return nmax([r(a, t), r(b, t)])
        case ast.Implies(left=a, right=b):
            return nmax([-r(a, t), r(b, t)])
        case ast.Iff(left=a, right=b):
            x, y = r(a, t), r(b, t)
            return nmin([nmax([-x, y]), nmax([-y, x])])
        case ast.Temporal(op=operators.ALWAYS, interval=i, operand=o):
            lo, hi = _bounds(i)
            return nmin(r(o, s) for s in range(t + lo, int(min(t + hi, last)) + 1))
        case ast.Temporal(op=operators.EVENTUALLY, interval=i, operand=o):
            lo, hi = _bounds(i)
            return nmax(r(o, s) for s in range(t + lo, int(min(t + hi, last)) + 1))
        case ast.Temporal(op=operators.HISTORICALLY, interval=i, operand=o):
            lo, hi = _bounds(i)
            return nmin(r(o, s) for s in range(int(max(t - hi, 0)), t - lo + 1))
        case ast.Temporal(op=operators.ONCE, interval=i, operand=o):
            lo, hi = _bounds(i)
            return nmax(r(o, s) for s in range(int(max(t - hi, 0)), t - lo + 1))
        case ast.Temporal(op=operators.NEXT, operand=o):
            return r(o, t + 1) if t + 1 <= last else -INF
        case ast.BinaryTemporal(op=operators.UNTIL, interval=i, left=a, right=b):
            lo, hi = _bounds(i)
            return nmax(
                nmin([r(b, s), nmin(r(a, u) for u in range(t, s))])
                for s in range(t + lo, int(min(t + hi, last)) + 1)
            )
        case ast.BinaryTemporal(op=operators.RELEASE, interval=i, left=a, right=b):
            lo, hi = _bounds(i)
            return nmin(
                nmax([r(b, s), nmax(r(a, u) for u in range(t, s))])
                for s in range(t + lo, int(min(t + hi, last)) + 1)
            )
        case ast.BinaryTemporal(op=operators.SINCE, interval=i, left=a, right=b):
            lo, hi = _bounds(i)
            return nmax(
                nmin([r(b, s), nmin(r(a, u) for u in range(s + 1, t + 1))])
                for s in range(int(max(t - hi, 0)), t - lo + 1)
            )
    raise AssertionError(f"not a formula: {node}")
