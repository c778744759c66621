"""Constructors of the temporal nodes for tests, one per operator, in the old classes' shape.

What goes in: an interval (None when unwritten) and the operands, as `ast.Temporal` and
`ast.BinaryTemporal` take them after their operator's row. What comes out: the generic node
carrying the row of `stlc.operators` (so `Always(i, f) == ast.Temporal(operators.ALWAYS, i, f)`).
They are plain callables, so hypothesis strategies build them like classes
(`st.builds(Always, intervals, f)`); to match or test a node, compare its `op`
(`node.op == operators.ALWAYS`, or `case ast.Temporal(op=operators.ALWAYS)`).
"""

from __future__ import annotations

from collections.abc import Callable

from stlc import ast, operators
from stlc.ast import NO_SPAN, Interval, Node, Span
from stlc.operators import Operator

Unary = Callable[..., ast.Temporal]
Binary = Callable[..., ast.BinaryTemporal]


def _unary(op: Operator) -> Unary:
    def make(interval: Interval | None, operand: Node, span: Span = NO_SPAN) -> ast.Temporal:
        return ast.Temporal(op, interval, operand, span)
    make.__name__ = make.__qualname__ = op.keyword.capitalize()
    return make


def _binary(op: Operator) -> Binary:
    def make(interval: Interval | None, left: Node, right: Node,
             span: Span = NO_SPAN) -> ast.BinaryTemporal:
        return ast.BinaryTemporal(op, interval, left, right, span)
    make.__name__ = make.__qualname__ = op.keyword.capitalize()
    return make


def Next(operand: Node, span: Span = NO_SPAN) -> ast.Temporal:
    """`next f`: no interval."""
    return ast.Temporal(operators.NEXT, None, operand, span)


Always = _unary(operators.ALWAYS)
Eventually = _unary(operators.EVENTUALLY)
Historically = _unary(operators.HISTORICALLY)
Once = _unary(operators.ONCE)
Until = _binary(operators.UNTIL)
Release = _binary(operators.RELEASE)
Since = _binary(operators.SINCE)

FUTURE_TWIN = {operators.HISTORICALLY: operators.ALWAYS, operators.ONCE: operators.EVENTUALLY,
               operators.SINCE: operators.UNTIL}
"""Each past-time operator's future twin (same lattice, time reversed)."""


def has_op(node: Node, op: Operator) -> bool:
    """Whether `node` is a temporal node of operator `op`."""
    return isinstance(node, ast.Temporal | ast.BinaryTemporal) and node.op == op


def node_name(node: Node) -> str:
    """A node's kind for a test id: the operator's name (`Always`), else the class's."""
    if isinstance(node, ast.Temporal | ast.BinaryTemporal):
        return node.op.keyword.capitalize()
    return type(node).__name__
