"""The checker's fourth pass: type and resolve each body once, bottom-up.

What goes in: the `SpecFile`, its `SettledSchema`, the `Scope` of its names, the `const`s and
`let`s in dependency order with the names on a cycle (`stlc.checker_names`), and the `Report`.
What comes out: each spec's resolved formula (`check_bodies`): `let`s inlined,
`const`s folded to base-unit `Num`s (`stlc.checker_fold`), every interval in integer steps
(`stlc.checker_intervals`), every `Name` a signal of the schema.

A node denotes a number or a formula, and its parent says which one it needs (E0201-E0203,
E0205, E0207); units ride along (`stlc.checker_units`, E0204); unknown names are E0101 with a
close match; a spec or `let` too deep or too large once inlined is E0105. Every const, let and
spec body is checked exactly once, so an error inside a `let` is reported once however often
the `let` is used.
"""

from __future__ import annotations

import difflib
import enum
import math
import re
from dataclasses import dataclass, replace
from typing import assert_never

from stlc import ast
from stlc.ast import Span
from stlc.checker_fold import fold_constant as _fold
from stlc.checker_intervals import Intervals
from stlc.checker_names import (
    ConstBinding,
    LetBinding,
    ParamBinding,
    Scope,
    SignalBinding,
    SpecBinding,
)
from stlc.checker_params import ParamRanges
from stlc.checker_report import Report, listing
from stlc.checker_report import as_written as _num
from stlc.checker_schema import SettledSchema
from stlc.checker_units import Dim, mix, scale, signal_dim
from stlc.diagnostics import Fix
from stlc.syntax import MAX_DEPTH, RESERVED

MAX_NODES = 100_000
"""Largest resolved spec accepted (nodes, counting each inlined `let` copy): `let`s that use
each other twice per level double in size, and the kernels walk the whole tree."""

MAX_ARGUMENTS = 100
"""Most arguments of one `min` or `max` (E0702): lowered, a `min` of n arguments is a chain of
n - 1 two-argument minimums, n - 1 levels deep, that every backend walks."""

MAX_LOWERED_DEPTH = 300
"""Deepest a spec (or `let`) may be once lowered to the kernels' operations, as counted by
`_lowered` (E0703): the plan, the code generator, the explainer and the monitor walk that
tree, and at this depth each of them runs with Python's default recursion limit and 150
frames of a caller's stack to spare (`tests/test_hostile_limits.py`)."""

_LOWERED_COST: dict[type, int] = {
    ast.Neg: 1, ast.BinOp: 1, ast.Call: 1, ast.Compare: 1, ast.Not: 1, ast.And: 1, ast.Or: 1,
    ast.Implies: 2, ast.Iff: 3, ast.BinaryTemporal: 10,
}
"""How many levels of lowered operations a node adds above its deepest operand, at most
(`stlc.lower`): `implies` is max(-a, b), `iff` min(max(-a, b), max(-b, a)); `until` and
`since` as much as 10 (negations and reversals for the dual and the past, then a shift, a
min, and a reversed window over the left side); unary temporal operators in `_lowered`."""


def check_bodies(file: ast.SpecFile, settled: SettledSchema, scope: Scope, order: list[str],
                 cyclic: set[str], report: Report, *, dense: bool = False,
                 params: ParamRanges | None = None) -> list[tuple[ast.SpecDecl, ast.Node]]:
    """Check every body once: consts and lets in dependency order, then second definitions
    (not used, but still checked), then the specs; return each spec that its name means,
    in source order, with its resolved formula.

    `dense`: resolve for dense time (intervals in seconds, an operator without a window such
    as `next` refused with E0308), see `stlc.checker.check`. `params`: the file's
    parameters (`stlc.checker_params`), which it records the uses of."""
    bodies = _Typer(settled, scope, cyclic, report, dense=dense, params=params)
    for name in order:
        binding = scope.bindings[name]
        if isinstance(binding, ConstBinding):
            bodies.check_const(binding.decl)
        elif isinstance(binding, LetBinding):
            bodies.check_let(binding.decl)
    for decl in file.decls:
        # Second definitions of a name are not used, but their bodies are still checked.
        if isinstance(decl, ast.ConstDecl) and not scope.owns(decl):
            bodies.check_const(decl)
        elif isinstance(decl, ast.LetDecl) and not scope.owns(decl):
            bodies.check_let(decl)
    specs: list[tuple[ast.SpecDecl, ast.Node]] = []
    for decl in file.decls:
        if isinstance(decl, ast.SpecDecl):
            typed = bodies.check_spec(decl)
            if typed is not None and scope.owns(decl):
                specs.append((decl, typed.node))
    return specs


# --------------------------------------------------------------------------------------------
# What a checked node is
# --------------------------------------------------------------------------------------------


class _Kind(enum.Enum):
    NUMBER = "number"
    FORMULA = "formula"
    ERROR = "error"
    """Already reported: compatible with everything, so one mistake yields one diagnostic."""


@dataclass(frozen=True, slots=True)
class _Typed:
    kind: _Kind
    node: ast.Node
    """The resolved node (meaningful only when the file has no errors)."""
    dim: Dim | None = None
    depth: int = 1
    size: int = 1
    clean: bool = True
    """No error was reported inside it."""
    lowered: int = 2
    """How deep it is once lowered, at most (`_lowered`; a leaf: a signal's `truth(signal)`)."""


def _built(kind: _Kind, node: ast.Node, *parts: _Typed, dim: Dim | None = None) -> _Typed:
    depth = 1 + max((p.depth for p in parts), default=0)
    size = 1 + sum(p.size for p in parts)
    return _Typed(kind, node, dim, depth, size, all(p.clean for p in parts),
                  _lowered(node, parts))


def _lowered(node: ast.Node, parts: tuple[_Typed, ...]) -> int:
    """An upper bound on the depth of `node` once lowered (`stlc.lower`), from its parts'.

    A `min` or `max` of n arguments is a left-leaning chain of n - 1 two-argument ones (the
    first two arguments n - 1 levels down, the last one level); a unary temporal operator is
    a window under a shift (2), a past one under two time reversals too (4); `next` a shift."""
    if isinstance(node, ast.Call) and node.func in ("min", "max"):
        n = len(parts)
        return max(p.lowered + n - max(i, 1) for i, p in enumerate(parts))
    if isinstance(node, ast.Temporal):
        cost = 1 if node.op.interval == "none" else 4 if node.op.direction == "past" else 2
    else:
        cost = _LOWERED_COST.get(type(node), 1)
    return cost + max((p.lowered for p in parts), default=0)


def _error(node: ast.Node) -> _Typed:
    return _Typed(_Kind.ERROR, node, clean=False)


# --------------------------------------------------------------------------------------------
# The bodies
# --------------------------------------------------------------------------------------------


class _Typer:
    def __init__(self, settled: SettledSchema, scope: Scope, cyclic: set[str],
                 report: Report, *, dense: bool = False,
                 params: ParamRanges | None = None) -> None:
        self.report = report
        self.error = report.error  # the shorthands every message below is written with
        self.snippet = report.snippet
        self.schema = settled.schema
        self.named = settled.named
        """The schema given or named by `schema NAME`; None for inline signals only."""
        self.schema_failed = settled.failed
        self.bindings = scope.bindings
        self.contested = scope.contested
        self.owns = scope.owns
        self.cyclic = cyclic
        self.intervals = Intervals(settled, report, dense=dense)
        self.params = params or ParamRanges({}, self.intervals, report, dense)
        self.dense = dense
        self.resolved: dict[str, _Typed] = {}
        """Checked `const` and `let` bodies, by name; a missing entry means "in error"."""
        self.in_const = False
        self.let_instead: list[Fix] = []
        """While a const is checked: the fix that declares it with `let` instead."""

    def check_const(self, decl: ast.ConstDecl) -> None:
        self.in_const = True
        keyword = Span(decl.span.start, decl.span.start + 5, decl.span.line, decl.span.column,
                       decl.span.line, decl.span.column + 5)
        self.let_instead = self.report.replace(keyword, "let") \
            if self.report.snippet(keyword) == "const" else []
        try:
            typed = self.expr(decl.value)
        finally:
            self.in_const = False
        if not typed.clean or decl.name in self.cyclic:
            return
        if typed.kind is _Kind.FORMULA:
            self.error("E0205", f"const `{decl.name}` must be a number, not a formula",
                       decl.value.span, label="this is a formula",
                       help=f"name a formula with `let {decl.name} = ...` instead",
                       fixes=self.let_instead)
            return
        value = _fold(typed.node)
        if not math.isfinite(value):
            self.error("E0205", f"const `{decl.name}` is not a finite number", decl.value.span,
                       label=f"evaluates to {value}",
                       help="a const must evaluate to a finite number; check for division "
                            "by zero or overflow")
            return
        if self.owns(decl):
            self.resolved[decl.name] = _Typed(_Kind.NUMBER, ast.Num(value, None, decl.span),
                                              typed.dim)

    def check_let(self, decl: ast.LetDecl) -> None:
        typed = self.expr(decl.value)
        if typed.kind is _Kind.ERROR or decl.name in self.cyclic:
            return
        if not self.within_limits(decl.name, decl.name_span, typed, "let"):
            return
        if self.owns(decl):
            self.resolved[decl.name] = typed

    def check_spec(self, decl: ast.SpecDecl) -> _Typed | None:
        typed = self.formula(decl.formula, f"the body of spec `{decl.name}`")
        if typed.kind is _Kind.ERROR:
            return None
        if not self.within_limits(decl.name, decl.name_span, typed, "spec"):
            return None
        return typed

    def within_limits(self, name: str, span: Span, typed: _Typed, what: str) -> bool:
        if not typed.clean:
            return True  # its size says nothing: the parts in error were not inlined
        if typed.depth > MAX_DEPTH:
            self.error("E0105", f"{what} `{name}` is nested too deeply once its `let`s are "
                       f"inlined ({typed.depth} levels)", span, label="too deep",
                       help=f"at most {MAX_DEPTH} levels of nesting are supported; a chain of "
                            "`let`s each wrapping the previous one adds up")
            return False
        if typed.size > MAX_NODES:
            self.error("E0105", f"{what} `{name}` is too large once its `let`s are inlined "
                       f"({typed.size:,} nodes)", span, label="too large",
                       help=f"at most {MAX_NODES:,} nodes are supported; a `let` used twice "
                            "inside another `let` doubles in size at each level")
            return False
        if typed.lowered > MAX_LOWERED_DEPTH:
            self.error("E0703", f"{what} `{name}` nests its operators too deeply for the "
                       f"kernels (up to {typed.lowered} levels once lowered)", span,
                       label="too deep once lowered",
                       help=f"at most {MAX_LOWERED_DEPTH} levels are supported once operators "
                            "are taken apart: a past operator counts 4, `until`, `release` and "
                            "`since` 10, a `min` or `max` of n arguments n - 1; nest fewer of them "
                            "(a long `min` as a balanced tree, `min(min(a, b), min(c, d))`)")
            return False
        return True

    # typing ----------------------------------------------------------------------------------
    def formula(self, node: ast.Node, context: str) -> _Typed:
        """`node` checked where a formula is needed (E0201 when it is a number)."""
        typed = self.expr(node)
        if typed.kind is not _Kind.NUMBER:
            return typed
        text = self.snippet(node.span)
        match node:
            case ast.Num():
                label = "this is a number"
                help = ("a formula is `true`, `false`, a comparison such as `x > 0`, or formulas "
                        "combined with `and`, `or`, `not` and temporal operators")
            case ast.Name(id=name) if isinstance(self.bindings.get(name), SignalBinding):
                label = f"`{name}` is a `float` signal"
                help = f"compare it with a threshold, e.g. `{name} > 0`"
            case ast.Name(id=name):
                label = f"`{name}` is a number"
                help = f"compare it with a threshold, e.g. `{name} > 0`"
            case _:
                label = "this is a number"
                help = (f"compare it with a threshold, e.g. `{text} > 0`" if text
                        else "compare it with a threshold, e.g. `... > 0`")
        self.error("E0201", f"{context} must be a formula, not a number", node.span, label=label,
                   help=help)
        return _error(node)

    def number(self, node: ast.Node, context: str) -> _Typed:
        """`node` checked where a number is needed (E0202/E0203 when it is a formula)."""
        typed = self.expr(node)
        if typed.kind is not _Kind.FORMULA:
            return typed
        binding = self.bindings.get(node.id) if isinstance(node, ast.Name) else None
        if isinstance(binding, SignalBinding):
            self.error("E0203", f"bool signal `{binding.signal.name}` used as a number",
                       node.span, label=f"{context} must be a number",
                       help=f"a `bool` signal is a formula: use it directly "
                            f"(`{binding.signal.name}`, `not {binding.signal.name}`)")
        else:
            self.error("E0202", f"{context} must be a number, not a formula", node.span,
                       label="this is a formula",
                       help="arithmetic, `abs`, `min`, `max` and comparisons take numbers; "
                            "combine formulas with `and`, `or`, `not` and `->`")
        return _error(node)

    def expr(self, node: ast.Node) -> _Typed:
        """Type and resolve `node` without expectations; children are checked as needed."""
        number, formula = _Kind.NUMBER, _Kind.FORMULA
        match node:
            case ast.Num(unit=unit):
                dim = None
                if unit is not None:
                    dim = Dim("angle", f"`{_num(node.value)} {unit}`", span=node.span)
                return _Typed(number, ast.Num(node.si, None, node.span), dim)
            case ast.BoolConst():
                return _Typed(formula, node)
            case ast.Name():
                return self.name(node)
            case ast.Neg(operand=operand):
                a = self.number(operand, "the operand of `-`")
                return _built(number, ast.Neg(a.node, node.span), a, dim=a.dim)
            case ast.BinOp(op=op, left=left, right=right):
                a = self.number(left, f"the left side of `{op}`")
                b = self.number(right, f"the right side of `{op}`")
                dim = self.mix(a.dim, b.dim, op) if op in "+-" else scale(a.dim, b.dim)
                return _built(number, ast.BinOp(op, a.node, b.node, node.span), a, b, dim=dim)
            case ast.Call(func=func, args=args):
                return self.call(node, func, args)
            case ast.Compare(op=op, left=left, right=right):
                a = self.number(left, f"each side of `{op}`")
                b = self.number(right, f"each side of `{op}`")
                self.mix(a.dim, b.dim, op)
                return _built(formula, ast.Compare(op, a.node, b.node, node.span), a, b)
            case ast.Not(operand=operand):
                a = self.formula(operand, "the operand of `not`")
                return _built(formula, ast.Not(a.node, node.span), a)
            case ast.And() | ast.Or() | ast.Implies() | ast.Iff():
                word = {ast.And: "and", ast.Or: "or", ast.Implies: "implies",
                        ast.Iff: "iff"}[type(node)]
                a = self.formula(node.left, f"each side of `{word}`")
                b = self.formula(node.right, f"each side of `{word}`")
                return _built(formula, replace(node, left=a.node, right=b.node), a, b)
            case ast.Temporal(op=op):
                if op.interval == "none" and self.dense:
                    self.stepwise_in_dense_time(node)
                interval = self.interval(node.interval) if op.interval == "window" else None
                a = self.formula(node.operand, f"the operand of `{op.keyword}`")
                return _built(formula, replace(node, interval=interval, operand=a.node), a)
            case ast.BinaryTemporal(op=op):
                word = op.keyword
                interval = self.interval(node.interval)
                a = self.formula(node.left, f"each side of `{word}`")
                b = self.formula(node.right, f"each side of `{word}`")
                return _built(formula, replace(node, interval=interval, left=a.node,
                                               right=b.node), a, b)
            case _:
                assert_never(node)

    def distance(self, args: tuple[ast.Node, ...]) -> list[Fix]:
        """For `abs(a, b)`: the fix that writes `abs(a - b)` (the comma becomes ` - `)."""
        if len(args) != 2:
            return []
        a, b = args[0].span, args[1].span
        gap = Span(a.end, b.start, a.end_line, a.end_column, b.line, b.column)
        between = self.report.snippet(gap) if a.line and b.line else None
        return self.report.replace(gap, " - ") if between and between.strip() == "," else []

    def call(self, node: ast.Call, func: ast.Func, args: tuple[ast.Node, ...]) -> _Typed:
        typed = [self.number(arg, f"an argument of `{func}`") for arg in args]
        if func == "abs" and len(args) != 1:
            self.error("E0207", f"`abs` takes 1 argument, found {len(args)}", node.span,
                       label="wrong number of arguments",
                       help="write `abs(a - b)` for the distance between `a` and `b`",
                       fixes=self.distance(args))
            return _error(node)
        if func != "abs" and len(args) > MAX_ARGUMENTS:
            self.error("E0702", f"`{func}` takes at most {MAX_ARGUMENTS} arguments, found "
                       f"{len(args):,}", node.span, label="too many arguments",
                       help=f"split it: `{func}({func}(a, b, ...), {func}(c, d, ...))` means "
                            "the same, each part with fewer arguments")
            return _error(node)
        if func != "abs" and len(args) < 2:
            alone = self.report.snippet(args[0].span, limit=200) if args else None
            if alone and not isinstance(args[0], ast.Name | ast.Num | ast.Call):
                alone = f"({alone})"  # in place of a call: keep it one operand
            self.error("E0207", f"`{func}` takes 2 or more arguments, found {len(args)}",
                       node.span, label="wrong number of arguments",
                       help=f"write `{func}(a, b)`; `{func}` of one value is the value itself",
                       fixes=self.report.replace(node.span, alone) if alone else [])
            return _error(node)
        dim = typed[0].dim
        for t in typed[1:]:
            dim = self.mix(dim, t.dim, f"{func}(...)")
        resolved = ast.Call(func, tuple(t.node for t in typed), node.span)
        return _built(_Kind.NUMBER, resolved, *typed, dim=dim)

    def name(self, node: ast.Name) -> _Typed:
        if node.id in self.contested:
            return _error(node)
        binding = self.bindings.get(node.id)
        match binding:
            case None:
                if not self.schema_failed:
                    self.unknown(node)
                return _error(node)
            case SignalBinding(signal=signal, valid=valid):
                if not valid:
                    return _error(node)
                if self.in_const:
                    self.error("E0205", f"a const cannot use signal `{node.id}`", node.span,
                               label="a signal, not a number",
                               help="a const is a fixed number; use `let` for an expression "
                                    "over signals", fixes=self.let_instead)
                    return _error(node)
                if signal.type == "bool":
                    return _Typed(_Kind.FORMULA, node)
                return _Typed(_Kind.NUMBER, node, signal_dim(signal, node.span))
            case ConstBinding():
                const = self.resolved.get(node.id)
                if const is None:
                    return _error(node)
                dim = const.dim
                if dim is not None and dim.kind == "angle":
                    dim = Dim("angle", f"`{node.id}`", span=node.span)
                assert isinstance(const.node, ast.Num)
                return _Typed(_Kind.NUMBER, ast.Num(const.node.value, None, node.span), dim)
            case LetBinding():
                if self.in_const:
                    self.error("E0205", f"a const cannot use let `{node.id}`", node.span,
                               label="a let, not a const",
                               help="a const may use only numbers and other consts")
                    return _error(node)
                let = self.resolved.get(node.id)
                if let is None:
                    return _error(node)
                if let.dim is not None and let.dim.kind == "angle":
                    return replace(let, dim=Dim("angle", f"`{node.id}`", span=node.span))
                return let
            case ParamBinding(decl=decl):
                return self.param(node, decl)
            case SpecBinding():
                self.error("E0101", f"`{node.id}` is a spec, and specs cannot be used inside "
                           "formulas", node.span, label="a spec, not a signal, const or let",
                           help=f"name the shared formula with `let`, e.g. `let {node.id}_ok = "
                                "...`, and use it in both specs")
                return _error(node)
            case _:
                assert_never(binding)

    def param(self, node: ast.Name, decl: ast.ParamDecl) -> _Typed:
        """A parameter where a number goes: it stays a `Name` in the resolved formula."""
        if self.in_const:
            self.params.const_use(node.id, node.span)
            return _error(node)
        if self.params.value_use(node.id, node.span) is None:
            return _error(node)
        dim = None
        if decl.lo.unit or decl.hi.unit:
            dim = Dim("angle", f"`{node.id}`", span=node.span)
        return _Typed(_Kind.NUMBER, ast.Name(node.id, node.span), dim)

    def unknown(self, node: ast.Name) -> None:
        candidates = [n for n, b in self.bindings.items() if not isinstance(b, SpecBinding)]
        if self.in_const:
            candidates = [n for n in candidates
                          if isinstance(self.bindings[n], ConstBinding)]
        close = difflib.get_close_matches(node.id, candidates, n=1)
        fixes = self.report.replace(node.span, close[0]) if close else []
        if close:
            help = f"did you mean `{close[0]}`?"
        elif node.id in RESERVED:
            help = f"`{node.id}` is a reserved word and cannot name anything"
        elif not self.schema.signals:
            help = (f"declare it with `signal {node.id}: float`, or name a schema with "
                    "`schema NAME`")
        elif self.named is not None:
            help = f"schema `{self.schema.name}` has {listing(self.schema.names)}"
        else:
            help = f"declare it with `signal {node.id}: float`"
        self.error("E0101", f"unknown name `{node.id}`", node.span,
                   label="not a signal, const or let" if not self.in_const else "not a const",
                   help=help, fixes=fixes)

    def mix(self, a: Dim | None, b: Dim | None, op: str) -> Dim | None:
        """The unit of `a op b` (`stlc.checker_units.mix`); E0204 on an angle mismatch."""
        return mix(self.report, self.schema.name, a, b, op)

    def interval(self, interval: ast.Interval | None) -> ast.Interval:
        """The interval in integer steps, or in seconds in dense time
        (`stlc.checker_intervals`); a bound named by a parameter kept as its name
        (`stlc.checker_params`)."""
        if interval is not None and interval.params:
            return self.params.parametric_interval(interval)
        return self.intervals.interval(interval)

    def stepwise_in_dense_time(self, node: ast.Temporal) -> None:
        """E0308: an operator that takes no window counts one sample (`next f`), which dense
        time, where samples fall anywhere, has no meaning for; located at its keyword."""
        op, span, source = node.op, node.span, self.report.source
        text = source.text[span.start : span.end] if source and span.line else ""
        word = re.match(r"\w+", text)
        if word:
            width = len(word[0])
            span = Span(span.start, span.start + width, span.line, span.column, span.line,
                        span.column + width)
        self.error("E0308", f"`{op.keyword}` has no meaning in dense time", span,
                   label="one sample later: samples are not evenly spaced",
                   help="say how far ahead in seconds, e.g. `eventually[0.1s, 0.1s] f` for "
                        "`f` 0.1 s later; or evaluate without `--interpolation`")
