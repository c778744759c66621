"""Parameters (`param p in [LO, HI]`): their ranges, their uses, and their polarity.

What goes in: the `param` declarations of the file (through the `Scope`), the `Intervals` of
the file (a time parameter's range is resolved as an interval is), the `Report`; then, from
the typing pass, each use of a parameter (a number, or an interval bound), and finally each
spec's resolved formula.
What comes out: `ParamRanges`, which the typing pass asks for a parameter's range when it
meets a use (a value parameter: its range in base units; a time parameter: in integer steps,
or seconds in dense time) and for a parametric interval (`parametric_interval`); then
`spec_params`, each parameter a spec uses as a `stlc.program.Param` with its **polarity**:
whether the robustness rises (+1) or falls (-1) as the parameter rises, read off the
formula's structure. What makes a use unusable is reported:

- E0601: robustness not monotone in the parameter (`abs(x - p)`, `p * x`, `1 / p`);
- E0602: a parameter under `iff` (both sides count both ways);
- E0603: one parameter used with both polarities (`x < p and x > p`);
- E0604: a time parameter that can make its interval empty (`[tau, 5]`, `tau` up to 10);
- E0605: a parameter used as the wrong kind (a time in seconds as a number, one parameter
  as a number and as a bound, a parameter in a `const`);
- E0606: a value parameter's range that is inverted;
- E0005: a name as an interval bound that is no parameter (what the parser says for it in a
  file without parameters).

The polarity rules (each the sign of d rho / d p, for rho of docs/semantics.md): a parameter
counts +1; `-` and `not` and the left side of `implies` flip; `e1 < e2` is `e2 - e1`;
multiplying or dividing by a constant keeps or flips by the constant's sign; `+`, `min`,
`max`, `and`, `or` and the temporal operators' operands keep. A bound: for the operators
whose robustness is a max over the window (`eventually`, `once`, `until`, `since`) a higher
upper bound is a larger window, +1, a higher lower bound a smaller one, -1; the min ones
(`always`, its past twin and `release`) the other way round.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Literal

from stlc import ast
from stlc.ast import Span
from stlc.checker_fold import fold_constant
from stlc.checker_intervals import Intervals
from stlc.checker_report import Report
from stlc.checker_report import as_written as _num
from stlc.program import Param

Kind = Literal["value", "time"]


@dataclass(slots=True)
class _Resolved:
    """One parameter's range for one kind of use, or None when it is in error."""

    lo: float
    hi: float


@dataclass(slots=True)
class ParamRanges:
    """The file's parameters, resolved on first use of each kind."""

    decls: dict[str, ast.ParamDecl]
    intervals: Intervals
    report: Report
    dense: bool = False
    first_use: dict[str, tuple[Kind, Span]] = field(default_factory=dict)
    ranges: dict[tuple[str, Kind], _Resolved | None] = field(default_factory=dict)
    reported: set[tuple[str, str, int]] = field(default_factory=set)
    """The polarity errors reported, by code, parameter and place: a `let` used by two specs
    is reported once."""

    # uses -------------------------------------------------------------------------------------
    def value_use(self, name: str, span: Span) -> _Resolved | None:
        """A parameter where a number goes: its range in base units, or None (reported)."""
        decl = self.decls[name]
        if decl.seconds:
            self.report.error(
                "E0605", f"time parameter `{name}` is used as a number", span,
                label="a number of seconds, where a number goes",
                help=f"a parameter in seconds (`{_range_text(decl)}`) is an interval bound, "
                     f"e.g. `eventually[0, {name}]`; declare a value parameter without `s`")
            return None
        if not self.same_kind(name, "value", span):
            return None
        return self.resolve(name, "value")

    def time_use(self, name: str, span: Span) -> _Resolved | None:
        """A parameter as an interval bound: its range in steps (seconds in dense time)."""
        decl = self.decls[name]
        if decl.lo.unit or decl.hi.unit:
            self.report.error(
                "E0605", f"parameter `{name}` is an angle, not a time", span,
                label="an interval bound counts steps or seconds",
                help=f"declare the bound's parameter in steps (`param {name} in [0, 50]`) or "
                     f"seconds (`param {name} in [0s, 5s]`)")
            return None
        if not self.same_kind(name, "time", span):
            return None
        return self.resolve(name, "time")

    def same_kind(self, name: str, kind: Kind, span: Span) -> bool:
        first = self.first_use.setdefault(name, (kind, span))
        if first[0] == kind:
            return True
        was = "a number" if first[0] == "value" else "an interval bound"
        now = "a number" if kind == "value" else "an interval bound"
        self.report.error(
            "E0605", f"parameter `{name}` is used as {was} and as {now}", span,
            label=f"used as {now} here",
            notes=[f"`{name}` is used as {was} at line {first[1].line}, column "
                   f"{first[1].column}"],
            help="a parameter is either a value or a time: declare two parameters, one "
                 "for each use")
        return False

    def const_use(self, name: str, span: Span) -> None:
        self.report.error(
            "E0605", f"a const cannot use parameter `{name}`", span,
            label="a parameter, not a number known now",
            help=f"a const is a fixed number; use `{name}` in the spec itself, or `let` for "
                 "an expression over it")

    # ranges -----------------------------------------------------------------------------------
    def resolve(self, name: str, kind: Kind) -> _Resolved | None:
        key = (name, kind)
        if key not in self.ranges:
            self.ranges[key] = self._value(name) if kind == "value" else self._time(name)
        return self.ranges[key]

    def _value(self, name: str) -> _Resolved | None:
        decl = self.decls[name]
        lo, hi = decl.lo.si, decl.hi.si
        if lo > hi:
            where = _range_span(self.report, decl)
            self.report.error(
                "E0606", f"the range of parameter `{name}` is inverted: "
                f"{_num(decl.lo.value)} > {_num(decl.hi.value)}", where,
                label="lower bound is above the upper bound",
                help=f"write the smaller bound first: `param {name} in "
                     f"[{_bound_text(decl.hi, False)}, {_bound_text(decl.lo, False)}]`",
                fixes=self.report.swapped(where) if where != decl.span else [])
            return None
        return _Resolved(lo, hi)

    def _time(self, name: str) -> _Resolved | None:
        decl = self.decls[name]
        written = ast.Interval(decl.lo.value, decl.hi.value, decl.seconds,
                               _range_span(self.report, decl))
        before = len(self.report.diagnostics)
        resolved = self.intervals.interval(written)
        if len(self.report.diagnostics) != before or resolved is written:
            return None
        return _Resolved(float(resolved.lo), float(resolved.hi))

    # intervals --------------------------------------------------------------------------------
    def parametric_interval(self, interval: ast.Interval) -> ast.Interval:
        """`[0, tau]` resolved: the literal bound as any bound is, the parameter's name kept
        with a 0 in its place (`Interval.lo_param`, `hi_param`); E0604 when a value of the
        parameters in their ranges makes the interval empty."""
        spans = self.intervals.bound_spans(interval)
        lo = self._bound(interval, interval.lo_param, interval.lo, spans[0], low=True)
        hi = self._bound(interval, interval.hi_param, interval.hi, spans[1], low=False)
        if lo is None or hi is None:
            return interval
        # the largest lower bound against the smallest upper bound
        if lo.hi > hi.lo:
            self._empty(interval, lo, hi)
            return interval
        return ast.Interval(0.0 if interval.lo_param else lo.lo,
                            0.0 if interval.hi_param else hi.hi, self.dense, interval.span,
                            interval.lo_param, interval.hi_param)

    def _bound(self, interval: ast.Interval, name: str | None, value: float, span: Span,
               *, low: bool) -> _Resolved | None:
        if name is None:
            alone = ast.Interval(value, value, interval.seconds, span) if low else \
                ast.Interval(0.0, value, interval.seconds, span)
            before = len(self.report.diagnostics)
            resolved = self.intervals.interval(alone)
            if len(self.report.diagnostics) != before or resolved is alone:
                return None
            bound = float(resolved.lo if low else resolved.hi)
            return _Resolved(bound, bound)
        if name not in self.decls:
            self.report.error(
                "E0005", "interval bounds must be numbers", span, label="not a number",
                help=f"use a number of steps, `inf`, or seconds such as `2.5s`; a bound may "
                     f"also be a parameter (`param {name} in [0, 50]`)")
            return None
        return self.time_use(name, span)

    def _empty(self, interval: ast.Interval, lo: _Resolved, hi: _Resolved) -> None:
        unit = "s" if self.dense else ""
        name = interval.lo_param or interval.hi_param
        parts = []
        if interval.lo_param:
            parts.append(f"`{interval.lo_param}` goes up to {_num(lo.hi)}{unit}")
        if interval.hi_param:
            parts.append(f"`{interval.hi_param}` goes down to {_num(hi.lo)}{unit}")
        self.report.error(
            "E0604", f"interval `{_interval_text(interval)}` can be empty", interval.span,
            label=" and ".join(parts) + (" steps" if not self.dense else ""),
            notes=["an empty window has no robustness to mine: the lower bound must stay at "
                   "or below the upper bound for every value in the ranges"],
            help=f"narrow the range of `{name}` so the lower bound never passes the upper "
                 "one")


def _range_text(decl: ast.ParamDecl) -> str:
    return f"[{_bound_text(decl.lo, decl.seconds)}, {_bound_text(decl.hi, decl.seconds)}]"


def _bound_text(bound: ast.Num, seconds: bool) -> str:
    return _num(bound.value) + ("s" if seconds else f" {bound.unit}" if bound.unit else "")


def _interval_text(interval: ast.Interval) -> str:
    s = "s" if interval.seconds else ""
    lo = interval.lo_param or f"{_num(interval.lo)}{s}"
    hi = interval.hi_param or (f"{_num(interval.hi)}{s if math.isfinite(interval.hi) else ''}")
    return f"[{lo}, {hi}]"


def _range_span(report: Report, decl: ast.ParamDecl) -> Span:
    """The `[LO, HI]` of a declaration, found in the source; the declaration's span without
    it."""
    span, source = decl.span, report.source
    text = source.text[span.start: span.end] if source is not None and span.line else ""
    at = text.rfind("[")
    if at < 0 or "\n" in text[at:] or not text.endswith("]"):
        return span
    return Span(span.start + at, span.end, span.end_line, span.end_column - (len(text) - at),
                span.end_line, span.end_column)


# --------------------------------------------------------------------------------------------
# Polarity
# --------------------------------------------------------------------------------------------


def spec_params(formula: ast.Node, ranges: ParamRanges) -> tuple[Param, ...]:
    """The parameters `formula` uses, each with its polarity, in declaration order; the uses
    that are not monotone are reported (and the parameter left out)."""
    walk = _Polarity(ranges)
    walk.formula(formula, 1)
    found = []
    for name, decl in ranges.decls.items():
        use = walk.seen.get(name)
        if use is None or name in walk.failed:
            continue
        kind = use[2]
        resolved = ranges.ranges.get((name, kind))
        if resolved is None:
            continue
        found.append(Param(name, kind, resolved.lo, resolved.hi, use[0],
                           seconds=kind == "time" and ranges.dense,
                           span=decl.span))
    return tuple(found)


class _Polarity:
    """The top-down walk: each node's sign in the whole formula, noted at each use."""

    def __init__(self, ranges: ParamRanges) -> None:
        self.ranges = ranges
        self.params = ranges.decls
        self.seen: dict[str, tuple[Literal[1, -1], Span, Kind]] = {}
        self.failed: set[str] = set()
        self.reported = ranges.reported

    def note(self, name: str, sign: int, span: Span, kind: Kind) -> None:
        polarity: Literal[1, -1] = 1 if sign > 0 else -1
        first = self.seen.setdefault(name, (polarity, span, kind))
        if first[2] != kind:  # a value and a time at once: E0605 says so, once
            self.failed.add(name)
            return
        if first[0] == polarity:
            return
        self.failed.add(name)
        rises = "rises" if polarity > 0 else "falls"
        before = "rises" if first[0] > 0 else "falls"
        self.error("E0603", name, span, f"parameter `{name}` is used with both polarities",
                   label=f"robustness {rises} with `{name}` here",
                   notes=[f"at line {first[1].line}, column {first[1].column} robustness "
                          f"{before} with `{name}`"],
                   help="a parameter is mined as the tightest value that still holds, so "
                        "every use must push the robustness the same way; use two "
                        "parameters, one for each side")

    def error(self, code: str, name: str, span: Span, message: str, *, label: str, help: str,
              notes: tuple[str, ...] | list[str] = ()) -> None:
        key = (code, name, span.start)
        if key not in self.reported:
            self.reported.add(key)
            self.ranges.report.error(code, message, span, label=label, help=help, notes=notes)

    def blocked(self, node: ast.Node, code: str, why: str, help: str) -> None:
        """Every parameter inside `node` is used where robustness is not monotone in it."""
        for name in _params_in(node, self.params):
            self.failed.add(name.id)
            message = (f"robustness is not monotone in parameter `{name.id}`" if code == "E0601"
                       else f"parameter `{name.id}` is used under `iff`")
            self.error(code, name.id, name.span, message, label=why, help=help)

    # numbers ----------------------------------------------------------------------------------
    def expr(self, node: ast.Node, sign: int) -> None:
        match node:
            case ast.Name(id=name) if name in self.params:
                self.note(name, sign, node.span, "value")
            case ast.Num() | ast.Name() | ast.BoolConst():
                return
            case ast.Neg(operand=o):
                self.expr(o, -sign)
            case ast.BinOp(op="+" | "-" as op, left=a, right=b):
                self.expr(a, sign)
                self.expr(b, -sign if op == "-" else sign)
            case ast.BinOp(op="*" | "/" as op, left=a, right=b):
                self.product(node, op, a, b, sign)
            case ast.Call(func="abs"):
                self.blocked(node, "E0601", "inside `abs`",
                             "`abs(x - p)` falls and then rises as `p` rises, so no value is "
                             "the tightest; mine a distance instead, e.g. `abs(x - c) < p`")
            case ast.Call(args=args):
                for arg in args:
                    self.expr(arg, sign)
            case _:
                self.formula(node, sign)

    def product(self, node: ast.Node, op: str, a: ast.Node, b: ast.Node, sign: int) -> None:
        if _constant(b):
            factor = fold_constant(b)
            if factor != 0 and math.isfinite(factor):
                self.expr(a, sign if factor > 0 else -sign)
                return
        elif op == "*" and _constant(a):
            factor = fold_constant(a)
            if factor != 0 and math.isfinite(factor):
                self.expr(b, sign if factor > 0 else -sign)
                return
        if not any(True for _ in _params_in(node, self.params)):
            return
        what = "multiplied by something that is not a constant" if op == "*" else \
            "in a division by something that is not a constant"
        self.blocked(node, "E0601", what,
                     "multiply or divide a parameter only by a constant, whose sign says "
                     "which way it pushes; `p * x` rises with `p` where `x > 0` and falls "
                     "where `x < 0`")

    # formulas ---------------------------------------------------------------------------------
    def formula(self, node: ast.Node, sign: int) -> None:
        match node:
            case ast.Compare(op="<" | "<=", left=a, right=b):
                self.expr(b, sign)
                self.expr(a, -sign)
            case ast.Compare(left=a, right=b):
                self.expr(a, sign)
                self.expr(b, -sign)
            case ast.Not(operand=o):
                self.formula(o, -sign)
            case ast.Implies(left=a, right=b):
                self.formula(a, -sign)
                self.formula(b, sign)
            case ast.Iff():
                self.blocked(node, "E0602", "under `iff`",
                             "`a iff b` rises with `a` where `b` holds and falls where it does "
                             "not; write the direction you mean, e.g. `a implies b`")
                self.bounds_blocked(node)
            case ast.And(left=a, right=b) | ast.Or(left=a, right=b):
                self.formula(a, sign)
                self.formula(b, sign)
            case ast.Temporal(op=op, interval=i, operand=o):
                self.bounds(op.lattice, i, sign)
                self.formula(o, sign)
            case ast.BinaryTemporal(op=op, interval=i, left=a, right=b):
                self.bounds(op.lattice, i, sign)
                self.formula(a, sign)
                self.formula(b, sign)
            case _:
                return

    def bounds(self, lattice: str | None, interval: ast.Interval | None, sign: int) -> None:
        if interval is None:
            return
        widen = 1 if lattice == "max" else -1  # a larger window: a max rises, a min falls
        span = interval.span
        if interval.lo_param is not None:
            self.note(interval.lo_param, -widen * sign, span, "time")
        if interval.hi_param is not None:
            self.note(interval.hi_param, widen * sign, span, "time")

    def bounds_blocked(self, node: ast.Node) -> None:
        stack = [node]
        while stack:
            current = stack.pop()
            if isinstance(current, ast.Temporal | ast.BinaryTemporal) and current.interval:
                for name in current.interval.params:
                    self.failed.add(name)
                    self.error("E0602", name, current.interval.span,
                               f"parameter `{name}` is used under `iff`", label="under `iff`",
                               help="`a iff b` rises with `a` where `b` holds and falls where "
                                    "it does not; write the direction you mean, e.g. "
                                    "`a implies b`")
            stack.extend(ast.children(current))


def _params_in(node: ast.Node, params: dict[str, ast.ParamDecl]) -> Iterator[ast.Name]:
    stack = [node]
    while stack:
        current = stack.pop()
        if isinstance(current, ast.Name) and current.id in params:
            yield current
        stack.extend(reversed(ast.children(current)))


def _constant(node: ast.Node) -> bool:
    """Whether `node` is a number known now (no signal, no parameter)."""
    stack = [node]
    while stack:
        current = stack.pop()
        if isinstance(current, ast.Name | ast.BoolConst | ast.Compare):
            return False
        stack.extend(ast.children(current))
    return True
