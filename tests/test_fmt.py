"""`stlc.fmt` and `stlc fmt`: canonical form, `parse(fmt(f)) == f`, comments kept.

The property tests draw random syntax trees over every node type (spans `NO_SPAN`), in the
normal form the parser builds (a minus sign applied to a literal is part of the literal).
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable
from pathlib import Path

import pytest
from cli_run import run_cli
from hypothesis import given, settings
from hypothesis import strategies as st
from temporal_nodes import Always, Eventually, Historically, Next, Once, Release, Since, Until

from stlc import ast
from stlc.diagnostics import StlError
from stlc.fmt import format_file, format_node, format_number, format_source
from stlc.parser import RESERVED, comments, parse, parse_formula
from stlc.schema import shipped_specs_dir

names = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,6}", fullmatch=True).filter(
    lambda s: s not in RESERVED)
floats = st.floats(allow_nan=False, allow_infinity=False)
numbers = st.builds(ast.Num, st.one_of(floats, st.sampled_from([0.0, -0.0, 1.0, 12.0, 0.1])),
                    st.sampled_from([None, "deg", "rad"]))
bounds = st.one_of(floats, st.just(math.inf), st.integers(0, 100).map(float))
intervals = st.one_of(
    st.none(),
    st.builds(ast.Interval, bounds, bounds, st.booleans()).filter(
        # `[inf, inf]` has no finite bound to carry the `s`.
        lambda i: not i.seconds or math.isfinite(i.lo) or math.isfinite(i.hi)),
)


def _neg(node: ast.Node) -> ast.Node:
    if isinstance(node, ast.Num) and math.copysign(1.0, node.value) > 0:
        return ast.Num(-node.value, node.unit)  # the parser folds `-1` into the literal
    return ast.Neg(node)


def _extend(inner: st.SearchStrategy[ast.Node]) -> st.SearchStrategy[ast.Node]:
    return st.one_of(
        st.builds(_neg, inner),
        st.builds(ast.BinOp, st.sampled_from(["+", "-", "*", "/"]), inner, inner),
        st.builds(ast.Call, st.sampled_from(["abs", "min", "max"]),
                  st.lists(inner, min_size=1, max_size=3).map(tuple)),
        st.builds(ast.Compare, st.sampled_from(["<", "<=", ">", ">="]), inner, inner),
        st.builds(ast.Not, inner), st.builds(Next, inner),
        st.builds(ast.And, inner, inner), st.builds(ast.Or, inner, inner),
        st.builds(ast.Implies, inner, inner), st.builds(ast.Iff, inner, inner),
        st.builds(Always, intervals, inner), st.builds(Eventually, intervals, inner),
        st.builds(Historically, intervals, inner), st.builds(Once, intervals, inner),
        st.builds(Until, intervals, inner, inner),
        st.builds(Release, intervals, inner, inner),
        st.builds(Since, intervals, inner, inner),
    )


leaves = st.one_of(numbers, st.builds(ast.Name, names), st.builds(ast.BoolConst, st.booleans()))
nodes = st.recursive(leaves, _extend, max_leaves=24)


decls = st.one_of(
    st.builds(ast.SchemaRef, names),
    st.builds(ast.SignalDecl, names, st.sampled_from(["float", "bool"])),
    st.builds(ast.ConstDecl, names, nodes),
    st.builds(ast.LetDecl, names, nodes),
    st.builds(ast.SpecDecl, names, nodes),
)
files = st.builds(ast.SpecFile, st.lists(decls, max_size=5).map(tuple))

_BINARY_MIXES: dict[str, Callable[[ast.Node, ast.Node], ast.Node]] = {
    "and": ast.And, "or": ast.Or, "implies": ast.Implies, "iff": ast.Iff,
    "until": lambda a, b: Until(None, a, b),
    "release": lambda a, b: Release(None, a, b),
    "since": lambda a, b: Since(None, a, b),
    "+": lambda a, b: ast.BinOp("+", a, b), "-": lambda a, b: ast.BinOp("-", a, b),
    "*": lambda a, b: ast.BinOp("*", a, b), "/": lambda a, b: ast.BinOp("/", a, b),
    "<": lambda a, b: ast.Compare("<", a, b),
}
_UNARY_MIXES: dict[str, Callable[[ast.Node], ast.Node]] = {
    "not": ast.Not, "next": Next, "always": lambda a: Always(None, a), "neg": _neg,
}


@st.composite
def connectives(draw: st.DrawFn, depth: int = 4) -> ast.Node:
    """Full trees of the operators whose precedence and associativity interact, so that every
    pair of them (`a and (b and c)`, `(a U b) U c`, `not (a -> b)`, `-(x * y)`) comes up
    often; `st.recursive` alone draws mostly shallow trees."""
    if depth == 0 or draw(st.integers(0, 5)) == 0:
        return draw(st.builds(ast.Name, st.sampled_from("abc")) | numbers)
    op = draw(st.sampled_from(sorted(_BINARY_MIXES) + sorted(_UNARY_MIXES)))
    if op in _UNARY_MIXES:
        return _UNARY_MIXES[op](draw(connectives(depth - 1)))
    return _BINARY_MIXES[op](draw(connectives(depth - 1)), draw(connectives(depth - 1)))


_ALL_BINARY = {
    **_BINARY_MIXES,
    "U[0,5]": lambda a, b: Until(ast.Interval(0, 5), a, b),
    "<=": lambda a, b: ast.Compare("<=", a, b),
    "min": lambda a, b: ast.Call("min", (a, b)),
}
_ALL_UNARY = {
    **_UNARY_MIXES,
    "F[1s,2s]": lambda a: Eventually(ast.Interval(1, 2, True), a),
    "H": lambda a: Historically(None, a), "O": lambda a: Once(None, a),
    "abs": lambda a: ast.Call("abs", (a,)),
}
_SHAPES: list[Callable[[ast.Node], ast.Node]] = [
    *(lambda x, f=f: f(x, ast.Name("b")) for f in _ALL_BINARY.values()),
    *(lambda x, f=f: f(ast.Name("a"), x) for f in _ALL_BINARY.values()),
    *_ALL_UNARY.values(),
]
_INNER: list[ast.Node] = [
    *(f(ast.Name("c"), ast.Name("d")) for f in _ALL_BINARY.values()),
    *(f(ast.Name("c")) for f in _ALL_UNARY.values()),
    ast.Num(-1.5), ast.Num(2.0, "deg"), ast.BoolConst(True),
]


def _paren_pairs(text: str) -> list[tuple[int, int]]:
    """Grouping parentheses of `text` (not those of `abs(...)` calls), as index pairs."""
    pairs, stack = [], []
    for i, ch in enumerate(text):
        if ch == "(":
            stack.append(i)
        elif ch == ")":
            j = stack.pop()
            if not text[:j].endswith(("abs", "min", "max")):
                pairs.append((j, i))
    return pairs


@pytest.mark.parametrize("inner", _INNER, ids=format_node)
def test_every_operator_inside_every_operator_round_trips(inner: ast.Node) -> None:
    # Exhaustive over pairs: each operator as the left, right or only child of each other.
    for shape in _SHAPES:
        node = shape(inner)
        text = format_node(node)
        assert parse_formula(text) == node, text
        # Minimal: dropping any pair of parentheses breaks the parse or changes the tree.
        for i, j in _paren_pairs(text):
            fewer = text[:i] + text[i + 1:j] + text[j + 1:]
            with contextlib.suppress(StlError):
                assert parse_formula(fewer) != node, f"{text}: the parentheses of {fewer} " \
                    "are not needed"


@settings(max_examples=200, deadline=None)
@given(nodes)
def test_parse_of_format_is_identity_on_nodes(node: ast.Node) -> None:
    text = format_node(node)
    assert parse_formula(text) == node, text
    assert format_node(parse_formula(text)) == text


@settings(max_examples=150, deadline=None)
@given(connectives())
def test_parse_of_format_is_identity_on_operator_mixes(node: ast.Node) -> None:
    assert parse_formula(format_node(node)) == node, format_node(node)


@settings(max_examples=60, deadline=None)
@given(files)
def test_parse_of_format_is_identity_on_files(file: ast.SpecFile) -> None:
    text = format_file(file)
    assert parse(text) == file
    assert format_source(text) == text


SHIPPED = sorted(shipped_specs_dir().glob("*.stl"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_specs_round_trip(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    file = parse(text)
    assert parse(format_file(file)) == file
    canonical = format_source(text)
    assert parse(canonical) == file
    assert format_source(canonical) == canonical
    assert [c.text for c in comments(canonical)] == [c.text.rstrip() for c in comments(text)]


# (input formula, canonical form)
CANONICAL = [
    ("a & b | c", "a and b or c"),
    ("a & (b | c)", "a and (b or c)"),
    ("((a))", "a"),
    ("!a U b", "not a until b"),
    ("!(a U b)", "not (a until b)"),
    ("(a U b) U c", "(a until b) until c"),
    ("a U (b U c)", "a until b until c"),
    ("(a -> b) -> c", "(a implies b) implies c"),
    ("a -> (b -> c)", "a implies b implies c"),
    ("(a <-> b) | c", "(a iff b) or c"),
    ("G (F (x > 0))", "always eventually x > 0"),
    ("G (x > 0 & y)", "always (x > 0 and y)"),
    ("(G x) & y", "always x and y"),
    ("F[0,5] (x >= 0)", "eventually[0, 5] x >= 0"),
    ("X !H[1,2] O a", "next not historically[1, 2] once a"),
    ("a R[0, inf] b S c", "a release[0, inf] b since c"),
    ("(x > 0) until[2, inf] (theta <= 0.5)", "x > 0 until[2, inf] theta <= 0.5"),
    ("G[0s, 2.5s] x", "always[0s, 2.5s] x"),
    ("G[0, 2.5s] x", "always[0s, 2.5s] x"),
    ("G[1s, inf] x", "always[1s, inf] x"),
    ("G[1e1, 20] x", "always[10, 20] x"),
    ("abs(theta) < 12 deg", "abs(theta) < 12 deg"),
    ("abs(theta) < 12.0deg", "abs(theta) < 12 deg"),
    ("x < -0.5 rad", "x < -0.5 rad"),
    ("-x*2 < 1", "-x * 2 < 1"),
    ("-(x*2) < 1", "-(x * 2) < 1"),
    ("x - -1 > 0", "x - -1 > 0"),
    ("x - (y - z) > 0", "x - (y - z) > 0"),
    ("(x - y) - z > 0", "x - y - z > 0"),
    ("x / (y * z) > 0", "x / (y * z) > 0"),
    ("- - x > 0", "- -x > 0"),
    ("- (-1) > 0", "- -1 > 0"),
    ("x > 1e-3", "x > 0.001"),
    ("x > .5", "x > 0.5"),
    ("x > 1e20", "x > 1e+20"),
    ("x > 123456789", "x > 123456789"),
    ("x > 0.1 + 0.2", "x > 0.1 + 0.2"),
    ("x > -0", "x > -0.0"),
    ("(x > 0) > 1", "(x > 0) > 1"),
    ("(x > 0) + 1", "(x > 0) + 1"),
    ("abs((x))", "abs(x)"),
    ("min(x,y ,  3)", "min(x, y, 3)"),
    ("true & !false", "true and not false"),
]


@pytest.mark.parametrize(("text", "canonical"), CANONICAL, ids=[c[0] for c in CANONICAL])
def test_canonical_form(text: str, canonical: str) -> None:
    node = parse_formula(text)
    assert format_node(node) == canonical
    assert parse_formula(canonical) == node


def test_numbers_reparse_to_the_same_float() -> None:
    for v in (0.1, 1 / 3, 2.5e-308, 1.7976931348623157e308, 12.0, -7.0, 1e16, 123.456):
        assert float(format_number(v)) == v
    assert format_number(12.0) == "12" and format_number(-0.0) == "-0.0"
    with pytest.raises(ValueError):
        format_number(math.inf)


FILE_IN = """\
# head comment

schema cartpole   # the trailing comment

  # a comment between declarations
const limit=0.1
let ok =   abs(x) < limit   # why
spec a =          # interior comment
    always (ok
        and abs(theta) < 12deg)



spec b = eventually ok
# end of file
"""

FILE_OUT = """\
# head comment

schema cartpole  # the trailing comment

# a comment between declarations
const limit = 0.1
let ok = abs(x) < limit  # why
# interior comment
spec a = always (ok and abs(theta) < 12 deg)

spec b = eventually ok
# end of file
"""


def test_format_source_keeps_comments_and_single_blank_lines() -> None:
    assert format_source(FILE_IN) == FILE_OUT
    assert format_source(FILE_OUT) == FILE_OUT
    assert parse(FILE_OUT) == parse(FILE_IN)


def test_format_file_without_comments_and_edge_files() -> None:
    assert format_file(parse(FILE_IN)).count("#") == 0
    assert format_source("") == ""
    assert format_source("# only\n\n\n# comments") == "# only\n\n# comments\n"
    assert format_source("spec a = x spec b = y") == "spec a = x\nspec b = y\n"


# --------------------------------------------------------------------------------------------
# The command
# --------------------------------------------------------------------------------------------


def _fmt(*argv: str) -> tuple[int, str, str]:
    return run_cli("fmt", *argv)


def test_fmt_prints_canonical_form(tmp_path: Path) -> None:
    path = tmp_path / "a.stl"
    path.write_text(FILE_IN)
    assert _fmt(str(path)) == (0, FILE_OUT, "")
    assert path.read_text() == FILE_IN


def test_fmt_several_files_are_labelled(tmp_path: Path) -> None:
    a, b = tmp_path / "a.stl", tmp_path / "b.stl"
    a.write_text("spec a = G x")
    b.write_text("spec b = F x")
    status, out, _ = _fmt(str(a), str(b))
    assert status == 0
    assert out == f"# ==> {a} <==\nspec a = always x\n# ==> {b} <==\nspec b = eventually x\n"


def test_fmt_check(tmp_path: Path) -> None:
    good, bad = tmp_path / "good.stl", tmp_path / "bad.stl"
    good.write_text(FILE_OUT)
    bad.write_text(FILE_IN)
    assert _fmt("--check", str(good)) == (0, "", "")
    assert _fmt("--check", str(good), str(bad)) == (1, "", f"would reformat {bad}\n")
    assert bad.read_text() == FILE_IN


def test_fmt_write_rewrites_only_changed_files(tmp_path: Path) -> None:
    good, bad = tmp_path / "good.stl", tmp_path / "bad.stl"
    good.write_text(FILE_OUT)
    bad.write_text(FILE_IN)
    os.chmod(bad, 0o640)
    inode = good.stat().st_ino
    assert _fmt("--write", str(good), str(bad)) == (0, "", f"reformatted {bad}\n")
    assert bad.read_text() == FILE_OUT and good.stat().st_ino == inode
    assert bad.stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.stl", "good.stl"]
    assert _fmt("--write", str(bad)) == (0, "", "")


def test_fmt_syntax_error_is_a_diagnostic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                          ) -> None:
    monkeypatch.setenv("NO_COLOR", "1")
    path = tmp_path / "bad.stl"
    path.write_text("spec a = x && y\n")
    status, out, err = _fmt("--write", str(path))
    assert (status, out) == (1, "")
    assert err.startswith("error[E0002]: `&&` is not an STL operator\n")
    assert f"--> {path}:1:12" in err
    assert path.read_text() == "spec a = x && y\n"


def test_fmt_usage_and_io_errors(tmp_path: Path) -> None:
    status, _, err = _fmt(str(tmp_path / "missing.stl"))
    assert status == 2 and "cannot read" in err
    assert _fmt("--check", "--write", "x.stl")[0] == 2
    assert _fmt("--write", "-")[0] == 2
    big = tmp_path / "big.stl"
    big.write_bytes(b"#" * 2_000_000)
    status, _, err = _fmt(str(big))
    assert status == 1 and "E0009" in err
