"""Parse `.stl` text into a `stlc.ast.SpecFile`.

What goes in: source text (or bytes) and the name to report it under.
What comes out: a `SpecFile` whose nodes all carry spans, or a `StlError` holding
diagnostics; never a Lark exception or a Python traceback.

The tree is built by the LALR parser's own reduce callbacks (`transformer=`), so building it
does not recurse; a depth limit keeps the later recursive passes safe on hostile input.
"""

from __future__ import annotations

import math
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar, cast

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
from stlc.diagnostics import Diagnostic, Source, StlError

MAX_SOURCE_BYTES = 1 << 20
"""Largest `.stl` file accepted (1 MiB): specs are small, and this bounds parse time."""

MAX_DEPTH = 200
"""Deepest nesting of a formula or expression accepted."""

RESERVED = frozenset({
    "schema", "signal", "const", "let", "spec", "true", "false", "inf",
    "implies", "iff", "or", "and", "not", "until", "release", "since",
    "always", "eventually", "historically", "once", "next",
    "U", "R", "S", "G", "F", "H", "O", "X", "abs", "min", "max", "deg", "rad",
})
"""Words that cannot name a signal, const, let or spec."""


@cache
def _lark() -> Lark:
    text = grammar_text()
    return Lark(
        text, parser="lalr", lexer="contextual", propagate_positions=True,
        maybe_placeholders=False,
    )


def grammar_text() -> str:
    """The grammar: `stlc.grammar/stl.lark` when installed, `grammar/stl.lark` in a checkout."""
    try:
        return (resources.files("stlc.grammar") / "stl.lark").read_text(encoding="utf-8")
    except (ModuleNotFoundError, FileNotFoundError):  # pragma: no cover - odd installs only
        path = Path(__file__).resolve().parent.parent / "grammar" / "stl.lark"
        return path.read_text(encoding="utf-8")


N = TypeVar("N")


class _TooDeep(Exception):
    def __init__(self, span: Span):
        self.span = span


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


@v_args(meta=True, inline=True)
class _Builder(Transformer_NonRecursive[Token, Any]):
    """Reduce callbacks: each grammar alias becomes one AST node."""

    def __init__(self) -> None:
        super().__init__()
        self.depth: dict[int, int] = {}

    def _node(self, node: N, *kids: Any) -> N:
        depth = 1 + max((self.depth.get(id(k), 0) for k in kids), default=0)
        if depth > MAX_DEPTH:
            raise _TooDeep(cast(Any, node).span)
        self.depth[id(node)] = depth
        return node

    # declarations ---------------------------------------------------------------------------
    def start(self, meta: Any, *decls: ast.Decl) -> ast.SpecFile:
        self.depth.clear()
        return ast.SpecFile(tuple(decls), _meta_span(meta))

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
        # An `inf` bound carries no unit; the interval is in seconds if any bound is.
        seconds = lo[1] or hi[1]
        return ast.Interval(lo[0], hi[0], seconds, _meta_span(meta))

    def steps_bound(self, meta: Any, tok: Token) -> tuple[float, bool]:
        return _number(tok), False

    def seconds_bound(self, meta: Any, tok: Token) -> tuple[float, bool]:
        return _number(tok[:-1]), True

    def negative_bound(self, meta: Any, tok: Token) -> tuple[float, bool]:
        return -_number(tok), False

    def negative_seconds_bound(self, meta: Any, tok: Token) -> tuple[float, bool]:
        return -_number(tok[:-1]), True

    def inf_bound(self, meta: Any) -> tuple[float, bool]:
        return math.inf, False

    # comparisons and arithmetic -------------------------------------------------------------
    def compare(self, meta: Any, a: ast.Node, op: Token, b: ast.Node) -> ast.Node:
        return self._node(ast.Compare(cast(ast.CmpOp, str(op)), a, b, _meta_span(meta)), a, b)

    def chained_compare(self, meta: Any, *args: Any) -> ast.Node:
        raise _Chained(_meta_span(meta), [str(a) for a in args[1::2]])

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
        if isinstance(a, ast.Num) and a.value >= 0 and not str(a.value).startswith("-"):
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


class _Chained(Exception):
    def __init__(self, span: Span, ops: list[str]):
        self.span = span
        self.ops = ops


def _number(text: str) -> float:
    return float(text)


# --------------------------------------------------------------------------------------------
# Entry points
# --------------------------------------------------------------------------------------------


def decode(data: bytes, path: str) -> str:
    """Decode a source file's bytes, or raise a located diagnostic."""
    if len(data) > MAX_SOURCE_BYTES:
        raise StlError([Diagnostic(
            "E0009", f"file is too large ({len(data):,} bytes)", path=path,
            help=f"a spec file may be at most {MAX_SOURCE_BYTES:,} bytes",
        )])
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        good = data[: exc.start].decode("utf-8")
        line = good.count("\n") + 1
        column = len(good) - (good.rfind("\n") + 1) + 1
        span = Span(len(good), len(good) + 1, line, column, line, column + 1)
        raise StlError([Diagnostic(
            "E0008", f"file is not valid UTF-8 (byte 0x{data[exc.start]:02x} at offset "
            f"{exc.start})", span, label="not UTF-8", path=path,
            help="save the file as UTF-8",
        )], [Source(path, good)]) from None


def parse(text: str | bytes, path: str = "<input>") -> ast.SpecFile:
    """Parse a whole `.stl` file. Raises `StlError` with diagnostics on bad input."""
    if isinstance(text, bytes):
        text = decode(text, path)
    elif len(text.encode("utf-8", "surrogatepass")) > MAX_SOURCE_BYTES:
        raise StlError([Diagnostic(
            "E0009", "file is too large", path=path,
            help=f"a spec file may be at most {MAX_SOURCE_BYTES:,} bytes",
        )])
    source = Source(path, text)
    try:
        tree = _lark().parse(text)
    except UnexpectedInput as exc:
        raise StlError([_syntax_error(exc, text).at(path)], [source]) from None
    try:
        try:
            built = _Builder().transform(tree)
        except VisitError as exc:
            raise exc.orig_exc from None
    except _TooDeep as exc:
        raise StlError([Diagnostic(
            "E0007", "expression is nested too deeply", exc.span, label="here", path=path,
            help=f"at most {MAX_DEPTH} levels of nesting are supported; name parts with `let`",
        )], [source]) from None
    except _Chained as exc:
        raise StlError([Diagnostic(
            "E0006", "comparisons cannot be chained", exc.span, label="chained comparison",
            path=path, help="write `a < b < c` as `a < b and b < c`",
        )], [source]) from None
    return cast(ast.SpecFile, built)


def parse_formula(text: str, path: str = "<input>") -> ast.Node:
    """Parse a single formula, e.g. `always (x < 1)`."""
    file = parse(f"spec _ = {text}", path)
    spec = file.decls[0]
    assert isinstance(spec, ast.SpecDecl)
    return spec.formula


# --------------------------------------------------------------------------------------------
# Syntax errors: the classic mistakes get their own words
# --------------------------------------------------------------------------------------------

_TERMINAL_WORDS = {
    "NAME": "a name", "NUMBER": "a number", "SECONDS": "a time in seconds", "CMP": "a comparison",
    "LPAR": "`(`", "RPAR": "`)`", "LSQB": "`[`", "RSQB": "`]`", "COMMA": "`,`", "COLON": "`:`",
    "EQUAL": "`=`", "PLUS": "`+`", "MINUS": "`-`", "STAR": "`*`", "SLASH": "`/`",
    "FUNC": "`abs`, `min` or `max`", "UNIT": "a unit", "$END": "end of file",
    "_AND": "`and`", "_OR": "`or`", "_NOT": "`not`", "_IMPLIES": "`implies`", "_IFF": "`iff`",
    "_UNTIL": "`until`", "_RELEASE": "`release`", "_SINCE": "`since`", "_ALWAYS": "`always`",
    "_EVENTUALLY": "`eventually`", "_HISTORICALLY": "`historically`", "_ONCE": "`once`",
    "_NEXT": "`next`", "_TRUE": "`true`", "_FALSE": "`false`", "_INF": "`inf`",
    "_SCHEMA": "`schema`", "_SIGNAL": "`signal`", "_CONST": "`const`", "_LET": "`let`",
    "_SPEC": "`spec`",
}


def _describe_expected(expected: set[str]) -> str:
    words = sorted({_TERMINAL_WORDS.get(t, t.lower()) for t in expected})
    if len(words) > 6:
        return "a formula, an expression or a declaration"
    return ", ".join(words[:-1]) + (" or " if len(words) > 1 else "") + words[-1]


def _point(text: str, pos: int, length: int = 1) -> Span:
    pos = max(0, min(pos, len(text)))
    line = text.count("\n", 0, pos) + 1
    column = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return Span(pos, pos + length, line, column, line, column + length)


def _syntax_error(exc: UnexpectedInput, text: str) -> Diagnostic:
    if isinstance(exc, UnexpectedCharacters):
        pos = cast(int, exc.pos_in_stream)
        ch = text[pos]
        nxt = text[pos + 1 : pos + 2]
        span = _point(text, pos)
        if ch == "=" and nxt == "=":
            return Diagnostic("E0002", "`==` is not an STL comparison", _point(text, pos, 2),
                              label="not allowed here",
                              help="compare with `<=`, `>=`, `<` or `>`; equality of real "
                                   "signals is written `abs(a - b) <= eps`")
        if ch == "=":
            return Diagnostic("E0002", "`=` is not a comparison", span, label="not allowed here",
                              help="compare with `<=`, `>=`, `<` or `>`")
        if ch == "!" and nxt == "=":
            return Diagnostic("E0002", "`!=` is not an STL comparison", _point(text, pos, 2),
                              label="not allowed here",
                              help="write `not (abs(a - b) <= eps)` or compare with `<`/`>`")
        return Diagnostic("E0001", f"unexpected character `{ch}`", span,
                          label="not part of the language",
                          help="see docs/language.md for the symbols STL specs may use")
    if isinstance(exc, UnexpectedEOF | UnexpectedToken):
        tok = getattr(exc, "token", None)
        expected = set(getattr(exc, "expected", set()) or getattr(exc, "accepts", set()) or ())
        if tok is None or tok.type == "$END":
            span = _point(text, len(text.rstrip()), 1)
            if "RPAR" in expected:
                return Diagnostic("E0003", "unclosed parenthesis", span, label="expected `)`",
                                  help="every `(` needs a matching `)`")
            return Diagnostic("E0004", "unexpected end of file", span,
                              label=f"expected {_describe_expected(expected)}",
                              help="a formula or declaration is incomplete here")
        span = _tok_span(tok)
        value = str(tok)
        prev = text[: span.start].rstrip()
        if value == "&" and prev.endswith("&"):
            return Diagnostic("E0002", "`&&` is not an STL operator",
                              _point(text, span.start - 1, 2),
                              label="use `and` or `&`", help="write `a and b` or `a & b`")
        if value == "|" and prev.endswith("|"):
            return Diagnostic("E0002", "`||` is not an STL operator",
                              _point(text, span.start - 1, 2),
                              label="use `or` or `|`", help="write `a or b` or `a | b`")
        if value == "=" and "EQUAL" not in expected:
            if text[span.end : span.end + 1] == "=":
                return Diagnostic("E0002", "`==` is not an STL comparison",
                                  _point(text, span.start, 2), label="not allowed here",
                                  help="compare with `<=`, `>=`, `<` or `>`; equality of real "
                                       "signals is written `abs(a - b) <= eps`")
            return Diagnostic("E0002", "`=` is not a comparison", span, label="not allowed here",
                              help="compare with `<=`, `>=`, `<` or `>`")
        if value == ")" and "RSQB" in expected:
            return Diagnostic("E0005", "an interval must end with `]`", span,
                              label="expected `]`",
                              help="intervals are closed on both ends: write `[0, 5]`")
        if value == ")" and "RPAR" not in expected:
            return Diagnostic("E0003", "unmatched `)`", span, label="no `(` to close",
                              help="remove it, or add the `(` it closes")
        if tok.type == "NAME" and value in ("in", "=>", "eq"):
            pass
        missing_operand = expected & {"NAME", "NUMBER", "LPAR"}
        if missing_operand and tok.type not in ("NAME", "NUMBER", "LPAR", "FUNC"):
            return Diagnostic("E0004", f"expected an operand before `{value}`", span,
                              label="operand missing",
                              help="an operator is missing its argument here")
        return Diagnostic("E0001", f"unexpected `{value}`", span,
                          label=f"expected {_describe_expected(expected)}",
                          help="see docs/language.md for the grammar")
    return Diagnostic("E0001", "syntax error", _point(text, getattr(exc, "pos_in_stream", 0) or 0))
