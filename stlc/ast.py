"""The STL abstract syntax tree.

What goes in: nothing; the parser (`stlc.parser`) builds these nodes from `.stl` text.
What comes out: frozen, slotted dataclasses with tuple children. Every node carries a
`span` pointing at the source text it came from; spans are excluded from equality and
hashing, so `parse(fmt(f)) == f` holds while diagnostics still point at what the user typed.

Formulas and arithmetic expressions share one tree: the grammar has a single precedence
ladder and the checker (`stlc.checker`) decides, per node, whether it denotes a number or a
formula. A bare identifier is a `Name`; whether it is a signal, a `const` or a `let` is a
question for the checker, not the parser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, TypeAlias

from stlc.operators import Operator


@dataclass(frozen=True, slots=True)
class Span:
    """A half-open range of characters in one source text, with 1-based line/column.

    Examples:
        >>> import stlc
        >>> file = stlc.parse("signal x: float\\nspec s = always (x > 0)")
        >>> file.decls[1].span
        Span(start=16, end=39, line=2, column=1, end_line=2, end_column=24)
    """

    start: int
    end: int
    line: int
    column: int
    end_line: int
    end_column: int

    def cover(self, other: Span) -> Span:
        """The smallest span containing both `self` and `other`."""
        first = self if self.start <= other.start else other
        last = self if self.end >= other.end else other
        return Span(first.start, last.end, first.line, first.column, last.end_line, last.end_column)


NO_SPAN = Span(0, 0, 0, 0, 0, 0)
"""Span of nodes built by code rather than parsed from text.

Examples:
    >>> import stlc
    >>> stlc.NO_SPAN.line, stlc.NO_SPAN.start == stlc.NO_SPAN.end
    (0, True)
"""


def _span() -> Span:
    return field(default=NO_SPAN, compare=False, hash=False, repr=False)


# --------------------------------------------------------------------------------------------
# Leaves and arithmetic
# --------------------------------------------------------------------------------------------

Unit: TypeAlias = Literal["deg", "rad"]


@dataclass(frozen=True, slots=True)
class Num:
    """A numeric literal as written, e.g. `12 deg`: `value=12.0, unit="deg"`."""

    value: float
    unit: Unit | None = None
    span: Span = _span()

    @property
    def si(self) -> float:
        """The value in base units (radians for angles)."""
        return math.radians(self.value) if self.unit == "deg" else self.value


@dataclass(frozen=True, slots=True)
class Name:
    """An identifier: a signal, a `const` or a `let`, resolved by the checker."""

    id: str
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class BoolConst:
    """`true` or `false`."""

    value: bool
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Neg:
    """Unary minus."""

    operand: Node
    span: Span = _span()


ArithOp: TypeAlias = Literal["+", "-", "*", "/"]


@dataclass(frozen=True, slots=True)
class BinOp:
    """`left op right` for op in + - * /."""

    op: ArithOp
    left: Node
    right: Node
    span: Span = _span()


Func: TypeAlias = Literal["abs", "min", "max"]


@dataclass(frozen=True, slots=True)
class Call:
    """`abs(e)`, `min(e, ...)`, `max(e, ...)`."""

    func: Func
    args: tuple[Node, ...]
    span: Span = _span()


CmpOp: TypeAlias = Literal["<", "<=", ">", ">="]


@dataclass(frozen=True, slots=True)
class Compare:
    """A predicate `left op right`; robustness `right - left` for < <=, `left - right` else."""

    op: CmpOp
    left: Node
    right: Node
    span: Span = _span()


# --------------------------------------------------------------------------------------------
# Boolean connectives
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Not:
    operand: Node
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class And:
    left: Node
    right: Node
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Or:
    left: Node
    right: Node
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Implies:
    left: Node
    right: Node
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Iff:
    left: Node
    right: Node
    span: Span = _span()


# --------------------------------------------------------------------------------------------
# Temporal operators: two generic nodes, each carrying its operator's row
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Interval:
    """`[lo, hi]`, inclusive on both ends; `hi` may be `math.inf`.

    `seconds` is true when the bounds were written with an `s` suffix (`[0s, 2.5s]`); the
    checker converts them to steps with the schema's `dt`. Bounds are kept as written (they
    may be non-integers or negative here; the checker rejects what is invalid).
    """

    lo: float
    hi: float
    seconds: bool = False
    span: Span = _span()
    lo_param: str | None = field(default=None, repr=False)
    """The time parameter written as the lower bound (`[tau, 5]`), whose number `lo` is then
    only a placeholder (0) until a value is chosen (`stlc.compile(spec, params=...)`)."""
    hi_param: str | None = field(default=None, repr=False)
    """The time parameter written as the upper bound (`[0, tau]`); `hi` is then 0."""

    @property
    def bounded(self) -> bool:
        return not math.isinf(self.hi)

    @property
    def params(self) -> tuple[str, ...]:
        """The time parameters among the bounds, lower bound first."""
        return tuple(p for p in (self.lo_param, self.hi_param) if p is not None)


UNBOUNDED = Interval(0, math.inf)
"""What a temporal operator written without an interval means: `[0, inf]`."""


@dataclass(frozen=True, slots=True)
class Temporal:
    """A unary temporal operator, `op[I] operand` (`G[I] operand`), e.g. `always[0, 5] f`.

    `op` is the operator's row of the table (`stlc.operators`): what it means (its direction
    in time, its lattice) is read from there. `interval` is None when none was written, and
    always for an operator that takes none (`op.interval == "none"`).
    """

    op: Operator
    interval: Interval | None
    operand: Node
    span: Span = _span()

    def __post_init__(self) -> None:
        if self.op.family != "temporal" or self.op.arity != 1:
            raise TypeError(f"`{self.op.keyword}` is not a unary temporal operator")


@dataclass(frozen=True, slots=True)
class BinaryTemporal:
    """A binary temporal operator, `left op[I] right`, e.g. `f until[0, 5] g`."""

    op: Operator
    interval: Interval | None
    left: Node
    right: Node
    span: Span = _span()

    def __post_init__(self) -> None:
        if self.op.family != "temporal" or self.op.arity != 2:
            raise TypeError(f"`{self.op.keyword}` is not a binary temporal operator")


Node: TypeAlias = (
    Num
    | Name
    | BoolConst
    | Neg
    | BinOp
    | Call
    | Compare
    | Not
    | And
    | Or
    | Implies
    | Iff
    | Temporal
    | BinaryTemporal
)
"""Any expression or formula node."""


# --------------------------------------------------------------------------------------------
# Declarations and files
# --------------------------------------------------------------------------------------------

SignalType: TypeAlias = Literal["float", "bool"]


@dataclass(frozen=True, slots=True)
class SchemaRef:
    """`schema cartpole`: the file's signals come from `specs/cartpole.schema.toml`."""

    name: str
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class SignalDecl:
    """`signal x: float`."""

    name: str
    type: SignalType
    span: Span = _span()
    name_span: Span = _span()


@dataclass(frozen=True, slots=True)
class ConstDecl:
    """`const limit = 0.1`: a named number (may use other consts)."""

    name: str
    value: Node
    span: Span = _span()
    name_span: Span = _span()


@dataclass(frozen=True, slots=True)
class LetDecl:
    """`let upright = abs(theta) < 12 deg`: a named expression or formula, inlined on use."""

    name: str
    value: Node
    span: Span = _span()
    name_span: Span = _span()


@dataclass(frozen=True, slots=True)
class SpecDecl:
    """`spec balance = always (...)`: a named formula, the unit that gets compiled."""

    name: str
    formula: Node
    span: Span = _span()
    name_span: Span = _span()


@dataclass(frozen=True, slots=True)
class ParamDecl:
    """`param p in [0, 10]`: a parameter, the number (or interval bound) `stlc mine` finds.

    The bounds are literal numbers as written (`Num`, with `deg`/`rad` when written);
    `seconds` is true when they were written in seconds (`param tau in [0s, 5s]`)."""

    name: str
    lo: Num
    hi: Num
    seconds: bool = False
    span: Span = _span()
    name_span: Span = _span()


Decl: TypeAlias = SchemaRef | SignalDecl | ConstDecl | LetDecl | SpecDecl | ParamDecl


@dataclass(frozen=True, slots=True)
class SpecFile:
    """A parsed `.stl` file: its declarations in source order.

    Examples:
        >>> import stlc
        >>> file = stlc.parse("signal x: float\\nspec s = always (x > 0)")
        >>> [type(decl).__name__ for decl in file.decls]
        ['SignalDecl', 'SpecDecl']
    """

    decls: tuple[Decl, ...]
    span: Span = _span()

    @property
    def specs(self) -> tuple[SpecDecl, ...]:
        return tuple(d for d in self.decls if isinstance(d, SpecDecl))


def children(node: Node) -> tuple[Node, ...]:
    """The direct sub-nodes of `node`, in source order."""
    match node:
        case Num() | Name() | BoolConst():
            return ()
        case Neg(operand=o) | Not(operand=o) | Temporal(operand=o):
            return (o,)
        case BinOp(left=a, right=b) | Compare(left=a, right=b):
            return (a, b)
        case And(left=a, right=b) | Or(left=a, right=b) | Implies(left=a, right=b):
            return (a, b)
        case Iff(left=a, right=b) | BinaryTemporal(left=a, right=b):
            return (a, b)
        case Call(args=args):
            return args
    raise AssertionError(f"unhandled node {type(node).__name__}")
