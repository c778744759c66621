"""Parse `.stl` text into a `stlc.ast.SpecFile`.

What goes in: source text (or bytes) and the name to report it under.
What comes out: a `SpecFile` whose nodes all carry spans, or a `StlError` holding one
diagnostic for the first syntax error; never a Lark exception or a Python traceback.
`comments(text)` gives the `# ...` comments, which the tree does not hold (`stlc fmt` keeps
them).

LALR builds the parse tree without recursion and `Transformer_NonRecursive` turns it into the
AST, so hostile nesting cannot overflow the stack here; a depth limit (`MAX_DEPTH`) keeps the
later recursive passes safe. Syntax errors go through `explain_syntax_error`, a table of the
classic mistakes (`&&`, `==`, `G[0,5)`, a missing operand, an unbalanced parenthesis, ...)
matched on the offending token, its neighbours and what the parser expected there.
"""

from __future__ import annotations

import math
import unicodedata
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, Literal, TypeVar, cast

from lark import Lark, Token, Transformer_NonRecursive, v_args
from lark.exceptions import (
    UnexpectedCharacters,
    UnexpectedEOF,
    UnexpectedInput,
    UnexpectedToken,
    VisitError,
)

from stlc import ast
from stlc.ast import Span
from stlc.diagnostics import Diagnostic, Source, StlError, normalize_newlines

MAX_SOURCE_BYTES = 1 << 16
"""Largest `.stl` file accepted (64 KiB): specs are small (the shipped ones are under 4 KiB),
and this bounds the time to parse and check one file. The pure-Python LALR parser and the
checker spend up to ~35 us of CPU per byte on the worst inputs found (nested parentheses, long
`and` chains): 2.4 s at this limit, 8 s at the former 256 KiB. `benchmarks/parse_worst_case.py`
measures it; docs/language.md has the figures."""

MAX_DEPTH = 200
"""Deepest nesting of a formula or expression accepted (parentheses alone do not count)."""

RESERVED = frozenset({
    "schema", "signal", "const", "let", "spec", "true", "false", "inf",
    "implies", "iff", "or", "and", "not", "until", "release", "since",
    "always", "eventually", "historically", "once", "next",
    "U", "R", "S", "G", "F", "H", "O", "X", "abs", "min", "max", "deg", "rad",
})
"""Words that cannot name a signal, const, let or spec (the grammar's NAME refuses them)."""


@dataclass(frozen=True, slots=True)
class Comment:
    """A `# ...` comment: its text (with the `#`, without the newline) and where it is."""

    text: str
    span: Span


@cache
def _lark() -> Lark:
    return Lark(
        grammar_text(), parser="lalr", lexer="basic", start=["start", "formula"],
        propagate_positions=True, maybe_placeholders=False,
    )


def grammar_text() -> str:
    """The grammar: `stlc.grammar/stl.lark` when installed, `grammar/stl.lark` in a checkout."""
    try:
        return (resources.files("stlc.grammar") / "stl.lark").read_text(encoding="utf-8")
    except (ModuleNotFoundError, FileNotFoundError):  # pragma: no cover - odd installs only
        path = Path(__file__).resolve().parent.parent / "grammar" / "stl.lark"
        return path.read_text(encoding="utf-8")


N = TypeVar("N")


class _Located(Exception):
    """A problem found while building the AST, raised out of the transformer."""

    def __init__(self, span: Span, detail: str = ""):
        self.span = span
        self.detail = detail

    def diagnostic(self, text: str, path: str) -> Diagnostic:
        raise NotImplementedError


class _TooDeep(_Located):
    def diagnostic(self, text: str, path: str) -> Diagnostic:
        return Diagnostic(
            "E0007", "formula is nested too deeply", _first_token(text, self.span),
            label=f"more than {MAX_DEPTH} levels deep from here", path=path,
            help=f"at most {MAX_DEPTH} levels of nesting are supported; name parts with `let`",
        )


class _Chained(_Located):
    def diagnostic(self, text: str, path: str) -> Diagnostic:
        return Diagnostic(
            "E0006", "comparisons cannot be chained", self.span,
            label="a second comparison", path=path,
            help="write `a < b < c` as `a < b and b < c`",
        )


class _HugeNumber(_Located):
    def diagnostic(self, text: str, path: str) -> Diagnostic:
        shown = self.detail if len(self.detail) <= 24 else self.detail[:20] + "..."
        return Diagnostic(
            "E0001", f"number `{shown}` is too large", self.span,
            label="larger than a 64-bit float", path=path,
            help="for an unbounded interval write `inf`; otherwise use a smaller number",
        )


class _MixedUnits(_Located):
    def diagnostic(self, text: str, path: str) -> Diagnostic:
        return Diagnostic(
            "E0012", "interval mixes steps and seconds", self.span,
            label="one bound in seconds, one in steps", path=path,
            help="give both bounds in seconds (`[1s, 2s]`) or both in steps (`[1, 2]`)",
        )


def _tok_span(tok: Token) -> Span:
    return Span(
        cast(int, tok.start_pos), cast(int, tok.end_pos), cast(int, tok.line),
        cast(int, tok.column), cast(int, tok.end_line), cast(int, tok.end_column),
    )


def _meta_span(meta: Any) -> Span:
    if getattr(meta, "empty", True):
        return ast.NO_SPAN
    return Span(meta.start_pos, meta.end_pos, meta.line, meta.column, meta.end_line,
                meta.end_column)


def _number(tok: Token, text: str | None = None) -> float:
    value = float(text if text is not None else str(tok))
    if math.isinf(value):
        raise _HugeNumber(_tok_span(tok), str(tok))
    return value


def _operator_span(node: Any, kids: tuple[Any, ...]) -> Span:
    """Where `node`'s own operator starts: between its operands for a binary node (so a long
    `a and b and ...` chain is blamed at the `and` that goes too deep), else its start."""
    span: Span = node.span
    if len(kids) == 2 and kids[0].span.line and kids[1].span.line:
        return Span(kids[0].span.end, kids[1].span.start, kids[0].span.end_line,
                    kids[0].span.end_column, kids[1].span.line, kids[1].span.column)
    return span


@v_args(meta=True, inline=True)
class _Builder(Transformer_NonRecursive[Token, Any]):
    """Reduce callbacks: each grammar alias becomes one AST node."""

    def __init__(self) -> None:
        super().__init__()
        self.depth: dict[int, int] = {}

    def _node(self, node: N, *kids: Any) -> N:
        depth = 1 + max((self.depth.get(id(k), 0) for k in kids), default=0)
        if depth > MAX_DEPTH:
            raise _TooDeep(_operator_span(cast(Any, node), kids))
        self.depth[id(node)] = depth
        return node

    # declarations ---------------------------------------------------------------------------
    def start(self, meta: Any, *decls: ast.Decl) -> ast.SpecFile:
        return ast.SpecFile(tuple(decls), _meta_span(meta))

    def formula(self, meta: Any, node: ast.Node) -> ast.Node:
        return node
    def schema_ref(self, meta: Any, name: Token) -> ast.SchemaRef:
        return ast.SchemaRef(str(name), _meta_span(meta))

    def signal_decl(self, meta: Any, name: Token, type_: Token) -> ast.SignalDecl:
        return ast.SignalDecl(str(name), cast(ast.SignalType, str(type_)), _meta_span(meta),
                              _tok_span(name))

    def const_decl(self, meta: Any, name: Token, value: ast.Node) -> ast.ConstDecl:
        return ast.ConstDecl(str(name), value, _meta_span(meta), _tok_span(name))

    def let_decl(self, meta: Any, name: Token, value: ast.Node) -> ast.LetDecl:
        return ast.LetDecl(str(name), value, _meta_span(meta), _tok_span(name))

    def spec_decl(self, meta: Any, name: Token, formula: ast.Node) -> ast.SpecDecl:
        return ast.SpecDecl(str(name), formula, _meta_span(meta), _tok_span(name))

    # connectives ----------------------------------------------------------------------------
    def implies(self, meta: Any, a: ast.Node, b: ast.Node) -> ast.Node:
        return self._node(ast.Implies(a, b, _meta_span(meta)), a, b)

    def iff(self, meta: Any, a: ast.Node, b: ast.Node) -> ast.Node:
        return self._node(ast.Iff(a, b, _meta_span(meta)), a, b)

    def or_(self, meta: Any, a: ast.Node, b: ast.Node) -> ast.Node:
        return self._node(ast.Or(a, b, _meta_span(meta)), a, b)

    def and_(self, meta: Any, a: ast.Node, b: ast.Node) -> ast.Node:
        return self._node(ast.And(a, b, _meta_span(meta)), a, b)

    def not_(self, meta: Any, a: ast.Node) -> ast.Node:
        return self._node(ast.Not(a, _meta_span(meta)), a)

    def next_(self, meta: Any, a: ast.Node) -> ast.Node:
        return self._node(ast.Next(a, _meta_span(meta)), a)

    # temporal -------------------------------------------------------------------------------
    def _unary_temporal(self, cls: Any, meta: Any, args: tuple[Any, ...]) -> ast.Node:
        interval = args[0] if len(args) == 2 else None
        operand = args[-1]
        node: ast.Node = cls(interval, operand, _meta_span(meta))
        return self._node(node, operand)

    def always(self, meta: Any, *args: Any) -> ast.Node:
        return self._unary_temporal(ast.Always, meta, args)

    def eventually(self, meta: Any, *args: Any) -> ast.Node:
        return self._unary_temporal(ast.Eventually, meta, args)

    def historically(self, meta: Any, *args: Any) -> ast.Node:
        return self._unary_temporal(ast.Historically, meta, args)

    def once(self, meta: Any, *args: Any) -> ast.Node:
        return self._unary_temporal(ast.Once, meta, args)

    def _binary_temporal(self, cls: Any, meta: Any, args: tuple[Any, ...]) -> ast.Node:
        left, right = args[0], args[-1]
        interval = args[1] if len(args) == 3 else None
        node: ast.Node = cls(interval, left, right, _meta_span(meta))
        return self._node(node, left, right)

    def until(self, meta: Any, *args: Any) -> ast.Node:
        return self._binary_temporal(ast.Until, meta, args)

    def release(self, meta: Any, *args: Any) -> ast.Node:
        return self._binary_temporal(ast.Release, meta, args)

    def since(self, meta: Any, *args: Any) -> ast.Node:
        return self._binary_temporal(ast.Since, meta, args)

    def interval(self, meta: Any, lo: tuple[float, bool], hi: tuple[float, bool]) -> ast.Interval:
        # `inf` and `0` mean the same in steps and seconds, so they may go unit-less beside a
        # seconds bound; any other mix (`[1, 2s]`) is ambiguous and refused.
        seconds = lo[1] or hi[1]
        if seconds and any(not b[1] and b[0] not in (0.0, math.inf) for b in (lo, hi)):
            raise _MixedUnits(_meta_span(meta))
        return ast.Interval(lo[0], hi[0], seconds, _meta_span(meta))

    def steps_bound(self, meta: Any, tok: Token) -> tuple[float, bool]:
        return _number(tok), False

    def seconds_bound(self, meta: Any, tok: Token) -> tuple[float, bool]:
        return _number(tok, tok[:-1]), True

    def negative_bound(self, meta: Any, tok: Token) -> tuple[float, bool]:
        return -_number(tok), False

    def negative_seconds_bound(self, meta: Any, tok: Token) -> tuple[float, bool]:
        return -_number(tok, tok[:-1]), True

    def inf_bound(self, meta: Any) -> tuple[float, bool]:
        return math.inf, False

    # comparisons and arithmetic -------------------------------------------------------------
    def compare(self, meta: Any, a: ast.Node, op: Token, b: ast.Node) -> ast.Node:
        return self._node(ast.Compare(cast(ast.CmpOp, str(op)), a, b, _meta_span(meta)), a, b)

    def chained_compare(self, meta: Any, *args: Any) -> ast.Node:
        # The grammar accepts chains only to say what is wrong with them.
        raise _Chained(_tok_span(args[3]))

    def _binop(self, op: str, meta: Any, a: ast.Node, b: ast.Node) -> ast.Node:
        return self._node(ast.BinOp(cast(ast.ArithOp, op), a, b, _meta_span(meta)), a, b)

    def add(self, meta: Any, a: ast.Node, b: ast.Node) -> ast.Node:
        return self._binop("+", meta, a, b)

    def sub(self, meta: Any, a: ast.Node, b: ast.Node) -> ast.Node:
        return self._binop("-", meta, a, b)

    def mul(self, meta: Any, a: ast.Node, b: ast.Node) -> ast.Node:
        return self._binop("*", meta, a, b)

    def div(self, meta: Any, a: ast.Node, b: ast.Node) -> ast.Node:
        return self._binop("/", meta, a, b)

    def neg(self, meta: Any, a: ast.Node) -> ast.Node:
        span = _meta_span(meta)
        if isinstance(a, ast.Num) and math.copysign(1.0, a.value) > 0:
            # `-1.5` is one literal; folding keeps `parse(fmt(f)) == f` for negative numbers.
            return self._node(ast.Num(-a.value, a.unit, span))
        return self._node(ast.Neg(a, span), a)

    def number(self, meta: Any, tok: Token, unit: Token | None = None) -> ast.Node:
        u = cast(ast.Unit, str(unit)) if unit is not None else None
        return self._node(ast.Num(_number(tok), u, _meta_span(meta)))

    def name(self, meta: Any, tok: Token) -> ast.Node:
        return self._node(ast.Name(str(tok), _tok_span(tok)))

    def true(self, meta: Any) -> ast.Node:
        return self._node(ast.BoolConst(True, _meta_span(meta)))

    def false(self, meta: Any) -> ast.Node:
        return self._node(ast.BoolConst(False, _meta_span(meta)))

    def call(self, meta: Any, func: Token, *args: ast.Node) -> ast.Node:
        return self._node(
            ast.Call(cast(ast.Func, str(func)), tuple(args), _meta_span(meta)), *args
        )




# --------------------------------------------------------------------------------------------
# Entry points
# --------------------------------------------------------------------------------------------


def decode(data: bytes | bytearray | memoryview, path: str) -> str:
    """Decode a source file's bytes (UTF-8, an optional BOM dropped) into the text the parser
    reads, with its line endings normalised (`\\r\\n` and a lone `\\r` become `\\n`), or
    raise a diagnostic."""
    data = bytes(data)
    if len(data) > MAX_SOURCE_BYTES:
        raise StlError([_too_large(len(data), path)])
    try:
        return normalize_newlines(data.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        good = normalize_newlines(data[: exc.start].decode("utf-8-sig"))
        span = _point(good, len(good))
        raise StlError([Diagnostic(
            "E0008", f"file is not valid UTF-8 (byte 0x{data[exc.start]:02x} at offset "
            f"{exc.start})", span, label="not UTF-8", path=path,
            help="save the file as UTF-8",
        )], [Source(path, good)]) from None


def _too_large(size: int, path: str) -> Diagnostic:
    return Diagnostic(
        "E0009", f"file is too large ({size:,} bytes)", path=path,
        help=f"a spec file may be at most {MAX_SOURCE_BYTES:,} bytes; split it into several "
             "files",
    )


Text = str | bytes | bytearray | memoryview
"""What the entry points read: text, or the UTF-8 bytes of a file in any bytes-like form."""


def source_text(text: Text, path: str = "<input>") -> str:
    """The text the parser reads from `text`: bytes decoded (`decode`), the size capped
    (E0009) and line endings normalised. Positions in diagnostics index this text.

    Anything but text or a bytes-like object raises `TypeError`."""
    if isinstance(text, bytes | bytearray | memoryview):
        return decode(text, path)
    if not isinstance(text, str):
        raise TypeError(f"stlc parses text (str) or UTF-8 bytes (bytes, bytearray, "
                        f"memoryview), not {type(text).__name__}")
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_SOURCE_BYTES:
        raise StlError([_too_large(size, path)])
    return normalize_newlines(text)


def _run(text: str, path: str, start: Literal["start", "formula"]) -> Any:
    source = Source(path, text)
    try:
        tree = _lark().parse(text, start=start)
    except UnexpectedInput as exc:
        raise StlError([explain_syntax_error(exc, text).at(path)], [source]) from None
    try:
        try:
            return _Builder().transform(tree)
        except VisitError as exc:
            raise exc.orig_exc from None
    except _Located as exc:
        raise StlError([exc.diagnostic(text, path)], [source]) from None


def parse(text: Text, path: str = "<input>") -> ast.SpecFile:
    """Parse a whole `.stl` file. Raises `StlError` with a diagnostic on bad input.

    `text` is a `str` or the file's bytes (`bytes`, `bytearray`, `memoryview`: UTF-8, an
    optional BOM). An empty file parses to `SpecFile(())`; that it holds no spec is the
    checker's error.
    """
    return cast(ast.SpecFile, _run(source_text(text, path), path, "start"))


def parse_formula(text: Text, path: str = "<input>") -> ast.Node:
    """Parse a single formula or expression, e.g. `always (x < 1)`."""
    return cast(ast.Node, _run(source_text(text, path), path, "formula"))


def comments(text: str) -> tuple[Comment, ...]:
    """The `# ...` comments of `text` in source order (up to a character that cannot lex)."""
    found: list[Comment] = []
    try:
        for tok in _lark().lex(text, dont_ignore=True):
            if tok.type == "COMMENT":
                found.append(Comment(str(tok), _tok_span(tok)))
    except UnexpectedCharacters:
        pass
    return tuple(found)


def tokens(text: str) -> Iterator[Token]:
    """The tokens of `text` (comments and spaces skipped), up to the first that cannot lex."""
    try:
        yield from _lark().lex(text)
    except UnexpectedCharacters:
        return


# --------------------------------------------------------------------------------------------
# Syntax errors: the classic mistakes get their own words
# --------------------------------------------------------------------------------------------

_OPERAND_START = frozenset({
    "NAME", "NUMBER", "LPAR", "FUNC", "_TRUE", "_FALSE", "MINUS",
    "_NOT", "_ALWAYS", "_EVENTUALLY", "_HISTORICALLY", "_ONCE", "_NEXT",
})
_PREFIX = frozenset({"_NOT", "_ALWAYS", "_EVENTUALLY", "_HISTORICALLY", "_ONCE", "_NEXT"})
_BINARY = frozenset({
    "_AND", "_OR", "_IMPLIES", "_IFF", "_UNTIL", "_RELEASE", "_SINCE",
    "CMP", "PLUS", "MINUS", "STAR", "SLASH",
})
_TEMPORAL = frozenset({
    "_ALWAYS", "_EVENTUALLY", "_HISTORICALLY", "_ONCE", "_UNTIL", "_RELEASE", "_SINCE",
})
_DECL = frozenset({"_SCHEMA", "_SIGNAL", "_CONST", "_LET", "_SPEC"})
_UNIT_LIKE = frozenset({"degree", "degrees", "degs", "radian", "radians", "rads"})

_OTHER_LANGUAGES = {
    # character: the help that says what to write instead
    "^": "there is no power operator: write `x * x`",
    "%": "there is no remainder operator",
    "~": "negation is written `not` (or `!`)",
    "∧": "write `and` (or `&`)",
    "∨": "write `or` (or `|`)",
    "¬": "write `not` (or `!`)",
    "→": "write `implies` (or `->`)",
    "⇒": "write `implies` (or `->`)",
    "↔": "write `iff` (or `<->`)",
    "⇔": "write `iff` (or `<->`)",
    "≤": "write `<=`",
    "≥": "write `>=`",
    "≠": "there is no inequality operator: write `not (abs(a - b) <= eps)`",
    "□": "write `always` (or `G`)",
    "◇": "write `eventually` (or `F`)",
    "◊": "write `eventually` (or `F`)",
    "−": "minus is the ASCII `-`",
    "×": "write `*`",
    "÷": "write `/`",
    "∞": "write `inf`",
}

_WORDS = {
    "NAME": "a name", "NUMBER": "a number", "SECONDS": "a time in seconds",
    "CMP": "a comparison", "LPAR": "`(`", "RPAR": "`)`", "LSQB": "`[`", "RSQB": "`]`",
    "COMMA": "`,`", "COLON": "`:`", "EQUAL": "`=`", "PLUS": "`+`", "MINUS": "`-`",
    "STAR": "`*`", "SLASH": "`/`", "FUNC": "`abs`, `min` or `max`", "UNIT": "a unit",
    "$END": "the end of the file", "_AND": "`and`", "_OR": "`or`", "_NOT": "`not`",
    "_IMPLIES": "`implies`", "_IFF": "`iff`", "_UNTIL": "`until`", "_RELEASE": "`release`",
    "_SINCE": "`since`", "_ALWAYS": "`always`", "_EVENTUALLY": "`eventually`",
    "_HISTORICALLY": "`historically`", "_ONCE": "`once`", "_NEXT": "`next`",
    "_TRUE": "`true`", "_FALSE": "`false`", "_INF": "`inf`", "_SCHEMA": "`schema`",
    "_SIGNAL": "`signal`", "_CONST": "`const`", "_LET": "`let`", "_SPEC": "`spec`",
}


def _point(text: str, pos: int, length: int = 1) -> Span:
    """A span of `length` characters at offset `pos`, clamped into the text (at its end, an
    empty span: the renderer still draws one caret there)."""
    pos = max(0, min(pos, len(text)))
    length = min(length, len(text) - pos)
    line = text.count("\n", 0, pos) + 1
    column = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return Span(pos, pos + length, line, column, line, column + length)


def _first_token(text: str, span: Span) -> Span:
    """The first token inside `span` (skipping spaces, comments and parentheses)."""
    if not span.line:
        return span
    for tok in tokens(text[span.start:max(span.end, span.start + 1)]):
        if tok.type not in ("LPAR", "RPAR"):
            return _point(text, span.start + cast(int, tok.start_pos), len(tok))
    return _point(text, span.start)


def _after(text: str, tok: Token) -> Span:
    """A one-character span just after `tok`, where something is missing."""
    return _point(text, cast(int, tok.end_pos))


@dataclass(frozen=True)
class _Failure:
    """Where the parse stopped: the offending token (None at the end of the file), the tokens
    before it, the one after it, and the terminals the parser would have accepted."""

    text: str
    tok: Token | None
    before: tuple[Token, ...]
    after: Token | None
    expected: frozenset[str]

    @property
    def prev(self) -> Token | None:
        return self.before[-1] if self.before else None

    @property
    def kind(self) -> str:
        return self.tok.type if self.tok is not None else "$END"

    def adjacent(self, a: Token | None, b: Token | None) -> bool:
        return a is not None and b is not None and a.end_pos == b.start_pos

    def span(self) -> Span:
        if self.tok is not None:
            return _tok_span(self.tok)
        return _point(self.text, len(self.text.rstrip()))

    def operand_position(self) -> bool:
        return "NUMBER" in self.expected and "SECONDS" not in self.expected

    def unclosed(self, opener: str = "LPAR", closer: str = "RPAR") -> Token | None:
        """The innermost bracket opened before the failure and not closed."""
        stack: list[Token] = []
        for t in self.before:
            if t.type == opener:
                stack.append(t)
            elif t.type == closer and stack:
                stack.pop()
        return stack[-1] if stack else None

    def declaration(self) -> tuple[Token, Token | None] | None:
        """The keyword (and name) of the declaration the failure is in."""
        for i in range(len(self.before) - 1, -1, -1):
            if self.before[i].type in _DECL:
                name = self.before[i + 1] if i + 1 < len(self.before) else None
                return self.before[i], name
        return None


def _show(tok: Token | None) -> str:
    return "the end of the file" if tok is None else f"`{tok}`"


def _describe(expected: frozenset[str]) -> str:
    words = sorted({_WORDS.get(t, "a symbol") for t in expected})
    if len(words) > 5:
        if "NUMBER" in expected:
            return "a formula or an expression"
        if "_AND" in expected:
            return "an operator or a new declaration" if "_SPEC" in expected else "an operator"
        if expected <= _DECL | {"$END"}:
            return "a declaration"
        return "something else"
    if len(words) == 1:
        return words[0]
    return ", ".join(words[:-1]) + " or " + words[-1]


def _failure(exc: UnexpectedToken | UnexpectedEOF, text: str) -> _Failure:
    tok = getattr(exc, "token", None)
    if tok is not None and tok.type == "$END":
        tok = None
    # Lex only as far as the token after the failure: the rest of a large file is irrelevant.
    before_list: list[Token] = []
    after: Token | None = None
    for t in tokens(text):
        if tok is not None and cast(int, t.start_pos) >= cast(int, tok.end_pos):
            after = t
            break
        if tok is None or cast(int, t.end_pos) <= cast(int, tok.start_pos):
            before_list.append(t)
    before = tuple(before_list)
    return _Failure(text, tok, before, after, frozenset(exc.expected or ()))


def explain_syntax_error(exc: UnexpectedInput, text: str) -> Diagnostic:
    """Turn a Lark parse failure on `text` into one human diagnostic."""
    if isinstance(exc, UnexpectedCharacters):
        return _bad_character(text, cast(int, exc.pos_in_stream))
    if isinstance(exc, UnexpectedToken | UnexpectedEOF):
        failure = _failure(exc, text)
        for rule in _RULES:
            found = rule(failure)
            if found is not None:
                return found
        return _generic(failure)
    return Diagnostic("E0001", "syntax error", _point(text, 0))  # pragma: no cover


def _bad_character(text: str, pos: int) -> Diagnostic:
    span = _point(text, pos)
    if pos >= len(text):  # pragma: no cover - the lexer fails only on a character
        return Diagnostic("E0001", "unexpected end of file", span, label="here",
                          help="see docs/language.md for the grammar")
    ch = text[pos]
    if ch in _OTHER_LANGUAGES:
        return Diagnostic("E0002", f"`{ch}` is not an STL operator", span,
                          label="not part of the language", help=_OTHER_LANGUAGES[ch])
    if ch == ";":
        return Diagnostic("E0001", "unexpected `;`", span, label="not needed",
                          help="declarations need no separator; remove the `;`")
    if ch in "\"'":
        return Diagnostic("E0001", "STL has no strings", span, label="unexpected quote",
                          help="names are written without quotes: `spec reach = ...`")
    if ch == ".":
        return Diagnostic("E0001", "unexpected `.`", span, label="not part of a number or name",
                          help="numbers are written `0.5` or `.5`; names cannot contain `.`")
    if not ch.isprintable() or unicodedata.category(ch).startswith("Z"):
        return Diagnostic("E0001", f"unexpected character U+{ord(ch):04X}", span,
                          label="invisible character",
                          help="remove it; spec files are plain text")
    if ch.isalpha() or ch.isdigit():
        return Diagnostic("E0001", f"`{ch}` cannot be part of a name", span,
                          label="not ASCII",
                          help="names use ASCII letters, digits and `_` (write `theta`, not `θ`)")
    return Diagnostic("E0001", f"unexpected character `{ch}`", span,
                      label="not part of the language",
                      help="see docs/language.md for the symbols a spec may use")


# Each rule looks at a failure and either explains it or passes (returns None); the first
# that explains it wins, so the specific mistakes come before the general ones.

_Rule = Callable[[_Failure], Diagnostic | None]
_RULES: list[_Rule] = []
_EXAMPLES = {
    "schema": "schema cartpole", "signal": "signal x: float", "const": "const limit = 0.1",
    "let": "let upright = abs(theta) < 12 deg", "spec": "spec reach = eventually (x > 0.4)",
}


def _rule(fn: _Rule) -> _Rule:
    _RULES.append(fn)
    return fn


def _diag(code: str, message: str, span: Span, label: str, help: str) -> Diagnostic:
    return Diagnostic(code, message, span, label=label, help=help)


@_rule
def _declaration(f: _Failure) -> Diagnostic | None:
    """A declaration missing its keyword, name, `=`, `:` or type; a reserved word as a name."""
    tok, prev = f.tok, f.prev
    if ("_SPEC" in f.expected and tok is not None and tok.type == "NAME"
            and f.after is not None and f.after.type in ("EQUAL", "COLON")):
        if f.after.type == "COLON":
            fix = f"write `signal {tok}: float` (or `bool`)"
        else:
            fix = (f"write `spec {tok} = ...` for a spec, `let {tok} = ...` for a named "
                   f"formula, or `const {tok} = ...` for a number")
        return _diag("E0011", f"`{tok}` is missing a declaration keyword", _tok_span(tok),
                     "expected `spec`, `let`, `const` or `signal` before this", fix)
    if f.expected == {"NAME"}:
        if prev is not None and prev.type == "COLON":
            label = "expected `float` or `bool`"
            if tok is None or tok.type in _DECL:
                return _diag("E0011", "a signal declaration needs a type", _after(f.text, prev),
                             label, "write `signal x: float` or `signal x: bool`")
            return _diag("E0011", f"expected a signal type, found {_show(tok)}", f.span(), label,
                         "write `signal x: float` or `signal x: bool`")
        keyword = str(prev) if prev is not None else "the keyword"
        if tok is not None and str(tok) in RESERVED:
            return _diag("E0010", f"`{tok}` is a reserved word", _tok_span(tok),
                         "cannot be used as a name",
                         f"choose another name, e.g. {_alternatives(str(tok))}; reserved "
                         "words are listed in docs/language.md")
        example = _EXAMPLES.get(keyword, "spec name = formula")
        if tok is None or tok.type in _DECL:
            where = _after(f.text, prev) if prev is not None else f.span()
            return _diag("E0011", f"expected a name after `{keyword}`", where, "name missing",
                         f"write e.g. `{example}`")
        return _diag("E0011", f"expected a name after `{keyword}`, found {_show(tok)}", f.span(),
                     "not a name", f"write e.g. `{example}`; names start with a letter or `_` "
                     "and continue with letters, digits and `_`")
    if f.expected == {"EQUAL"} or f.expected == {"COLON"}:
        sign = "=" if f.expected == {"EQUAL"} else ":"
        decl = f.declaration()
        head = f"`{decl[0]} {decl[1]}`" if decl and decl[1] is not None else "the declaration"
        example = "signal x: float" if sign == ":" else "spec name = formula"
        if (tok is not None and tok.type == "COLON" and sign == "=" and f.after is not None
                and f.after.type == "EQUAL" and f.adjacent(tok, f.after)):
            return _diag("E0011", "declarations use `=`, not `:=`",
                         _tok_span(tok).cover(_tok_span(f.after)), "write `=`",
                         f"write `{example}`")
        if tok is not None and tok.type == "EQUAL" and sign == ":":
            return _diag("E0011", "a signal declaration takes `:` and a type", _tok_span(tok),
                         "expected `:`", "write `signal x: float`; signals have no value")
        if tok is None or tok.type in _DECL:
            where = _after(f.text, prev) if prev is not None else f.span()
            return _diag("E0011", f"expected `{sign}` after {head}", where, f"expected `{sign}`",
                         f"write `{example}`")
        return _diag("E0011", f"expected `{sign}` after {head}, found {_show(tok)}", f.span(),
                     f"expected `{sign}` before this", f"write `{example}`")
    # LALR reduces on a `)` that may close a group elsewhere, so the parser can stop at a
    # declaration boundary on one; unbalanced closers are the parenthesis rule's business.
    if ("_SPEC" in f.expected and f.expected <= _DECL | {"$END"} and tok is not None
            and tok.type not in ("RPAR", "RSQB")):
        return _diag("E0011", f"expected a declaration, found {_show(tok)}", f.span(),
                     "not a declaration",
                     "a file holds declarations: `schema`, `signal`, `const`, `let` and `spec`")
    return None


@_rule
def _doubled_operator(f: _Failure) -> Diagnostic | None:
    """`&&`, `||`, `**`, `==`, `=>`, `=<`, `!=`: operators from other languages."""
    tok, prev, nxt = f.tok, f.prev, f.after
    if tok is None:
        return None
    pair = str(tok) + (str(nxt) if f.adjacent(tok, nxt) else "")
    back = (str(prev) if f.adjacent(prev, tok) else "") + str(tok)
    if back in ("&&", "||", "**") and prev is not None:
        span = _tok_span(prev).cover(_tok_span(tok))
        if back == "**":
            return _diag("E0002", "`**` is not an STL operator", span, "no power operator",
                         "there is no power operator: write `x * x`")
        single, word = ("&", "and") if back == "&&" else ("|", "or")
        return _diag("E0002", f"`{back}` is not an STL operator", span,
                     f"use `{word}` or `{single}`", f"write `a {word} b` or `a {single} b`")
    if tok.type == "EQUAL" and "EQUAL" not in f.expected and "COLON" not in f.expected:
        if back == "==" and prev is not None:
            return _equality(_tok_span(prev).cover(_tok_span(tok)))
        if pair == "==" and nxt is not None:
            return _equality(_tok_span(tok).cover(_tok_span(nxt)))
        if pair in ("=>", "=<") and nxt is not None:
            right = "`->` (or `implies`)" if pair == "=>" else "`<=`"
            return _diag("E0002", f"`{pair}` is not an STL operator",
                         _tok_span(tok).cover(_tok_span(nxt)), "not an operator",
                         f"write {right}")
        return _diag("E0002", "`=` is not a comparison", _tok_span(tok), "not allowed here",
                     "`=` only names things in declarations; compare with `<=`, `>=`, `<` "
                     "or `>`")
    if str(tok) == "!" and pair == "!=" and nxt is not None:
        return _diag("E0002", "`!=` is not an STL comparison",
                     _tok_span(tok).cover(_tok_span(nxt)), "not allowed here",
                     "write `not (abs(a - b) <= eps)`, or compare with `<` or `>`")
    return None


def _alternatives(word: str) -> str:
    lower = word.lower()
    if lower != word and lower not in RESERVED:
        return f"`{lower}` or `{word}_`"
    return f"`{word}_` or `my_{word}`"


def _equality(span: Span) -> Diagnostic:
    return _diag("E0002", "`==` is not an STL comparison", span, "not allowed here",
                 "compare with `<=`, `>=`, `<` or `>`; equality of real signals is written "
                 "`abs(a - b) <= eps`")


@_rule
def _interval(f: _Failure) -> Diagnostic | None:
    """Malformed intervals: `G[0,5)`, `[0 5]`, `[a, 5]`, `[0, 5, 6]`, `G(0, 5]`."""
    tok = f.tok
    bound_position = "SECONDS" in f.expected
    tail_position = bool(f.expected) and f.expected <= {"COMMA", "RSQB"}
    opener = f.unclosed("LSQB", "RSQB")
    example = "write intervals as `[lo, hi]`, e.g. `[0, 5]`, `[2, inf]` or `[0s, 2.5s]`"
    if bound_position:
        if tok is None or tok.type in _DECL:
            return _unclosed_interval(f, opener, example)
        if tok.type in ("RSQB", "COMMA"):
            return _diag("E0005", "an interval bound is missing", _tok_span(tok),
                         "expected a number before this", example)
        if tok.type == "NAME":
            return _diag("E0005", "interval bounds must be numbers", _tok_span(tok),
                         "not a number", "use a number of steps, `inf`, or seconds such as "
                         "`2.5s`; names and expressions are not allowed in intervals")
        return _diag("E0005", f"expected an interval bound, found {_show(tok)}", f.span(),
                     "expected a number", example)
    if tail_position:
        commas = 0
        for t in reversed(f.before):
            if t.type == "LSQB":
                break
            commas += t.type == "COMMA"
        if tok is None or tok.type in _DECL:
            return _unclosed_interval(f, opener, example)
        if tok.type == "RPAR":
            return _diag("E0005", "an interval must end with `]`", _tok_span(tok),
                         "expected `]`", "intervals are closed on both ends: write `[0, 5]`")
        if commas == 0 and tok.type == "RSQB":
            return _diag("E0005", "an interval needs two bounds", _tok_span(tok),
                         "expected `, hi` before this", example)
        if commas == 0:
            return _diag("E0005", "expected `,` between the interval's bounds", f.span(),
                         "expected `,` before this", example)
        if tok.type == "COMMA":
            return _diag("E0005", "an interval has exactly two bounds", _tok_span(tok),
                         "expected `]`", example)
        return _diag("E0005", f"expected `]`, found {_show(tok)}", f.span(), "expected `]`",
                     example)
    if tok is not None and tok.type == "LSQB" and f.operand_position():
        return _diag("E0005", "an interval must follow a temporal operator", _tok_span(tok),
                     "no operator before this interval",
                     "write `always[0, 5] f`, `eventually[0, 5] f` or `f until[0, 5] g`")
    b = f.before
    if (tok is not None and tok.type == "COMMA" and len(b) >= 3 and b[-3].type in _TEMPORAL
            and b[-2].type == "LPAR" and f.unclosed() is b[-2]):
        return _diag("E0005", "intervals are written with square brackets",
                     _tok_span(b[-2]), "expected `[`", example)
    return None


def _unclosed_interval(f: _Failure, opener: Token | None, example: str) -> Diagnostic:
    span = _tok_span(opener) if opener is not None else f.span()
    return _diag("E0005", "unclosed interval", span, "this `[` is never closed", example)


@_rule
def _parenthesis(f: _Failure) -> Diagnostic | None:
    """Unbalanced parentheses, both ways, and `()`."""
    tok, prev = f.tok, f.prev
    if tok is not None and tok.type == "RPAR" and "RPAR" not in f.expected:
        if prev is not None and prev.type == "LPAR":
            return _diag("E0004", "empty parentheses", _tok_span(prev).cover(_tok_span(tok)),
                         "expected a formula or expression inside",
                         "put a formula or expression between `(` and `)`, or remove them")
        if f.operand_position() and prev is not None and (prev.type in _BINARY | _PREFIX):
            return _missing_right(f, prev)
        if f.unclosed() is None:
            return _diag("E0003", "unmatched `)`", _tok_span(tok), "no `(` to close",
                         "remove it, or add the `(` it closes")
    if (tok is None or tok.type in _DECL) and "RPAR" in f.expected:
        opener = f.unclosed()
        if opener is not None:
            return _diag("E0003", "unclosed `(`", _tok_span(opener), "this `(` is never closed",
                         "add the `)` that closes it")
    if (tok is None or tok.type in _DECL) and prev is not None and prev.type in ("LPAR",
                                                                                  "COMMA"):
        opener = f.unclosed()
        if opener is not None:
            return _diag("E0003", "unclosed `(`", _tok_span(opener), "this `(` is never closed",
                         "complete the expression and add the `)` that closes it")
    return None


def _missing_right(f: _Failure, op: Token) -> Diagnostic:
    if op.type in _PREFIX or op.type == "RSQB":
        return _diag("E0004", f"`{op}` is missing its operand", _tok_span(op),
                     "expected a formula after this",
                     f"write `{op} f` for some formula `f`")
    return _diag("E0004", f"`{op}` is missing its right operand", _tok_span(op),
                 "expected an operand after this",
                 "an operator needs a formula or expression on each side")


@_rule
def _missing_operand(f: _Failure) -> Diagnostic | None:
    """`x > 1 and`, `and x`, `x +`, `always`, `spec a =`: an operator without its argument."""
    if not f.operand_position():
        return None
    tok, prev = f.tok, f.prev
    if tok is not None and tok.type not in _DECL and tok.type not in _BINARY | {"RSQB", "COMMA",
                                                                                  "COLON"}:
        return None
    if prev is None:
        return None
    if tok is None or tok.type in _DECL:
        if prev.type == "EQUAL":
            decl = f.declaration()
            what = "a formula" if decl and decl[0].type == "_SPEC" else "an expression"
            head = f"`{decl[0]} {decl[1]}`" if decl and decl[1] is not None else "it"
            return _diag("E0004", f"expected {what} after `=`", _tok_span(prev),
                         f"{head} has no value", f"write {what} after `=`")
        if prev.type == "RSQB":
            op = _interval_owner(f)
            return _missing_right(f, op if op is not None else prev)
        if prev.type in _BINARY | _PREFIX:
            return _missing_right(f, prev)
        return None
    # An operator where an operand should start.
    if prev.type in _BINARY | _PREFIX:
        return _diag("E0004", f"expected an operand after `{prev}`, found `{tok}`",
                     _tok_span(tok), "expected a formula or expression before this",
                     "an operator is missing its argument here")
    if prev.type == "RSQB":
        op = _interval_owner(f)
        name = f"`{f.text[op.start_pos:prev.end_pos]}`" if op is not None else "the interval"
        return _diag("E0004", f"expected an operand after {name}, found `{tok}`",
                     _tok_span(tok), "expected a formula before this",
                     "a temporal operator is followed by its interval, then its formula")
    if tok.type in _BINARY:
        return _diag("E0004", f"`{tok}` is missing its left operand", _tok_span(tok),
                     "nothing on its left", "an operator needs a formula or expression on "
                     "each side")
    return None


def _interval_owner(f: _Failure) -> Token | None:
    """The temporal operator whose interval ends at the last token before the failure."""
    for i in range(len(f.before) - 1, -1, -1):
        if f.before[i].type == "LSQB":
            return f.before[i - 1] if i > 0 and f.before[i - 1].type in _TEMPORAL else None
    return None


@_rule
def _misplaced_token(f: _Failure) -> Diagnostic | None:
    """Tokens valid elsewhere: `inf`, `2s` or `deg` in a formula, `abs` without `(`,
    `sqrt(x)`, `12 degrees`."""
    tok, prev = f.tok, f.prev
    if prev is not None and prev.type == "FUNC" and f.expected == {"LPAR"}:
        return _diag("E0001", f"`{prev}` must be followed by `(`",
                     f.span() if tok is not None else _after(f.text, prev),
                     "expected `(`", f"write `{prev}(x)`")
    if tok is None:
        return None
    if tok.type == "_INF":
        return _diag("E0001", "`inf` can only be an interval bound", _tok_span(tok),
                     "not a number", "compare with a large number instead, or drop the bound")
    if tok.type == "SECONDS":
        return _diag("E0001", f"`{tok}` is a time, allowed only in an interval",
                     _tok_span(tok), "seconds outside an interval",
                     "write times in intervals, e.g. `eventually[0s, 2.5s] f`; elsewhere "
                     "use a plain number")
    if tok.type == "UNIT":
        return _diag("E0001", f"`{tok}` must follow a number", _tok_span(tok),
                     "unit without a number", f"write a literal such as `12 {tok}`")
    if prev is not None and prev.type == "NAME" and tok.type == "LPAR" and f.adjacent(prev, tok):
        return _diag("E0001", f"unknown function `{prev}`", _tok_span(prev), "not a function",
                     "the functions are `abs`, `min` and `max`")
    if (prev is not None and prev.type == "NUMBER" and tok.type == "NAME"
            and str(tok) in _UNIT_LIKE):
        return _diag("E0001", f"`{tok}` is not a unit", _tok_span(tok), "unknown unit",
                     "the units are `deg` and `rad`: write `12 deg`")
    for word in (tok, prev):
        # `x > 1 AND y`, `Always x`: a keyword in the wrong case reads as a name.
        if (word is not None and word.type == "NAME" and str(word) not in RESERVED
                and str(word).lower() in RESERVED and len(str(word)) > 1
                and ("_AND" in f.expected or "RPAR" in f.expected)):
            return _diag("E0001", f"`{word}` is not a keyword", _tok_span(word),
                         "keywords are lowercase", f"write `{str(word).lower()}`")
    if tok.type in _OPERAND_START and ("_AND" in f.expected or "RPAR" in f.expected):
        return _diag("E0001", f"unexpected `{tok}` after a complete formula",
                     _tok_span(tok), "expected an operator before this",
                     "an operator such as `and` may be missing; a new declaration starts "
                     "with `spec`, `let`, `const`, `signal` or `schema`")
    return None


def _generic(f: _Failure) -> Diagnostic:
    what = "end of file" if f.tok is None else _show(f.tok)
    return _diag("E0001", f"unexpected {what}", f.span(),
                 f"expected {_describe(f.expected)}", "see docs/language.md for the grammar")
