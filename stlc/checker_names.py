"""The checker's second and third passes: bind every declared name, then order the definitions.

What goes in: the `SpecFile`, its `SettledSchema` and the `Report`.
What comes out: `bind_names` gives the `Scope`: what each name is bound to (a signal of the
schema or of a `signal` line, a `const`, a `let`, a `spec`), with the names defined twice
(E0102; reserved words, E0010, for trees built by code), and the `param`s.
`dependency_order` gives the `const`s and `let`s, each after what it uses, and the names on
a cycle (E0103, each cycle reported once), so the next pass checks every body once, after
what it refers to.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import assert_never

from stlc import ast
from stlc.ast import Span
from stlc.checker_report import Report
from stlc.checker_schema import SettledSchema
from stlc.docs_links import doc_page
from stlc.schema import Signal
from stlc.syntax import RESERVED

# --------------------------------------------------------------------------------------------
# What names are bound to
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SignalBinding:
    signal: Signal
    schema: str | None = None
    """The schema it comes from; None for a `signal` line of the file."""
    line: int = 0
    valid: bool = True
    """False when its declaration is in error (`signal x: int`): uses are then quiet."""


@dataclass(frozen=True, slots=True)
class ConstBinding:
    decl: ast.ConstDecl


@dataclass(frozen=True, slots=True)
class LetBinding:
    decl: ast.LetDecl


@dataclass(frozen=True, slots=True)
class SpecBinding:
    decl: ast.SpecDecl


@dataclass(frozen=True, slots=True)
class ParamBinding:
    decl: ast.ParamDecl


Binding = SignalBinding | ConstBinding | LetBinding | SpecBinding | ParamBinding


@dataclass(slots=True)
class Scope:
    """Every name of the file, bound to its first definition."""

    bindings: dict[str, Binding] = field(default_factory=dict)
    contested: set[str] = field(default_factory=set)
    """Names defined twice: their uses are quiet, the duplicate is the one error."""

    def params(self) -> dict[str, ast.ParamDecl]:
        """The `param` declarations that their names mean, in source order."""
        return {name: b.decl for name, b in self.bindings.items()
                if isinstance(b, ParamBinding)}

    def owns(self, decl: ast.ConstDecl | ast.LetDecl | ast.SpecDecl) -> bool:
        """Whether `decl` is what its name means (not a reported second definition)."""
        binding = self.bindings.get(decl.name)
        return isinstance(binding, ConstBinding | LetBinding | SpecBinding) \
            and binding.decl is decl

    def body(self, name: str) -> ast.Node:
        binding = self.bindings[name]
        assert isinstance(binding, ConstBinding | LetBinding)
        return binding.decl.value


# --------------------------------------------------------------------------------------------
# (2) binding
# --------------------------------------------------------------------------------------------


def bind_names(file: ast.SpecFile, settled: SettledSchema, report: Report) -> Scope:
    scope = Scope()
    named = settled.named
    if named is not None:
        for sig in named.signals:
            scope.bindings[sig.name] = SignalBinding(sig, schema=named.name)
    inline: dict[str, ast.SignalDecl] = {}
    for decl in file.decls:
        match decl:
            case ast.SchemaRef():
                continue
            case ast.SignalDecl(name=name):
                if name in inline:
                    _duplicate(scope, report, name, decl.name_span, f"`{name}` was first "
                               f"declared as a signal at line {inline[name].name_span.line}")
                    continue
                inline[name] = decl
                if named is not None and name in named:
                    if named[name].type != decl.type:
                        scope.contested.add(name)  # E0405: which type the uses meant is moot
                    continue  # the schema's own signal
                # Not in the named schema (E0404): bound anyway, so its uses stay quiet.
                valid = named is None and decl.type in ("float", "bool")
                _bind(scope, report, name, decl.name_span, SignalBinding(
                    Signal(name, decl.type), line=decl.name_span.line, valid=valid))
            case ast.ConstDecl(name=name):
                _bind(scope, report, name, decl.name_span, ConstBinding(decl))
            case ast.LetDecl(name=name):
                _bind(scope, report, name, decl.name_span, LetBinding(decl))
            case ast.SpecDecl(name=name):
                _bind(scope, report, name, decl.name_span, SpecBinding(decl))
            case ast.ParamDecl(name=name):
                _bind(scope, report, name, decl.name_span, ParamBinding(decl))
            case _:
                assert_never(decl)
    return scope


def _bind(scope: Scope, report: Report, name: str, span: Span, binding: Binding) -> None:
    if name in RESERVED:
        # The grammar refuses reserved names (E0010); this catches trees built by code.
        report.error("E0010", f"`{name}` is a reserved word", span,
                     label="cannot be used as a name",
                     help=f"choose another name, e.g. `{name}_`; reserved words are listed "
                          f"in {doc_page('language')}")
    prior = scope.bindings.get(name)
    if prior is None:
        scope.bindings[name] = binding
    else:
        _duplicate(scope, report, name, span, _describe(name, prior))


def _duplicate(scope: Scope, report: Report, name: str, span: Span, note: str) -> None:
    scope.contested.add(name)
    report.error("E0102", f"the name `{name}` is defined twice", span,
                 label="defined again here", notes=[note],
                 help="give each signal, const, let and spec its own name")


def _describe(name: str, binding: Binding) -> str:
    """A note saying what `name` already is."""
    match binding:
        case SignalBinding(schema=str(schema)):
            return f"`{name}` is already a signal of schema `{schema}`"
        case SignalBinding(line=line):
            return f"`{name}` was first declared as a signal at line {line}"
        case ConstBinding(decl=d):
            return f"`{name}` was first declared as a const at line {d.name_span.line}"
        case LetBinding(decl=d):
            return f"`{name}` was first declared as a let at line {d.name_span.line}"
        case SpecBinding(decl=d):
            return f"`{name}` was first declared as a spec at line {d.name_span.line}"
        case ParamBinding(decl=d):
            return f"`{name}` was first declared as a param at line {d.name_span.line}"
        case _:
            assert_never(binding)


# --------------------------------------------------------------------------------------------
# (3) dependency order
# --------------------------------------------------------------------------------------------


def dependency_order(scope: Scope, report: Report) -> tuple[list[str], set[str]]:
    """Consts and lets, each after what it uses, and the names on a cycle; reports every
    cycle once (E0103)."""
    defs = [name for name, b in scope.bindings.items()
            if isinstance(b, ConstBinding | LetBinding)]
    uses = {name: [(n.id, n.span) for n in _names(scope.body(name))
                   if isinstance(scope.bindings.get(n.id), ConstBinding | LetBinding)]
            for name in defs}
    state: dict[str, int] = {}  # 1: being visited, 2: done
    order: list[str] = []
    cyclic: set[str] = set()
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
                cyclic.update(cycle)
                if frozenset(cycle) not in reported:
                    reported.add(frozenset(cycle))
                    _cycle(report, cycle, target, span)
    return order, cyclic


def _cycle(report: Report, cycle: list[str], target: str, span: Span) -> None:
    chain = " -> ".join(f"`{n}`" for n in [*cycle, target])
    report.error(
        "E0103", f"`{target}` is defined in terms of itself", span,
        label=f"`{target}` used inside its own definition",
        notes=[f"the definitions form a cycle: {chain}"] if len(cycle) > 1
        else [],
        help="a `let` or `const` is inlined where it is used, so it cannot "
             "refer to itself; to hold at every step, use `always`")


def _names(node: ast.Node) -> Iterator[ast.Name]:
    """Every `Name` in `node`, in source order (iterative: bodies may be built by code)."""
    stack = [node]
    while stack:
        current = stack.pop()
        if isinstance(current, ast.Name):
            yield current
        stack.extend(reversed(ast.children(current)))
