"""Check a parsed `.stl` file against its signal schema and resolve it for the compiler.

What goes in: a `SpecFile` from `stlc.parser`; optionally a `Schema` (what `--schema` names),
the `Source` the file was parsed from (so diagnostics can quote it) and folders to search for
the file's `schema NAME` before the shipped specs.
What comes out: a `stlc.program.Program` whose specs are resolved as `stlc.program` documents
(`let`s inlined, `const`s folded to base-unit `Num`s, intervals in integer steps, every `Name`
a signal of the schema), or one `StlError` carrying every diagnostic found in the file.

The pass runs in four steps: (1) settle the file's schema (named, inline, given, or a mix that
must agree), (2) bind every declared name, (3) order `const`s and `let`s by their dependencies
(a cycle is an error), (4) check each const, let and spec body exactly once, so an error inside
a `let` is reported once however often the `let` is used. Each body is typed bottom-up: a node
denotes a number or a formula, and its parent says which one it needs.

Reading, decoding and parsing a file before this pass is `stlc.loader`'s job (`stlc.load`); the
checker sees only the tree, and takes the reserved words and the nesting limit from
`stlc.syntax`.
"""

from __future__ import annotations

import difflib
import enum
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from decimal import Decimal
from fractions import Fraction
from pathlib import Path
from typing import Literal, assert_never

from stlc import ast, ir
from stlc.ast import NO_SPAN, Span
from stlc.diagnostics import Diagnostic, Source, StlError
from stlc.operators import PAST, quoted
from stlc.program import Program, Spec
from stlc.schema import IDENTIFIER, Schema, Signal, available_schemas, find_schema
from stlc.syntax import MAX_DEPTH, RESERVED

MAX_NODES = 100_000
"""Largest resolved spec accepted (nodes, counting each inlined `let` copy): `let`s that use
each other twice per level double in size, and the kernels walk the whole tree."""

MAX_STEPS = 2**53
"""Largest finite interval bound, in steps: every count up to it is exact as a float (the IR's
window widths) and as a 64-bit integer (the compiled loops' shifts), even summed over nested
windows. About 2.9 million years at 100 Hz; anything longer is written `inf`."""

_ANGLE_UNITS = {"rad": "rad", "radian": "rad", "radians": "rad",
                "deg": "deg", "degree": "deg", "degrees": "deg", "°": "deg"}


# --------------------------------------------------------------------------------------------
# Entry point
# --------------------------------------------------------------------------------------------


def check(
    file: ast.SpecFile,
    schema: Schema | None = None,
    *,
    source: Source | None = None,
    search: Sequence[Path] = (),
) -> Program:
    """Check `file` and resolve its specs; raise `StlError` with every problem found.

    `schema` (the CLI's `--schema`) is used instead of loading the file's `schema NAME`; when
    the file names one too, the names must match. `search` is where `schema NAME` looks for
    `NAME.schema.toml` before the shipped specs.

    >>> from stlc import parse
    >>> program = check(parse("signal x: float\\nspec s = always[0, 5] (x < 1)"))
    >>> program.spec("s").formula.interval
    Interval(lo=0, hi=5, seconds=False)
    """
    return _Checker(file, schema, source, tuple(Path(p) for p in search)).run()


# --------------------------------------------------------------------------------------------
# What names are bound to
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _SignalBinding:
    signal: Signal
    schema: str | None = None
    """The schema it comes from; None for a `signal` line of the file."""
    line: int = 0
    valid: bool = True
    """False when its declaration is in error (`signal x: int`): uses are then quiet."""


@dataclass(frozen=True, slots=True)
class _ConstBinding:
    decl: ast.ConstDecl


@dataclass(frozen=True, slots=True)
class _LetBinding:
    decl: ast.LetDecl


@dataclass(frozen=True, slots=True)
class _SpecBinding:
    decl: ast.SpecDecl


_Binding = _SignalBinding | _ConstBinding | _LetBinding | _SpecBinding


# --------------------------------------------------------------------------------------------
# What a checked node is
# --------------------------------------------------------------------------------------------


class _Kind(enum.Enum):
    NUMBER = "number"
    FORMULA = "formula"
    ERROR = "error"
    """Already reported: compatible with everything, so one mistake yields one diagnostic."""


@dataclass(frozen=True, slots=True)
class _Dim:
    """What is known of a number's unit: enough to catch `x < 12 deg` with `x` in metres.

    `angle` is a literal written with `deg`/`rad` (converted to radians); `rad`, `deg` and
    `other` are signals measured in radians, degrees or anything else.
    """

    kind: Literal["angle", "rad", "deg", "other"]
    who: str
    unit: str = ""
    span: Span = NO_SPAN


@dataclass(frozen=True, slots=True)
class _Typed:
    kind: _Kind
    node: ast.Node
    """The resolved node (meaningful only when the file has no errors)."""
    dim: _Dim | None = None
    depth: int = 1
    size: int = 1
    clean: bool = True
    """No error was reported inside it."""


def _built(kind: _Kind, node: ast.Node, *parts: _Typed, dim: _Dim | None = None) -> _Typed:
    depth = 1 + max((p.depth for p in parts), default=0)
    size = 1 + sum(p.size for p in parts)
    return _Typed(kind, node, dim, depth, size, all(p.clean for p in parts))


def _error(node: ast.Node) -> _Typed:
    return _Typed(_Kind.ERROR, node, clean=False)


# --------------------------------------------------------------------------------------------
# The checker
# --------------------------------------------------------------------------------------------


class _Checker:
    def __init__(
        self, file: ast.SpecFile, given: Schema | None, source: Source | None,
        search: tuple[Path, ...],
    ):
        self.file = file
        self.given = given
        self.source = source
        self.path = source.path if source is not None else ""
        self.search = search
        self.diagnostics: list[Diagnostic] = []
        self.sources: list[Source] = [source] if source is not None else []
        self.schema: Schema | None = None
        self.named: Schema | None = None
        """The schema given or named by `schema NAME`; None for inline signals only."""
        self.schema_failed = False
        """The schema could not be loaded: unknown names are its fault, not reported again."""
        self.bindings: dict[str, _Binding] = {}
        self.resolved: dict[str, _Typed] = {}
        """Checked `const` and `let` bodies, by name; a missing entry means "in error"."""
        self.in_const = False
        self.cyclic: set[str] = set()
        self.contested: set[str] = set()
        """Names defined twice: their uses are quiet, the duplicate is the one error."""

    # helpers ---------------------------------------------------------------------------------
    def error(
        self, code: str, message: str, span: Span = NO_SPAN, label: str = "", help: str = "",
        notes: Sequence[str] = (),
    ) -> None:
        self.diagnostics.append(
            Diagnostic(code, message, span, label, help, tuple(notes), path=self.path)
        )

    def snippet(self, span: Span, limit: int = 40) -> str | None:
        """The source text under `span` when it is short and on one line."""
        if self.source is None or span.line == 0:
            return None
        text = self.source.text[span.start : span.end]
        if "\n" in text or len(text) > limit:
            return None
        return text

    def where(self, span: Span) -> str:
        return f"line {span.line}" if span.line else "elsewhere"

    # the pass --------------------------------------------------------------------------------
    def run(self) -> Program:
        schema = self.settle_schema()
        self.bind_names()
        for name in self.dependency_order():
            binding = self.bindings[name]
            if isinstance(binding, _ConstBinding):
                self.check_const(binding.decl)
            elif isinstance(binding, _LetBinding):
                self.check_let(binding.decl)
        for decl in self.file.decls:
            # Second definitions of a name are not used, but their bodies are still checked.
            if isinstance(decl, ast.ConstDecl) and not self.owns(decl):
                self.check_const(decl)
            elif isinstance(decl, ast.LetDecl) and not self.owns(decl):
                self.check_let(decl)
        specs: dict[str, Spec] = {}
        for decl in self.file.decls:
            if isinstance(decl, ast.SpecDecl):
                typed = self.check_spec(decl)
                if typed is not None and self.owns(decl):
                    specs[decl.name] = Spec(decl.name, typed.node, schema, decl.span,
                                            self.source)
        if not self.file.specs:
            self.error("E0104", "no spec in this file", label="",
                       help="add one, e.g. `spec safe = always (x < 1)`; `let` and `const` "
                            "only name parts of specs")
        if self.diagnostics:
            ours = self.path

            def position(d: Diagnostic) -> tuple[int, float]:
                # Schema-file problems first (they explain what follows), then source order.
                return (d.path == ours, d.span.start if d.span.line else math.inf)

            raise StlError(sorted(self.diagnostics, key=position), self.sources)
        return Program(schema, specs, self.source)

    # (1) the schema --------------------------------------------------------------------------
    def settle_schema(self) -> Schema:
        refs = [d for d in self.file.decls if isinstance(d, ast.SchemaRef)]
        for extra in refs[1:]:
            self.error("E0406", "the schema is named more than once", _tail(extra.span, extra.name),
                       label="second `schema` line",
                       notes=[f"the first names `{refs[0].name}` at {self.where(refs[0].span)}"],
                       help="a file has one schema; keep one `schema` line")
        named: Schema | None = None
        if self.given is not None:
            named = self.given
            if refs and refs[0].name != self.given.name:
                self.schema_failed = True  # its names are the file's schema's, not these
                self.error("E0406", f"this file names schema `{refs[0].name}`, but it is being "
                           f"checked against schema `{self.given.name}`",
                           _tail(refs[0].span, refs[0].name), label="named here",
                           help=f"check it against `{refs[0].name}` (drop `--schema`), or "
                                "remove this line")
        elif refs:
            named = self.load_named(refs[0])
        self.named = named
        inline = self.check_inline_signals(named)
        if named is not None:
            self.schema = named
        else:
            stem = Path(self.path).stem
            name = stem if IDENTIFIER.match(stem) else "inline"
            self.schema = Schema(name, tuple(inline))
        return self.schema

    def load_named(self, ref: ast.SchemaRef) -> Schema | None:
        span = _tail(ref.span, ref.name)
        found = find_schema(ref.name, self.search)
        if found is None:
            self.schema_failed = True
            names = available_schemas(self.search)
            close = difflib.get_close_matches(ref.name, names, n=1)
            listing = ", ".join(f"`{n}`" for n in names) or "none"
            help = (f"did you mean `{close[0]}`? " if close else "") + f"available: {listing}"
            where = " and ".join(
                [*(f"`{p}`" for p in self.search), "the shipped specs"])
            self.error("E0403", f"unknown schema `{ref.name}`", span,
                       label=f"no `{ref.name}.schema.toml` found",
                       notes=[f"looked in {where}"], help=help)
            return None
        try:
            return Schema.load(found)
        except StlError as exc:
            self.schema_failed = True
            self.diagnostics.extend(exc.diagnostics)
            self.sources.extend(exc.sources)
            return None

    def check_inline_signals(self, named: Schema | None) -> list[Signal]:
        """Validate `signal` lines; return the signals an inline-only schema holds."""
        signals: list[Signal] = []
        seen: dict[str, ast.SignalDecl] = {}
        for decl in self.file.decls:
            if not isinstance(decl, ast.SignalDecl):
                continue
            type_span = _tail(decl.span, decl.type)
            valid = decl.type in ("float", "bool")
            if not valid:
                close = difflib.get_close_matches(decl.type, ["float", "bool"], n=1, cutoff=0.5)
                self.error("E0206", f"unknown signal type `{decl.type}`", type_span,
                           label="not a signal type",
                           help=(f"did you mean `{close[0]}`? " if close else "")
                           + "a signal is `float` (a real number) or `bool`")
            if decl.name in seen:
                continue  # reported as a duplicate by `bind_names`
            seen[decl.name] = decl
            if named is not None:
                if decl.name not in named:
                    close = difflib.get_close_matches(decl.name, named.names, n=1)
                    self.error("E0404", f"signal `{decl.name}` is not in schema `{named.name}`",
                               decl.name_span, label="not in the schema",
                               help=(f"did you mean `{close[0]}`? " if close else "")
                               + f"schema `{named.name}` has {_listing(named.names)}")
                elif valid and named[decl.name].type != decl.type:
                    theirs = named[decl.name].type
                    self.error("E0405", f"signal `{decl.name}` is `{decl.type}` here but "
                               f"`{theirs}` in schema `{named.name}`", type_span,
                               label=f"schema `{named.name}` says `{theirs}`",
                               help=f"write `signal {decl.name}: {theirs}`, or drop the line: "
                                    "the schema already declares it")
            elif valid:
                signals.append(Signal(decl.name, decl.type))
        return signals

    # (2) names -------------------------------------------------------------------------------
    def bind_names(self) -> None:
        if self.named is not None:
            for sig in self.named.signals:
                self.bindings[sig.name] = _SignalBinding(sig, schema=self.named.name)
        inline: dict[str, ast.SignalDecl] = {}
        for decl in self.file.decls:
            match decl:
                case ast.SchemaRef():
                    continue
                case ast.SignalDecl(name=name):
                    if name in inline:
                        self.duplicate(name, decl.name_span, f"`{name}` was first declared as "
                                       f"a signal at line {inline[name].name_span.line}")
                        continue
                    inline[name] = decl
                    if self.named is not None and name in self.named:
                        if self.named[name].type != decl.type:
                            self.contested.add(name)  # E0405: which type the uses meant is moot
                        continue  # the schema's own signal
                    # Not in the named schema (E0404): bound anyway, so its uses stay quiet.
                    valid = self.named is None and decl.type in ("float", "bool")
                    self.bind(name, decl.name_span, _SignalBinding(
                        Signal(name, decl.type), line=decl.name_span.line, valid=valid))
                case ast.ConstDecl(name=name):
                    self.bind(name, decl.name_span, _ConstBinding(decl))
                case ast.LetDecl(name=name):
                    self.bind(name, decl.name_span, _LetBinding(decl))
                case ast.SpecDecl(name=name):
                    self.bind(name, decl.name_span, _SpecBinding(decl))
                case _:
                    assert_never(decl)

    def bind(self, name: str, span: Span, binding: _Binding) -> None:
        if name in RESERVED:
            # The grammar refuses reserved names (E0010); this catches trees built by code.
            self.error("E0010", f"`{name}` is a reserved word", span,
                       label="cannot be used as a name",
                       help=f"choose another name, e.g. `{name}_`; reserved words are listed "
                            "in docs/language.md")
        prior = self.bindings.get(name)
        if prior is None:
            self.bindings[name] = binding
        else:
            self.duplicate(name, span, _describe(name, prior))

    def duplicate(self, name: str, span: Span, note: str) -> None:
        self.contested.add(name)
        self.error("E0102", f"the name `{name}` is defined twice", span,
                   label="defined again here", notes=[note],
                   help="give each signal, const, let and spec its own name")

    def owns(self, decl: ast.ConstDecl | ast.LetDecl | ast.SpecDecl) -> bool:
        """Whether `decl` is what its name means (not a reported second definition)."""
        binding = self.bindings.get(decl.name)
        return isinstance(binding, _ConstBinding | _LetBinding | _SpecBinding) \
            and binding.decl is decl

    # (3) dependency order ----------------------------------------------------------------------
    def dependency_order(self) -> list[str]:
        """Consts and lets, each after what it uses; reports every cycle once (E0103)."""
        defs = [name for name, b in self.bindings.items()
                if isinstance(b, _ConstBinding | _LetBinding)]
        uses = {name: [(n.id, n.span) for n in _names(self.body(name))
                       if isinstance(self.bindings.get(n.id), _ConstBinding | _LetBinding)]
                for name in defs}
        state: dict[str, int] = {}  # 1: being visited, 2: done
        order: list[str] = []
        reported: set[frozenset[str]] = set()
        for root in defs:
            if root in state:
                continue
            state[root] = 1
            path = [root]
            stack: list[Iterator[tuple[str, Span]]] = [iter(uses[root])]
            while stack:
                step = next(stack[-1], None)
                if step is None:
                    stack.pop()
                    done = path.pop()
                    state[done] = 2
                    order.append(done)
                    continue
                target, span = step
                if target not in state:
                    state[target] = 1
                    path.append(target)
                    stack.append(iter(uses[target]))
                elif state[target] == 1:
                    cycle = path[path.index(target):]
                    self.cyclic.update(cycle)
                    if frozenset(cycle) not in reported:
                        reported.add(frozenset(cycle))
                        chain = " -> ".join(f"`{n}`" for n in [*cycle, target])
                        self.error(
                            "E0103", f"`{target}` is defined in terms of itself", span,
                            label=f"`{target}` used inside its own definition",
                            notes=[f"the definitions form a cycle: {chain}"] if len(cycle) > 1
                            else [],
                            help="a `let` or `const` is inlined where it is used, so it cannot "
                                 "refer to itself; to hold at every step, use `always`")
        return order

    def body(self, name: str) -> ast.Node:
        binding = self.bindings[name]
        assert isinstance(binding, _ConstBinding | _LetBinding)
        return binding.decl.value

    # (4) bodies ------------------------------------------------------------------------------
    def check_const(self, decl: ast.ConstDecl) -> None:
        self.in_const = True
        try:
            typed = self.expr(decl.value)
        finally:
            self.in_const = False
        if not typed.clean or decl.name in self.cyclic:
            return
        if typed.kind is _Kind.FORMULA:
            self.error("E0205", f"const `{decl.name}` must be a number, not a formula",
                       decl.value.span, label="this is a formula",
                       help=f"name a formula with `let {decl.name} = ...` instead")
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
            case ast.Name(id=name) if isinstance(self.bindings.get(name), _SignalBinding):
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
        if isinstance(binding, _SignalBinding):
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
                    dim = _Dim("angle", f"`{_num(node.value)} {unit}`", span=node.span)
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
                dim = self.mix(a.dim, b.dim, op) if op in "+-" else _scale(a.dim, b.dim)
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

    def call(self, node: ast.Call, func: ast.Func, args: tuple[ast.Node, ...]) -> _Typed:
        typed = [self.number(arg, f"an argument of `{func}`") for arg in args]
        if func == "abs" and len(args) != 1:
            self.error("E0207", f"`abs` takes 1 argument, found {len(args)}", node.span,
                       label="wrong number of arguments",
                       help="write `abs(a - b)` for the distance between `a` and `b`")
            return _error(node)
        if func != "abs" and len(args) < 2:
            self.error("E0207", f"`{func}` takes 2 or more arguments, found {len(args)}",
                       node.span, label="wrong number of arguments",
                       help=f"write `{func}(a, b)`; `{func}` of one value is the value itself")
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
            case _SignalBinding(signal=signal, valid=valid):
                if not valid:
                    return _error(node)
                if self.in_const:
                    self.error("E0205", f"a const cannot use signal `{node.id}`", node.span,
                               label="a signal, not a number",
                               help="a const is a fixed number; use `let` for an expression "
                                    "over signals")
                    return _error(node)
                if signal.type == "bool":
                    return _Typed(_Kind.FORMULA, node)
                return _Typed(_Kind.NUMBER, node, _signal_dim(signal, node.span))
            case _ConstBinding():
                const = self.resolved.get(node.id)
                if const is None:
                    return _error(node)
                dim = const.dim
                if dim is not None and dim.kind == "angle":
                    dim = _Dim("angle", f"`{node.id}`", span=node.span)
                assert isinstance(const.node, ast.Num)
                return _Typed(_Kind.NUMBER, ast.Num(const.node.value, None, node.span), dim)
            case _LetBinding():
                if self.in_const:
                    self.error("E0205", f"a const cannot use let `{node.id}`", node.span,
                               label="a let, not a const",
                               help="a const may use only numbers and other consts")
                    return _error(node)
                let = self.resolved.get(node.id)
                if let is None:
                    return _error(node)
                if let.dim is not None and let.dim.kind == "angle":
                    return replace(let, dim=_Dim("angle", f"`{node.id}`", span=node.span))
                return let
            case _SpecBinding():
                self.error("E0101", f"`{node.id}` is a spec, and specs cannot be used inside "
                           "formulas", node.span, label="a spec, not a signal, const or let",
                           help=f"name the shared formula with `let`, e.g. `let {node.id}_ok = "
                                "...`, and use it in both specs")
                return _error(node)
            case _:
                assert_never(binding)

    def unknown(self, node: ast.Name) -> None:
        candidates = [n for n, b in self.bindings.items() if not isinstance(b, _SpecBinding)]
        if self.in_const:
            candidates = [n for n in candidates
                          if isinstance(self.bindings[n], _ConstBinding)]
        close = difflib.get_close_matches(node.id, candidates, n=1)
        assert self.schema is not None
        if close:
            help = f"did you mean `{close[0]}`?"
        elif node.id in RESERVED:
            help = f"`{node.id}` is a reserved word and cannot name anything"
        elif not self.schema.signals:
            help = (f"declare it with `signal {node.id}: float`, or name a schema with "
                    "`schema NAME`")
        elif self.named is not None:
            help = f"schema `{self.schema.name}` has {_listing(self.schema.names)}"
        else:
            help = f"declare it with `signal {node.id}: float`"
        self.error("E0101", f"unknown name `{node.id}`", node.span,
                   label="not a signal, const or let" if not self.in_const else "not a const",
                   help=help)

    def mix(self, a: _Dim | None, b: _Dim | None, op: str) -> _Dim | None:
        """The unit of `a op b` for + - min max and comparisons; E0204 on an angle mismatch.

        Only angle literals are checked against signals: schema units are free text
        (`"100 m"`, `"m/s per step"`), so two signals are never compared with each other.
        """
        if a is None or b is None:
            return a or b
        if a.kind != "angle":
            a, b = b, a
        if a.kind != "angle":
            return b
        if b.kind in ("angle", "rad"):
            return b
        # `a` is an angle literal; `b` a signal measured in degrees or in a non-angle unit.
        if b.kind == "deg":
            self.error("E0204", f"{a.who} is converted to radians, but {b.who} is measured in "
                       "degrees", a.span, label="an angle, converted to radians",
                       help=f"write the number of degrees without a unit (compare {b.who} "
                            "with a plain number)")
        else:
            self.error("E0204", f"{a.who} is an angle, but {b.who} is measured in `{b.unit}`",
                       a.span, label=f"an angle, used with `{op}`",
                       notes=[f"{b.who} has unit `{b.unit}` in schema "
                              f"`{self.schema.name if self.schema else ''}`"],
                       help=f"write the bound in `{b.unit}`, without `deg` or `rad`")
        return None

    def interval(self, interval: ast.Interval | None) -> ast.Interval:
        """The interval in integer steps; an unwritten interval is `[0, inf]`."""
        if interval is None:
            return ast.UNBOUNDED
        # float(): trees built by code may hold ints (`ast.UNBOUNDED` is `Interval(0, inf)`).
        lo, hi, span = float(interval.lo), float(interval.hi), interval.span
        lo_span, hi_span = self.bound_spans(interval)
        s = "s" if interval.seconds else ""
        written = f"[{_num(lo)}{s}, {_num(hi)}{s if math.isfinite(hi) else ''}]"
        if math.isinf(lo):
            self.error("E0306", f"interval `{written}` starts at infinity", lo_span,
                       label="lower bound is `inf`",
                       help=f"the lower bound must be a finite number: e.g. `[0, {_num(hi)}]`")
            return interval
        if lo < 0 or hi < 0:
            fixed = f"[{_num(max(lo, 0))}{s}, {_num(max(hi, 0))}{s if math.isfinite(hi) else ''}]"
            self.error("E0302", f"interval `{written}` has a negative bound",
                       lo_span if lo < 0 else hi_span,
                       label="bounds count steps from now and cannot be negative",
                       help=f"use `{fixed}`; past-time operators ({quoted(PAST)}) look backwards "
                            "with non-negative bounds")
            return interval
        if lo > hi:
            self.error("E0301", f"interval `{written}` is inverted: {_num(lo)} > {_num(hi)}",
                       span, label="lower bound is above the upper bound",
                       help=f"write the smaller bound first: `[{_num(hi)}{s}, {_num(lo)}{s}]`")
            return interval
        if interval.seconds:
            return self.seconds(interval, written, (lo_span, hi_span))
        bad = [(b, where) for b, where in ((lo, lo_span), (hi, hi_span))
               if math.isfinite(b) and not b.is_integer()]
        for b, where in bad:
            self.error("E0303", f"interval bound `{_num(b)}` is not a whole number of steps",
                       where, label="steps must be integers",
                       help=f"use `{math.floor(b)}` or `{math.ceil(b)}`, or write seconds "
                            f"(`{_num(b)}s`) when the schema gives `dt`")
        if bad:
            return interval
        huge = [(b, where) for b, where in ((lo, lo_span), (hi, hi_span))
                if math.isfinite(b) and b > MAX_STEPS]
        for b, where in huge:
            self.too_many_steps(f"`{self.snippet(where) or _num(b)}`", where, None)
        if huge:
            return interval
        return ast.Interval(int(lo), int(hi) if math.isfinite(hi) else math.inf, False, span)

    def too_many_steps(self, bound: str, where: Span, steps: Fraction | None) -> None:
        label = ("more than 2**53 steps" if steps is None
                 else f"about {float(steps):.3g} steps" if steps < 1e300
                 else "over 1e300 steps")
        self.error("E0307", f"interval bound {bound} is too large", where, label=label,
                   help=f"a bound may be at most {MAX_STEPS:,} steps (2**53); for a window "
                        "that runs to the end of the trace write `inf`")

    def bound_spans(self, interval: ast.Interval) -> tuple[Span, Span]:
        """The spans of the two bounds, found in the source; the interval's own without it."""
        span = interval.span
        text = self.source.text[span.start : span.end] if self.source and span.line else ""
        if "\n" in text or text.count(",") != 1 or (text[:1], text[-1:]) != ("[", "]"):
            return span, span

        def part(start: int, end: int) -> Span:
            while start < end and text[start].isspace():
                start += 1
            while end > start and text[end - 1].isspace():
                end -= 1
            return Span(span.start + start, span.start + end, span.line, span.column + start,
                        span.line, span.column + end)

        comma = text.index(",")
        return part(1, comma), part(comma + 1, len(text) - 1)

    def seconds(self, interval: ast.Interval, written: str,
                spans: tuple[Span, Span]) -> ast.Interval:
        assert self.schema is not None
        dt = self.schema.dt
        if dt is None:
            if self.schema_failed:
                return interval
            named = self.named is not None
            self.error("E0304", f"interval `{written}` is in seconds, but schema "
                       f"`{self.schema.name}` gives no sampling period `dt`"
                       if named else f"interval `{written}` is in seconds, but no sampling "
                       "period `dt` is known", interval.span,
                       label="seconds need `dt`",
                       help=f"add `dt = ...` (seconds per step) to schema `{self.schema.name}`, "
                            "or write the interval in steps" if named else
                            "name a schema that sets `dt` (`schema NAME`), or write the "
                            "interval in steps")
            return interval
        step = Fraction(repr(dt))
        bounds: list[float] = []
        for b, where in zip((float(interval.lo), float(interval.hi)), spans, strict=True):
            if math.isinf(b):
                bounds.append(math.inf)
                continue
            steps = Fraction(repr(b)) / step
            if steps > MAX_STEPS:
                written_bound = self.snippet(where) or f"{_num(b)}s"
                self.too_many_steps(f"`{written_bound}` (with `dt = {_num(dt)}s`)", where, steps)
                bounds.append(math.nan)
                continue
            if steps.denominator != 1:
                below, above = math.floor(steps), math.ceil(steps)
                self.error(
                    "E0305", f"`{_num(b)}s` is not a whole number of steps of "
                    f"`dt = {_num(dt)}s`", where,
                    label=f"{_num(b)}s is {_decimal(steps)} steps",
                    help=f"use `{_decimal(below * step)}s` ({_steps(below)}) or "
                         f"`{_decimal(above * step)}s` ({_steps(above)})")
                bounds.append(math.nan)
                continue
            bounds.append(int(steps))
        if any(math.isnan(b) for b in bounds):
            return interval
        lo, hi = bounds
        return ast.Interval(int(lo), hi, False, interval.span)


# --------------------------------------------------------------------------------------------
# Small pure helpers
# --------------------------------------------------------------------------------------------


def _tail(span: Span, text: str) -> Span:
    """The span of `text` where it ends `span` (a declaration's last token)."""
    if span.line == 0:
        return span
    n = len(text)
    return Span(span.end - n, span.end, span.end_line, span.end_column - n, span.end_line,
                span.end_column)


def _names(node: ast.Node) -> Iterator[ast.Name]:
    """Every `Name` in `node`, in source order (iterative: bodies may be built by code)."""
    stack = [node]
    while stack:
        current = stack.pop()
        if isinstance(current, ast.Name):
            yield current
        stack.extend(reversed(ast.children(current)))


def _describe(name: str, binding: _Binding) -> str:
    """A note saying what `name` already is."""
    match binding:
        case _SignalBinding(schema=str(schema)):
            return f"`{name}` is already a signal of schema `{schema}`"
        case _SignalBinding(line=line):
            return f"`{name}` was first declared as a signal at line {line}"
        case _ConstBinding(decl=d):
            return f"`{name}` was first declared as a const at line {d.name_span.line}"
        case _LetBinding(decl=d):
            return f"`{name}` was first declared as a let at line {d.name_span.line}"
        case _SpecBinding(decl=d):
            return f"`{name}` was first declared as a spec at line {d.name_span.line}"
        case _:
            assert_never(binding)


def _listing(names: Sequence[str], limit: int = 10) -> str:
    shown = ", ".join(f"`{n}`" for n in names[:limit])
    more = f" and {len(names) - limit} more" if len(names) > limit else ""
    return f"{shown}{more}" if names else "no signals"


def _signal_dim(signal: Signal, span: Span) -> _Dim | None:
    unit = signal.unit.strip()
    if not unit:
        return None
    kind = _ANGLE_UNITS.get(unit.lower(), "other")
    return _Dim("rad" if kind == "rad" else "deg" if kind == "deg" else "other",
                f"`{signal.name}`", unit, span)


def _scale(a: _Dim | None, b: _Dim | None) -> _Dim | None:
    """The unit of `a * b` or `a / b`: kept when one side is a plain number, else unknown."""
    if a is None or b is None:
        return a or b
    return None


_ARITH: dict[str, ir.Kind] = {"+": "add", "-": "sub", "*": "mul", "/": "div"}


def _fold(node: ast.Node) -> float:
    """The value of a resolved constant expression (only numbers and arithmetic), folded as
    the kernels compute it (`stlc.ir.fold`: IEEE, NaN propagating through `min`/`max`)."""
    match node:
        case ast.Num(value=v):
            return v
        case ast.Neg(operand=o):
            return ir.fold("neg", _fold(o))
        case ast.BinOp(op=op, left=left, right=right):
            return ir.fold(_ARITH[op], _fold(left), _fold(right))
        case ast.Call(func="abs", args=(arg,)):
            return ir.fold("abs", _fold(arg))
        case ast.Call(func="min" | "max" as func, args=(first, *rest)):
            value = _fold(first)
            for arg in rest:
                value = ir.fold(func, value, _fold(arg))
            return value
    raise AssertionError(f"not a constant expression: {type(node).__name__}")


def _num(value: float) -> str:
    """A bound as the user would write it: `5`, `2.5`, `inf`."""
    value = float(value)
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value.is_integer() and abs(value) < 1e16:
        return str(int(value))
    return repr(value)


def _decimal(value: Fraction | int) -> str:
    """An exact decimal for a fraction whose denominator divides a power of ten, else ~3 places."""
    frac = Fraction(value)
    text = format(Decimal(frac.numerator) / Decimal(frac.denominator), "f")
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    if Fraction(text) != frac:
        return f"{float(frac):.3g}"
    return text


def _steps(n: int) -> str:
    return f"{n} step" if n == 1 else f"{n} steps"
