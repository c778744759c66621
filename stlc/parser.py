"""Parse `.stl` text into a `stlc.ast.SpecFile`.

What goes in: source text (or bytes) and the name to report it under.
What comes out: a `SpecFile` whose nodes all carry spans, or a `StlError` holding one
diagnostic for the first syntax error; never a Lark exception or a Python traceback.

The pass in three steps, each in its own module: `stlc.source` turns bytes into the text every
position indexes (UTF-8, the size cap, line endings), the LALR parser of `stlc.syntax` builds
the parse tree, and `_Builder` here turns it into the AST. A failure goes to
`stlc.syntax_errors.explain_syntax_error`, the table of the classic mistakes (`&&`, `==`,
`G[0,5)`, a missing operand, an unbalanced parenthesis, ...).

LALR builds the parse tree without recursion and `Transformer_NonRecursive` turns it into the
AST, so hostile nesting cannot overflow the stack here; a depth limit (`MAX_DEPTH`) keeps the
later recursive passes safe.
"""

from __future__ import annotations

import math
import re
from functools import cache
from typing import Any, Literal, TypeVar, cast

from lark import Lark, Token, Transformer_NonRecursive, v_args
from lark.exceptions import UnexpectedInput, VisitError

from stlc import ast
from stlc.ast import Span
from stlc.diagnostics import Diagnostic, Fix, Source, StlError
from stlc.operators import by_rule
from stlc.source import MAX_SOURCE_BYTES as MAX_SOURCE_BYTES
from stlc.source import Text, source_text, span_at
from stlc.syntax import MAX_DEPTH, grammar_text, token_span, tokens
from stlc.syntax import RESERVED as RESERVED
from stlc.syntax import comments as comments
from stlc.syntax import lark_parser as _lark
from stlc.syntax_errors import explain_syntax_error

# `X as X` above: kept importable from here, their old home, for benchmarks/parse_worst_case.py
# (MAX_SOURCE_BYTES), tests/test_fmt.py (RESERVED, comments) and grammar/stl.lark's comment
# (RESERVED); new code imports them from `stlc.source` and `stlc.syntax`.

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
    def __init__(self, span: Span, operands: tuple[Span, ...], ops: tuple[str, ...]):
        super().__init__(span)
        self.operands = operands
        """The compared operands' spans (`a`, `b`, `c` in `a < b < c`), and `ops` the
        comparisons between them."""
        self.ops = ops

    def diagnostic(self, text: str, path: str) -> Diagnostic:
        return Diagnostic(
            "E0006", "comparisons cannot be chained", self.span,
            label="a second comparison", path=path,
            help="write `a < b < c` as `a < b and b < c`", fixes=self.fixes(text),
        )

    def fixes(self, text: str) -> tuple[Fix, ...]:
        """`a < b < c` written `a < b and b < c`, in parentheses unless the chain already
        stands alone (inside its own parentheses, or as a whole definition)."""
        if not all(s.line for s in self.operands):
            return ()
        words = [text[s.start:s.end] for s in self.operands]
        if any("\n" in w for w in words):
            return ()
        pairs = " and ".join(f"{a} {op} {b}"
                             for a, op, b in zip(words, self.ops, words[1:], strict=False))
        start, end = self.operands[0].start, self.operands[-1].end
        before = text[:start].rstrip()
        after = re.sub(r"#[^\n]*", "", text[end:]).lstrip(" \t")
        alone = (before.endswith("(") and after.startswith(")")) or (
            before.endswith("=") and (not after or after.startswith("\n")))
        return (Fix(span_at(text, start, end - start), pairs if alone else f"({pairs})"),)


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
            fixes=_unit_fixes(text, self.span),
        )


_BOUND = re.compile(r"\s*(-?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)(s?)\s*")


def _unit_fixes(text: str, span: Span) -> tuple[Fix, ...]:
    """For `[1s, 2]` (an interval or a parameter's range): the `s` the bound in steps is
    missing, then the `s` of the bound in seconds removed (the two ways the help gives)."""
    written = text[span.start:span.end]
    at = written.rfind("[")
    if at < 0 or not written.endswith("]") or written.count(",", at) != 1:
        return ()
    comma = written.index(",", at)
    fixes: dict[bool, Fix] = {}
    for start, end in ((at + 1, comma), (comma + 1, len(written) - 1)):
        m = _BOUND.fullmatch(written, start, end)
        if m is None:
            return ()
        number_end = span.start + m.end(1)
        if m[2]:
            fixes[False] = Fix(span_at(text, number_end, 1), "")
        elif float(m[1]) != 0.0:
            fixes[True] = Fix(span_at(text, number_end, 0), "s")
    return tuple(fixes[k] for k in (True, False) if k in fixes and True in fixes)


def _first_token(text: str, span: Span) -> Span:
    """The first token inside `span` (skipping spaces, comments and parentheses)."""
    if not span.line:
        return span
    for tok in tokens(text[span.start:max(span.end, span.start + 1)]):
        if tok.type not in ("LPAR", "RPAR"):
            return span_at(text, span.start + cast(int, tok.start_pos), len(tok))
    return span_at(text, span.start)


def _meta_span(meta: Any) -> Span:
    if getattr(meta, "empty", True):
        return ast.NO_SPAN
    return Span(meta.start_pos, meta.end_pos, meta.line, meta.column, meta.end_line,
                meta.end_column)


def _number(tok: Token, text: str | None = None) -> float:
    value = float(text if text is not None else str(tok))
    if math.isinf(value):
        raise _HugeNumber(token_span(tok), str(tok))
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
                              token_span(name))

    def const_decl(self, meta: Any, name: Token, value: ast.Node) -> ast.ConstDecl:
        return ast.ConstDecl(str(name), value, _meta_span(meta), token_span(name))

    def let_decl(self, meta: Any, name: Token, value: ast.Node) -> ast.LetDecl:
        return ast.LetDecl(str(name), value, _meta_span(meta), token_span(name))

    def spec_decl(self, meta: Any, name: Token, formula: ast.Node) -> ast.SpecDecl:
        return ast.SpecDecl(str(name), formula, _meta_span(meta), token_span(name))

    def param_decl(self, meta: Any, name: Token, lo: tuple[ast.Num | float, bool],
                   hi: tuple[ast.Num | float, bool]) -> ast.ParamDecl:
        # a bound in seconds comes as the interval's callbacks give it, a float
        low, high = (b if isinstance(b, ast.Num) else ast.Num(b) for b, _ in (lo, hi))
        # as in an interval, `0` may go unit-less beside a bound in seconds
        seconds = lo[1] or hi[1]
        if seconds and any(not s and b.value != 0.0 for b, s in ((low, lo[1]), (high, hi[1]))):
            raise _MixedUnits(_meta_span(meta))
        return ast.ParamDecl(str(name), low, high, seconds, _meta_span(meta), token_span(name))

    def number_bound(self, meta: Any, tok: Token, unit: Token | None = None
                     ) -> tuple[ast.Num, bool]:
        u = cast(ast.Unit, str(unit)) if unit is not None else None
        return ast.Num(_number(tok), u, _meta_span(meta)), False

    def negative_number_bound(self, meta: Any, tok: Token, unit: Token | None = None
                              ) -> tuple[ast.Num, bool]:
        u = cast(ast.Unit, str(unit)) if unit is not None else None
        return ast.Num(-_number(tok), u, _meta_span(meta)), False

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

    # temporal -------------------------------------------------------------------------------
    # One alias per operator (`op.rule`), none of them a method here: Lark hands each to
    # `__default__`, which finds the row and builds the operator's generic node.
    def __default__(self, data: str, children: list[Any], meta: Any) -> Any:
        op = by_rule(data)
        if op is None or op.family != "temporal":
            raise AssertionError(f"the grammar's rule `{data}` has no callback")
        args = tuple(children)
        interval = args[-2] if len(args) == op.arity + 1 else None
        span = _meta_span(meta)
        if op.arity == 1:
            return self._node(ast.Temporal(op, interval, args[-1], span), args[-1])
        left, right = args[0], args[-1]
        return self._node(ast.BinaryTemporal(op, interval, left, right, span), left, right)

    def interval(self, meta: Any, lo: tuple[float, bool] | ast.Name,
                 hi: tuple[float, bool] | ast.Name) -> ast.Interval:
        if isinstance(lo, ast.Name) or isinstance(hi, ast.Name):
            return self._parametric_interval(meta, lo, hi)
        # `inf` and `0` mean the same in steps and seconds, so they may go unit-less beside a
        # seconds bound; any other mix (`[1, 2s]`) is ambiguous and refused.
        seconds = lo[1] or hi[1]
        if seconds and any(not b[1] and b[0] not in (0.0, math.inf) for b in (lo, hi)):
            raise _MixedUnits(_meta_span(meta))
        return ast.Interval(lo[0], hi[0], seconds, _meta_span(meta))

    def _parametric_interval(self, meta: Any, lo: tuple[float, bool] | ast.Name,
                             hi: tuple[float, bool] | ast.Name) -> ast.Interval:
        """`[0, tau]`: a bound named by a time parameter (its unit is the parameter's, so
        the other bound's is free); the named bound's number is a placeholder, 0."""
        lo_value, lo_seconds = (0.0, False) if isinstance(lo, ast.Name) else lo
        hi_value, hi_seconds = (0.0, False) if isinstance(hi, ast.Name) else hi
        return ast.Interval(lo_value, hi_value, lo_seconds or hi_seconds, _meta_span(meta),
                            lo.id if isinstance(lo, ast.Name) else None,
                            hi.id if isinstance(hi, ast.Name) else None)

    def name_bound(self, meta: Any, tok: Token) -> ast.Name:
        return ast.Name(str(tok), token_span(tok))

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
        raise _Chained(token_span(args[3]), tuple(a.span for a in args[::2]),
                       tuple(str(op) for op in args[1::2]))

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
        return self._node(ast.Name(str(tok), token_span(tok)))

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


_NAME_BOUND = "      | NAME                            -> name_bound\n"


@cache
def _without_params() -> Lark:
    """The grammar without bounds named by a parameter (`[0, tau]`): what parses a file that
    declares no `param`, so that its every syntax error is what it was before parameters
    (`eventually[0, horizon]` is E0005 where the parser meets the name)."""
    text = grammar_text()
    if _NAME_BOUND not in text:
        raise AssertionError("grammar/stl.lark has no `name_bound` alternative")
    return Lark(text.replace(_NAME_BOUND, ""), parser="lalr", lexer="basic",
                start=["start", "formula"], propagate_positions=True, maybe_placeholders=False)


def _parser_for(text: str, params: bool | None = None) -> Lark:
    """The parser with parameter bounds when `text` declares a parameter, else the one
    without (a `param` token, not the word in a comment); `params` decides when given."""
    if params is None:
        params = "param" in text and any(tok.type == "_PARAM" for tok in tokens(text))
    return _lark() if params else _without_params()


def _run(text: str, path: str, start: Literal["start", "formula"],
         params: bool | None = None) -> Any:
    source = Source(path, text)
    try:
        tree = _parser_for(text, params).parse(text, start=start)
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

    Examples:
        >>> import stlc
        >>> file = stlc.parse("signal x: float\\nspec s = always (x > 0)", "a.stl")
        >>> file.decls[1].name
        's'
    """
    return cast(ast.SpecFile, _run(source_text(text, path), path, "start"))


def parse_source(text: str, path: str, *, params: bool) -> ast.SpecFile:
    """`parse` of text already read as `stlc.source` reads it, with the grammar of a file
    that does (`params=True`) or does not declare a `param`: how the language server parses
    a document one piece at a time (`stlc.reparse`), each with the whole file's grammar."""
    return cast(ast.SpecFile, _run(text, path, "start", params))


def parse_formula(text: Text, path: str = "<input>") -> ast.Node:
    """Parse a single formula or expression, e.g. `always (x < 1)`.

    Examples:
        >>> import stlc
        >>> formula = stlc.parse_formula("always (x < 1)")
        >>> formula.op, formula.operand
        (Operator('always'), Compare(op='<', left=Name(id='x'), right=Num(value=1.0, unit=None)))
    """
    return cast(ast.Node, _run(source_text(text, path), path, "formula"))
