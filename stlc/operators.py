"""The operator table: one row per operator of the language, the one home of what each one is.

What goes in: nothing (this module imports nothing from `stlc`, so every layer may read it).
What comes out: `OPERATORS`, one `Operator` row per temporal operator and boolean connective,
in the order editors list them: its keyword and short spelling (a letter such as `G`, or a
symbol such as `&`), arity, interval kind, time direction, lattice, precedence and hover text;
the other reserved words by kind (`DECLARATIONS`, `RANGE_WORDS`, `CONSTANTS`, `FUNCTIONS`,
`UNITS`) and all of
them as `RESERVED`. The two copies that cannot import Python, the keyword blocks of
`grammar/stl.lark` and the keyword patterns of the VS Code TextMate grammar, are generated
from the table by `stlc.keyword_blocks` (`python -m stlc.keyword_blocks --write`).

Everything else derives from the rows and dispatches on their attributes, never on a keyword:
the AST's generic nodes (`ast.Temporal`, `ast.BinaryTemporal`) carry their row; the parser,
`fmt`, `syntax.RESERVED`, the syntax-error tables, the Pygments lexer, the language server,
the checker, `lower`, `explain` and `plot` read it. The table is keyed by keyword, never by an
AST class (the AST imports this module, so the reverse would be a circle).

Rows compare and hash by keyword alone, and pickle as a reference to their row here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, TypeAlias

Family: TypeAlias = Literal["temporal", "boolean"]
IntervalKind: TypeAlias = Literal["window", "none"]
"""`window`: takes an optional `[a, b]` (unwritten, `[0, inf]`); `none`: takes no interval."""
Direction: TypeAlias = Literal["future", "past"]
Lattice: TypeAlias = Literal["min", "max"]

# Precedence levels of the operators, loosest first (`stlc.fmt` continues the ladder with
# comparisons and arithmetic; grammar/stl.lark has one rule layer per level).
IMPLIES_LEVEL, OR_LEVEL, AND_LEVEL, BINARY_TEMPORAL_LEVEL, PREFIX_LEVEL = range(1, 6)


@dataclass(frozen=True, slots=True, repr=False)
class Operator:
    """One operator of the language."""

    keyword: str
    """The word spelling, e.g. `always`; what `stlc fmt` prints."""
    short: str = field(compare=False)
    """The other spelling: a capital letter for a temporal operator (`G`), a symbol for a
    connective (`&`)."""
    family: Family = field(compare=False)
    arity: Literal[1, 2] = field(compare=False)
    precedence: int = field(compare=False)
    """The level of the precedence ladder the operator stands at (`*_LEVEL` above)."""
    hover: str = field(compare=False)
    """What the language server shows for the keyword."""
    interval: IntervalKind = field(default="none", compare=False)
    """Whether the operator takes an interval (`window`) or none."""
    direction: Direction | None = field(default=None, compare=False)
    """Which way in time a temporal operator looks; None for a connective."""
    lattice: Lattice | None = field(default=None, compare=False)
    """The reduction that sets the robustness: `min` for the universal operators (and the
    outer min of release), `max` for the existential ones; None where it is neither."""
    glyphs: tuple[str, ...] = field(default=(), compare=False)
    """Characters other notations write for the operator; a syntax error names the keyword."""
    robustness: str = field(default="", compare=False)
    """`rho(., t)` as docs/semantics.md's tables define it (the language server's hover shows
    it; tests/test_lsp_tokens.py holds it equal to the page)."""
    empty_window: str | None = field(default=None, compare=False)
    """A temporal operator's value on an empty window, as docs/semantics.md gives it."""

    @property
    def token(self) -> str:
        """The grammar's terminal, e.g. `_ALWAYS`."""
        return "_" + self.keyword.upper()

    @property
    def rule(self) -> str:
        """The grammar alias of the operator's rule, i.e. the parser callback's name."""
        return self.keyword if self.family == "temporal" else self.keyword + "_"

    @property
    def spellings(self) -> tuple[str, str]:
        return self.keyword, self.short

    def __repr__(self) -> str:
        return f"Operator({self.keyword!r})"

    def __reduce__(self) -> tuple[Any, tuple[str]]:
        return by_keyword, (self.keyword,)


def _temporal(keyword: str, letter: str, *, arity: Literal[1, 2], direction: Direction,
              lattice: Lattice | None, hover: str, robustness: str, empty_window: str,
              interval: IntervalKind = "window", glyphs: tuple[str, ...] = ()) -> Operator:
    level = PREFIX_LEVEL if arity == 1 else BINARY_TEMPORAL_LEVEL
    return Operator(keyword, letter, "temporal", arity, level, hover, interval, direction,
                    lattice, glyphs, robustness, empty_window)


def _boolean(keyword: str, symbol: str, *, arity: Literal[1, 2], level: int,
             lattice: Lattice | None, hover: str, robustness: str,
             glyphs: tuple[str, ...]) -> Operator:
    return Operator(keyword, symbol, "boolean", arity, level, hover, "none", None, lattice,
                    glyphs, robustness)


# The rows. The hover text is what the language server shows; `next` takes no interval. The
# robustness is docs/semantics.md's definition, word for word.
ALWAYS = _temporal("always", "G", arity=1, direction="future", lattice="min", glyphs=("□",),
                   hover="`always[a, b] f` (`G`): f holds at every step of the window",
                   robustness="min over t' in [t+a, t+b] of rho(f, t')", empty_window="+inf")
EVENTUALLY = _temporal("eventually", "F", arity=1, direction="future", lattice="max",
                       glyphs=("◇", "◊"),
                       hover="`eventually[a, b] f` (`F`): f holds at some step of the window",
                       robustness="max over t' in [t+a, t+b] of rho(f, t')", empty_window="-inf")
HISTORICALLY = _temporal(
    "historically", "H", arity=1, direction="past", lattice="min",
    hover="`historically[a, b] f` (`H`): f held at every step of the past window",
    robustness="min over t' in [t-b, t-a] of rho(f, t')", empty_window="+inf")
ONCE = _temporal("once", "O", arity=1, direction="past", lattice="max",
                 hover="`once[a, b] f` (`O`): f held at some step of the past window",
                 robustness="max over t' in [t-b, t-a] of rho(f, t')", empty_window="-inf")
NEXT = _temporal("next", "X", arity=1, direction="future", lattice=None, interval="none",
                 hover="`next f` (`X`): f one step later",
                 robustness="rho(f, t+1) for t < T-1", empty_window="-inf at t = T-1")
UNTIL = _temporal("until", "U", arity=2, direction="future", lattice="max",
                  hover="`f until[a, b] g` (`U`)",
                  robustness="max over t' in [t+a, t+b] of min(rho(g, t'), min over t'' in "
                             "[t, t'-1] of rho(f, t''))", empty_window="-inf")
RELEASE = _temporal("release", "R", arity=2, direction="future", lattice="min",
                    hover="`f release[a, b] g` (`R`), the dual of until",
                    robustness="min over t' in [t+a, t+b] of max(rho(g, t'), max over t'' in "
                               "[t, t'-1] of rho(f, t''))", empty_window="+inf")
SINCE = _temporal("since", "S", arity=2, direction="past", lattice="max",
                  hover="`f since[a, b] g` (`S`), past-time until",
                  robustness="max over t' in [t-b, t-a] of min(rho(g, t'), min over t'' in "
                             "[t'+1, t] of rho(f, t''))", empty_window="-inf")
AND = _boolean("and", "&", arity=2, level=AND_LEVEL, lattice="min", glyphs=("∧",),
               hover="conjunction (`&`)", robustness="min of rho(f, t), rho(g, t)")
OR = _boolean("or", "|", arity=2, level=OR_LEVEL, lattice="max", glyphs=("∨",),
              hover="disjunction (`|`)", robustness="max of rho(f, t), rho(g, t)")
NOT = _boolean("not", "!", arity=1, level=PREFIX_LEVEL, lattice=None, glyphs=("¬",),
               hover="negation (`!`)", robustness="-rho(f, t)")
IMPLIES = _boolean("implies", "->", arity=2, level=IMPLIES_LEVEL, lattice=None,
                   glyphs=("→", "⇒"), hover="implication (`->`)",
                   robustness="max(-rho(f, t), rho(g, t))")
IFF = _boolean("iff", "<->", arity=2, level=IMPLIES_LEVEL, lattice=None, glyphs=("↔", "⇔"),
               hover="equivalence (`<->`)",
               robustness="min(max(-rho(f, t), rho(g, t)), max(-rho(g, t), rho(f, t)))")

OPERATORS: tuple[Operator, ...] = (ALWAYS, EVENTUALLY, HISTORICALLY, ONCE, NEXT, UNTIL, RELEASE,
                                   SINCE, AND, OR, NOT, IMPLIES, IFF)
"""Every operator, temporal ones first, in the order editors list them."""

TEMPORAL = tuple(op for op in OPERATORS if op.family == "temporal")
BOOLEAN = tuple(op for op in OPERATORS if op.family == "boolean")
PAST = tuple(sorted((op for op in TEMPORAL if op.direction == "past"),
                    key=lambda op: (op.arity, op.lattice == "min")))
"""The past-time operators, in the order messages name them: unary before binary, the
existential (max) before the universal (min)."""

DECLARATIONS = ("schema", "signal", "const", "let", "spec", "param")
RANGE_WORDS = ("in",)
"""`param p in [lo, hi]`: the word between a parameter's name and its range."""
CONSTANTS = ("true", "false", "inf")
FUNCTIONS = ("abs", "min", "max")
UNITS = ("deg", "rad")

WORD_DOCS: dict[str, str] = {
    "schema": "the file's signal schema: `schema cartpole`",
    "signal": "an inline signal: `signal x: float`",
    "const": "a named number: `const limit = 0.1`",
    "let": "a named expression or formula, inlined where used",
    "spec": "a named formula, the unit that is compiled",
    "param": "a parameter that `stlc mine` finds the tightest value of: `param p in [0, 10]`",
    "in": "the range of a parameter: `param p in [0, 10]`",
    "true": "the formula that always holds",
    "false": "the formula that never holds",
    "inf": "an unbounded interval end: `[0, inf]`",
    "abs": "`abs(e)`: absolute value",
    "min": "`min(a, b, ...)`: the smallest argument",
    "max": "`max(a, b, ...)`: the largest argument",
    "deg": "degrees: `12 deg` is 12 * pi / 180 rad",
    "rad": "radians",
}
"""What each reserved word that is no operator means, for completion and hover (an
operator's text is its row's `hover`); a function's text starts with its signature."""
SECONDS_DOC = "seconds: a bound such as `2.5s` is converted to steps with the schema's `dt`"
"""What the `s` of a bound in seconds means (one token with its number in the grammar)."""

GRAMMAR_ORDER = tuple(sorted(OPERATORS, key=lambda op: (op.family == "temporal", op.precedence)))
"""The operators as the grammar lists them: connectives, then temporal operators, each loosest
first."""

RESERVED_WORDS: tuple[str, ...] = (
    *DECLARATIONS, *RANGE_WORDS, *CONSTANTS, *(op.keyword for op in GRAMMAR_ORDER),
    *(op.short for op in GRAMMAR_ORDER if op.family == "temporal"), *FUNCTIONS, *UNITS)
"""The words that cannot be names, in the grammar's order: declarations, constants, the
operators' keywords, the temporal operators' letters, functions and units."""
RESERVED = frozenset(RESERVED_WORDS)

_BY_KEYWORD = {op.keyword: op for op in OPERATORS}
_BY_RULE = {op.rule: op for op in OPERATORS}


def by_keyword(keyword: str) -> Operator:
    """The row of `keyword` (`KeyError` for a word that is no operator's)."""
    return _BY_KEYWORD[keyword]


def by_rule(rule: str) -> Operator | None:
    """The row whose grammar alias is `rule`, or None."""
    return _BY_RULE.get(rule)


def quoted(ops: tuple[Operator, ...]) -> str:
    """`` `a`, `b`, `c` ``: the keywords of `ops` for a message."""
    return ", ".join(f"`{op.keyword}`" for op in ops)
