"""Golden parses and syntax diagnostics of `stlc.parser`.

Trees are pinned as S-expressions (`sx`), so each case reads as data: the text on the left,
the tree it must parse to on the right. Diagnostics are pinned by code, position and the
words a user reads; none may contain a raw terminal name.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from temporal_nodes import (
    has_op,
)

from stlc import ast, operators
from stlc.checker import check
from stlc.diagnostics import StlError, render_text
from stlc.fmt import format_source
from stlc.parser import parse, parse_formula
from stlc.schema import shipped_specs_dir
from stlc.source import MAX_SOURCE_BYTES
from stlc.syntax import MAX_DEPTH, RESERVED, comments, grammar_text


def _num(v: float) -> str:
    return str(int(v)) if v.is_integer() and abs(v) < 1e16 else repr(v)


def _iv(i: ast.Interval | None) -> str:
    if i is None:
        return ""
    s = "s" if i.seconds else ""
    hi = "inf" if math.isinf(i.hi) else _num(i.hi) + s
    return f"[{_num(i.lo)}{s},{hi}]"


def sx(n: ast.Node) -> str:
    """A node as an S-expression: `(and a (or b c))`."""
    match n:
        case ast.Num(value=v, unit=u):
            return _num(v) + (u or "")
        case ast.Name(id=i):
            return i
        case ast.BoolConst(value=v):
            return "true" if v else "false"
        case ast.Neg(operand=o):
            return f"(neg {sx(o)})"
        case ast.BinOp(op=op, left=a, right=b) | ast.Compare(op=op, left=a, right=b):
            return f"({op} {sx(a)} {sx(b)})"
        case ast.Call(func=fn, args=args):
            return f"({fn} {' '.join(sx(a) for a in args)})"
        case ast.Not(operand=o):
            return f"(not {sx(o)})"
        case ast.Temporal(op=operators.NEXT, operand=o):
            return f"(next {sx(o)})"
        case ast.And(left=a, right=b):
            return f"(and {sx(a)} {sx(b)})"
        case ast.Or(left=a, right=b):
            return f"(or {sx(a)} {sx(b)})"
        case ast.Implies(left=a, right=b):
            return f"(implies {sx(a)} {sx(b)})"
        case ast.Iff(left=a, right=b):
            return f"(iff {sx(a)} {sx(b)})"
        case ast.Temporal(op=op, interval=i, operand=o):
            return f"({op.keyword}{_iv(i)} {sx(o)})"
        case ast.BinaryTemporal(op=op, interval=i, left=a, right=b):
            return f"({op.keyword}{_iv(i)} {sx(a)} {sx(b)})"
    raise AssertionError(n)


GOLDEN = [
    # boolean precedence: and > or > implies/iff
    ("a & b | c", "(or (and a b) c)"),
    ("a | b & c", "(or a (and b c))"),
    ("a and b or c and d", "(or (and a b) (and c d))"),
    ("a -> b -> c", "(implies a (implies b c))"),
    ("a <-> b <-> c", "(iff a (iff b c))"),
    ("a -> b <-> c", "(implies a (iff b c))"),
    ("a | b -> c | d", "(implies (or a b) (or c d))"),
    ("a & b & c", "(and (and a b) c)"),
    ("a | b | c", "(or (or a b) c)"),
    # unary binds tighter than and
    ("!a & b", "(and (not a) b)"),
    ("not a or b", "(or (not a) b)"),
    ("!!a", "(not (not a))"),
    ("not x > 1", "(not (> x 1))"),
    ("G a & b", "(and (always a) b)"),
    ("G F x > 0", "(always (eventually (> x 0)))"),
    ("F G x > 0 | y", "(or (eventually (always (> x 0))) y)"),
    ("X X a", "(next (next a))"),
    ("H[0, 3] O a", "(historically[0,3] (once a))"),
    # binary temporal: between and and unary, right-associative
    ("!a U b", "(until (not a) b)"),
    ("a U b U c", "(until a (until b c))"),
    ("a R b S c", "(release a (since b c))"),
    ("a & b U c", "(and a (until b c))"),
    ("a U b & c", "(and (until a b) c)"),
    ("a U b | c", "(or (until a b) c)"),
    ("G a U F b", "(until (always a) (eventually b))"),
    ("a U[0, 5] b", "(until[0,5] a b)"),
    ("a until[2, inf] b", "(until[2,inf] a b)"),
    ("(x > 0) until[2, inf] (theta <= 0.5)", "(until[2,inf] (> x 0) (<= theta 0.5))"),
    # comparisons and arithmetic
    ("x > 0", "(> x 0)"),
    ("x + 1 >= 2 * y", "(>= (+ x 1) (* 2 y))"),
    ("-x*2 < 1", "(< (* (neg x) 2) 1)"),
    ("x - -1", "(- x -1)"),
    ("x - - y", "(- x (neg y))"),
    ("- -1", "(neg -1)"),
    ("-(1)", "-1"),
    ("a - b - c", "(- (- a b) c)"),
    ("a / b * c", "(* (/ a b) c)"),
    ("a + b * c", "(+ a (* b c))"),
    ("(a + b) * c", "(* (+ a b) c)"),
    ("abs(x - 1) < 0.1", "(< (abs (- x 1)) 0.1)"),
    ("min(x, y, 3) > max(y)", "(> (min x y 3) (max y))"),
    ("abs(theta) < 12 deg", "(< (abs theta) 12deg)"),
    ("x < -12 deg", "(< x -12deg)"),
    ("x < 0.5 rad", "(< x 0.5rad)"),
    ("x < 12deg", "(< x 12deg)"),
    # numbers
    ("x > 1e-3", "(> x 0.001)"),
    ("x > .5", "(> x 0.5)"),
    ("x > 5.", "(> x 5)"),
    ("x > 2.5E+2", "(> x 250)"),
    ("x > 0.1", "(> x 0.1)"),
    ("true", "true"),
    ("false | true", "(or false true)"),
    # intervals
    ("G[0s, 2.5s] x", "(always[0s,2.5s] x)"),
    ("G[0, 2.5s] x", "(always[0s,2.5s] x)"),
    ("F[2, inf] x", "(eventually[2,inf] x)"),
    ("F[1s, inf] x", "(eventually[1s,inf] x)"),
    ("F [ 0 , 5 ] x", "(eventually[0,5] x)"),
    ("F[5, 2] x", "(eventually[5,2] x)"),
    ("F[-1, 3] x", "(eventually[-1,3] x)"),
    ("F[0.5, 1e1] x", "(eventually[0.5,10] x)"),
    ("eventually[0, 50] (x > 0.4)", "(eventually[0,50] (> x 0.4))"),
    # names that start like keywords are names
    ("Gx & Fy & U_1 & and_ & always2 & Xs & inflow & degx", None),
    ("spec_ & signals & orx", "(and (and spec_ signals) orx)"),
    # layout
    ("a\n  and # a comment\n  b", "(and a b)"),
    ("(\n(\nx\n)\n)", "x"),
]


@pytest.mark.parametrize(("text", "tree"), GOLDEN, ids=[g[0] for g in GOLDEN])
def test_golden_parse(text: str, tree: str | None) -> None:
    node = parse_formula(text)
    if tree is not None:
        assert sx(node) == tree


SPELLINGS = [
    ("not a", "!a"), ("a and b", "a & b"), ("a or b", "a | b"), ("a implies b", "a -> b"),
    ("a iff b", "a <-> b"), ("always a", "G a"), ("eventually a", "F a"),
    ("historically a", "H a"), ("once a", "O a"), ("next a", "X a"), ("a until b", "a U b"),
    ("a release b", "a R b"), ("a since b", "a S b"),
    ("always[0, 5] a", "G[0,5] a"), ("a until[1, 2] b", "a U[1,2] b"),
    ("historically[0, 3] a since[0, 2] b", "H[0,3] a S[0,2] b"),
]


@pytest.mark.parametrize(("word", "symbol"), SPELLINGS)
def test_keyword_and_symbol_spellings_parse_alike(word: str, symbol: str) -> None:
    assert parse_formula(word) == parse_formula(symbol)


ISSUE_EXAMPLE = """\
# comments to end of line
signal x: float            # standalone files declare their own signals
signal theta: float
const limit = 0.1
let upright = abs(theta) < 12 deg     # units: deg/rad at least; numbers may be negative/scientific
spec balance = always (abs(x) < limit and upright)
spec reach   = eventually[0, 50] (x > 0.4)
spec follow  = G (F[0,5] (x >= 0)) & !(theta > 1 -> x < -1)
spec wait    = (x > 0) until[2, inf] (theta <= 0.5)
"""

SYMBOLS = {"always ": "G ", "eventually": "F", " and ": " & ", "until": "U"}


def test_issue_example_parses_in_both_spellings() -> None:
    f = parse(ISSUE_EXAMPLE)
    kinds = [type(d).__name__ for d in f.decls]
    assert kinds == ["SignalDecl", "SignalDecl", "ConstDecl", "LetDecl"] + ["SpecDecl"] * 4
    specs = {s.name: sx(s.formula) for s in f.specs}
    assert specs == {
        "balance": "(always (and (< (abs x) limit) upright))",
        "reach": "(eventually[0,50] (> x 0.4))",
        "follow": "(and (always (eventually[0,5] (>= x 0))) (not (implies (> theta 1) (< x -1))))",
        "wait": "(until[2,inf] (> x 0) (<= theta 0.5))",
    }
    symbolic = ISSUE_EXAMPLE
    for word, symbol in SYMBOLS.items():
        symbolic = symbolic.replace(word, symbol)
    assert symbolic != ISSUE_EXAMPLE
    assert parse(symbolic) == f


def test_declarations_and_spans() -> None:
    text = "schema cartpole\nsignal ok: bool\nconst c = -2\nlet l = x > c\nspec s = l\n"
    f = parse(text, "f.stl")
    assert f.decls == (
        ast.SchemaRef("cartpole"), ast.SignalDecl("ok", "bool"),
        ast.ConstDecl("c", ast.Num(-2.0)),
        ast.LetDecl("l", ast.Compare(">", ast.Name("x"), ast.Name("c"))),
        ast.SpecDecl("s", ast.Name("l")),
    )
    let = f.decls[3]
    assert isinstance(let, ast.LetDecl)
    assert (let.span.line, let.span.column, let.span.end_column) == (4, 1, 14)
    assert (let.name_span.column, let.name_span.end_column) == (5, 6)
    cmp = let.value
    assert text[cmp.span.start:cmp.span.end] == "x > c"


def test_spans_cover_exactly_what_was_typed() -> None:
    text = "spec s = always[0, 5] (abs(x) < 1 and -y > 2)"
    always = parse(text).specs[0].formula
    assert has_op(always, operators.ALWAYS) and always.interval is not None
    assert text[always.span.start:always.span.end] == text[9:]
    assert text[always.interval.span.start:always.interval.span.end] == "[0, 5]"
    conj = always.operand
    assert isinstance(conj, ast.And)
    assert text[conj.span.start:conj.span.end] == "abs(x) < 1 and -y > 2"
    assert isinstance(conj.right, ast.Compare)
    neg = conj.right.left
    assert isinstance(neg, ast.Neg) and text[neg.span.start:neg.span.end] == "-y"


def test_multiline_formulas_and_comments() -> None:
    text = "# head\nspec s =   # why\n  always (x > 0\n    and y < 1)  # tail\n# end\n"
    f = parse(text)
    assert sx(f.specs[0].formula) == "(always (and (> x 0) (< y 1)))"
    assert [c.text for c in comments(text)] == ["# head", "# why", "# tail", "# end"]
    assert [c.span.line for c in comments(text)] == [1, 2, 4, 5]


def test_comments_of_text_that_does_not_lex() -> None:
    assert [c.text for c in comments("# one\nspec a = $ # two\n# three")] == ["# one"]


def test_empty_and_comment_only_files_parse() -> None:
    assert parse("") == ast.SpecFile(())
    assert parse("  \n# nothing here\n\n") == ast.SpecFile(())
    assert parse(b"") == ast.SpecFile(())


def test_bom_and_crlf_are_accepted() -> None:
    assert parse(b"\xef\xbb\xbfspec a = x\r\n  and y\r\n") == parse("spec a = x and y")


# --------------------------------------------------------------------------------------------
# Reserved words
# --------------------------------------------------------------------------------------------


def test_grammar_name_regex_refuses_exactly_the_reserved_words() -> None:
    match = re.search(r"^NAME: /\(\?!\(([^)]*)\)", grammar_text(), re.MULTILINE)
    assert match is not None
    assert frozenset(match.group(1).split("|")) == RESERVED


@pytest.mark.parametrize("word", sorted(RESERVED))
def test_reserved_word_as_a_name_is_e0010(word: str) -> None:
    with pytest.raises(StlError) as info:
        parse(f"signal {word}: float", "f.stl")
    (d,) = info.value.diagnostics
    assert (d.code, d.message, d.span.column, d.span.end_column) == (
        "E0010", f"`{word}` is a reserved word", 8, 8 + len(word))
    assert "another name" in d.help


# --------------------------------------------------------------------------------------------
# Syntax errors
# --------------------------------------------------------------------------------------------

# (source, code, the text the caret span covers, words in the message)
ERRORS = [
    ("spec a = x && y", "E0002", "&&", "`&&` is not an STL operator"),
    ("spec a = x || y", "E0002", "||", "`||` is not an STL operator"),
    ("spec a = x ** 2 > 1", "E0002", "**", "`**` is not"),
    ("spec a = x = 1", "E0002", "=", "`=` is not a comparison"),
    ("spec a = x == 1", "E0002", "==", "`==` is not an STL comparison"),
    ("spec a == x", "E0002", "==", "`==`"),
    ("spec a = x != 1", "E0002", "!=", "`!=` is not"),
    ("spec a = x > 1 => y", "E0002", "=>", "`=>` is not"),
    ("spec a = x =< 1", "E0002", "=<", "`=<` is not"),
    ("spec a = x ^ 2 > 1", "E0002", "^", "`^` is not"),
    ("spec a = x ∧ y", "E0002", "∧", "`∧` is not"),
    ("spec a = x ≤ 1", "E0002", "≤", "`≤` is not"),
    ("spec a = (x > 1", "E0003", "(", "unclosed `(`"),
    ("spec a = ((x > 1) and y\nspec b = x", "E0003", "(", "unclosed `(`"),
    ("spec a = abs(x", "E0003", "(", "unclosed `(`"),
    ("spec a = x > 1)", "E0003", ")", "unmatched `)`"),
    ("spec a = (x > 1))", "E0003", ")", "unmatched `)`"),
    ("spec a = x > 1 and", "E0004", "and", "`and` is missing its right operand"),
    ("spec a = and x", "E0004", "and", "`and` is missing its left operand"),
    ("spec a = x +", "E0004", "+", "`+` is missing its right operand"),
    ("spec a = x + * 2", "E0004", "*", "expected an operand after `+`"),
    ("spec a = x > 1 and and y", "E0004", "and", "expected an operand after `and`"),
    ("spec a = always", "E0004", "always", "`always` is missing its operand"),
    ("spec a = G[0, 5]", "E0004", "G", "`G` is missing its operand"),
    ("spec a = x U", "E0004", "U", "`U` is missing its right operand"),
    ("spec a = (x >)", "E0004", ">", "`>` is missing its right operand"),
    ("spec a = ()", "E0004", "()", "empty parentheses"),
    ("spec a =", "E0004", "=", "expected a formula after `=`"),
    ("const c =\nspec a = x", "E0004", "=", "expected an expression after `=`"),
    ("spec a = x > 1 and\nspec b = y", "E0004", "and", "missing its right operand"),
    ("spec a = G[0,5) x", "E0005", ")", "an interval must end with `]`"),
    ("spec a = always[0 5] x", "E0005", "5", "expected `,` between"),
    ("spec a = G[0,] x", "E0005", "]", "bound is missing"),
    ("spec a = G[a, 5] x", "E0005", "a", "interval bounds must be numbers"),
    ("spec a = G[0, 5, 6] x", "E0005", ",", "exactly two bounds"),
    ("spec a = G[5] x", "E0005", "]", "needs two bounds"),
    ("spec a = G[0", "E0005", "[", "unclosed interval"),
    ("spec a = G(0, 5] x", "E0005", "(", "square brackets"),
    ("spec a = [0, 5] x", "E0005", "[", "must follow a temporal operator"),
    ("spec a = 1 < x < 2", "E0006", "<", "comparisons cannot be chained"),
    ("signal G: float", "E0010", "G", "`G` is a reserved word"),
    ("spec and = x", "E0010", "and", "`and` is a reserved word"),
    ("let always = x", "E0010", "always", "reserved word"),
    ("balance = G x > 0", "E0011", "balance", "`balance` is missing a declaration keyword"),
    ("spec a = x\nb = y", "E0011", "b", "missing a declaration keyword"),
    ("spec a x > 1", "E0011", "x", "expected `=` after `spec a`"),
    ("const c 1", "E0011", "1", "expected `=` after `const c`"),
    ("signal x float", "E0011", "float", "expected `:` after `signal x`"),
    ("signal x = 1", "E0011", "=", "takes `:` and a type"),
    ("signal x:", "E0011", "", "needs a type"),
    ("spec = x", "E0011", "=", "expected a name after `spec`"),
    ("spec", "E0011", "", "expected a name after `spec`"),
    ("x > 1", "E0011", "x", "expected a declaration"),
    ("let a := x > 1", "E0011", ":=", "not `:=`"),
    ("spec a = x > 1 AND y > 1", "E0001", "AND", "`AND` is not a keyword"),
    ("spec a = Always x > 1", "E0001", "Always", "`Always` is not a keyword"),
    ("spec a = x > 1 y", "E0001", "y", "after a complete formula"),
    ("spec a = sqrt(x)", "E0001", "sqrt", "unknown function `sqrt`"),
    ("spec a = abs x", "E0001", "x", "`abs` must be followed by `(`"),
    ("spec a = x > 12 degrees", "E0001", "degrees", "`degrees` is not a unit"),
    ("spec a = x > inf", "E0001", "inf", "`inf` can only be an interval bound"),
    ("spec a = x > 2s", "E0001", "2s", "allowed only in an interval"),
    ("spec a = deg", "E0001", "deg", "`deg` must follow a number"),
    ("spec a = x > 1e999", "E0001", "1e999", "too large"),
    ("spec a = x > 1;", "E0001", ";", "unexpected `;`"),
    ("spec a = θ > 1", "E0001", "θ", "cannot be part of a name"),
    ("spec a = x > 'a'", "E0001", "'", "no strings"),
    ("spec a = x.y > 1", "E0001", ".", "unexpected `.`"),
    ("spec a = x\x00 > 1", "E0001", "\x00", "U+0000"),
    ("spec a = x $ 1", "E0001", "$", "unexpected character `$`"),
]

RAW_TERMINAL = re.compile(r"\b(RPAR|LPAR|RSQB|LSQB|COMMA|EQUAL|NAME|NUMBER|CMP|FUNC|_[A-Z]+|"
                          r"\$END)\b")


@pytest.mark.parametrize(("text", "code", "covered", "message"), ERRORS,
                         ids=[e[0] for e in ERRORS])
def test_syntax_error(text: str, code: str, covered: str, message: str) -> None:
    with pytest.raises(StlError) as info:
        parse(text, "f.stl")
    (d,) = info.value.diagnostics
    assert d.code == code, d
    assert message in d.message, d.message
    assert text[d.span.start:d.span.end] == covered or (covered == "" and d.span.start ==
                                                         len(text)), d.span
    assert d.path == "f.stl" and d.label and d.help
    rendered = render_text(info.value.diagnostics, info.value.sources)
    assert f"error[{code}]" in rendered and "f.stl:" in rendered
    assert not RAW_TERMINAL.search(rendered), rendered


def test_error_position_on_a_later_line() -> None:
    with pytest.raises(StlError) as info:
        parse("schema acc\n\nspec a =\n   x >\n", "f.stl")
    (d,) = info.value.diagnostics
    assert (d.code, d.span.line, d.span.column) == ("E0004", 4, 6)


def test_parse_formula_reports_positions_in_its_own_text() -> None:
    with pytest.raises(StlError) as info:
        parse_formula("x &&& y")
    (d,) = info.value.diagnostics
    assert (d.code, d.span.column) == ("E0002", 3)


# --------------------------------------------------------------------------------------------
# Hostile input: a diagnostic or a parse, never a traceback
# --------------------------------------------------------------------------------------------


def _error(text: str | bytes) -> StlError:
    with pytest.raises(StlError) as info:
        parse(text, "f.stl")
    render_text(info.value.diagnostics, info.value.sources)
    return info.value


def test_ten_thousand_nested_parentheses_parse() -> None:
    formula = parse("spec a = " + "(" * 10_000 + "x > 0" + ")" * 10_000).specs[0].formula
    assert formula == ast.Compare(">", ast.Name("x"), ast.Num(0.0))


def test_ten_thousand_unclosed_parentheses() -> None:
    (d,) = _error("spec a = " + "(" * 10_000 + "x").diagnostics
    assert (d.code, d.span.column) == ("E0003", 9 + 10_000)


@pytest.mark.parametrize("op", ["not ", "!", "-", "G ", "X "])
def test_ten_thousand_prefix_operators_are_too_deep(op: str) -> None:
    (d,) = _error("spec a = " + op * 10_000 + "x > 0").diagnostics
    assert d.code == "E0007" and str(MAX_DEPTH) in d.help


def test_a_long_chain_is_blamed_at_the_operator_that_goes_too_deep() -> None:
    text = "spec a = " + " and ".join(["x > 0"] * (MAX_DEPTH + 5))
    (d,) = _error(text).diagnostics
    assert d.code == "E0007" and text[d.span.start:d.span.end] == "and"
    # `x > 0` is two levels (a comparison over leaves), so the 199th `and` is level 201.
    assert text[:d.span.start].count(" and ") == MAX_DEPTH - 2


def test_depth_limit_is_exact() -> None:
    parse_formula("not " * (MAX_DEPTH - 1) + "x")
    with pytest.raises(StlError):
        parse_formula("not " * MAX_DEPTH + "x")


def test_ten_megabytes_is_too_large() -> None:
    data = b"spec a = x > 0\n" * (10_000_000 // 15)
    (d,) = _error(data).diagnostics
    assert (d.code, d.message) == ("E0009", f"file is too large ({len(data):,} bytes)")
    (d,) = _error(data.decode()).diagnostics
    assert d.code == "E0009"


def test_the_size_limit_itself_is_accepted() -> None:
    spec = b"\nspec a = x > 0\n"
    data = b"#" + b"." * (MAX_SOURCE_BYTES - 1 - len(spec)) + spec
    assert len(data) == MAX_SOURCE_BYTES
    assert len(parse(data).decls) == 1
    assert _error(data + b" ").diagnostics[0].code == "E0009"


def test_non_utf8_bytes() -> None:
    (d,) = _error(b"spec a = x\n  > \xff 1").diagnostics
    assert (d.code, d.span.line, d.span.column) == ("E0008", 2, 5)
    assert "0xff" in d.message


def test_nul_bytes() -> None:
    (d,) = _error(b"spec a = x > 0\x00").diagnostics
    assert (d.code, d.span.column) == ("E0001", 15)
    (d,) = _error("\x00" * 1000).diagnostics
    assert (d.code, d.span.column) == ("E0001", 1)


def test_very_long_lines() -> None:
    # as long as the 64 KiB size limit allows
    long_name = "x" * 60_000
    assert parse(f"spec a = {long_name} > 0").specs[0].formula == ast.Compare(
        ">", ast.Name(long_name), ast.Num(0.0))
    (d,) = _error("spec a = " + "x + " * 15_000).diagnostics
    assert d.code in ("E0004", "E0007")
    (d,) = _error("spec a = x > " + "9" * 60_000).diagnostics
    assert d.code == "E0001" and len(d.message) < 80


# --------------------------------------------------------------------------------------------
# The language reference: its examples are real
# --------------------------------------------------------------------------------------------

LANGUAGE_DOC = Path(__file__).resolve().parent.parent / "docs" / "language.md"


def _stl_blocks(text: str) -> list[str]:
    return re.findall(r"^```stl\n(.*?)^```", text, re.MULTILINE | re.DOTALL)


def test_language_reference_examples_parse_format_and_check() -> None:
    blocks = _stl_blocks(LANGUAGE_DOC.read_text(encoding="utf-8"))
    assert len(blocks) >= 6
    for block in blocks:
        file = parse(block, "language.md")
        assert parse(format_source(block)) == file
        program = check(file, search=(shipped_specs_dir(),))
        assert program.specs


def test_language_reference_canonical_form_example_is_what_fmt_prints() -> None:
    text = LANGUAGE_DOC.read_text(encoding="utf-8")
    section = text[text.index("## Canonical form"):text.index("## Limits")]
    before, after = _stl_blocks(section)
    assert format_source(before) == after


def test_language_reference_lists_every_reserved_word() -> None:
    text = LANGUAGE_DOC.read_text(encoding="utf-8")
    section = text[text.index("## Reserved words"):text.index("## Comments")]
    listed = set(re.findall(r"`([A-Za-z]+)`", section.split("Longer names")[0]))
    assert listed == RESERVED


def test_language_reference_precedence_table_examples() -> None:
    text = LANGUAGE_DOC.read_text(encoding="utf-8")
    section = text[text.index("| written | means |"):text.index("When in doubt")]
    rows = re.findall(r"^\| `(.*?)` \| `(.*?)` \|$", section, re.MULTILINE)
    assert len(rows) >= 8
    for written, means in rows:
        written, means = written.replace("\\|", "|"), means.replace("\\|", "|")
        assert parse_formula(written) == parse_formula(means), written
