"""Hostile input to the language front (issue 11): every case ends in a located diagnostic or
a correct value, never a Python exception.

Constant arithmetic folds as the kernels compute (IEEE, NaN propagating whatever the order),
interval bounds too large to count are E0307, schema files that are huge or nested deeply are
E0401, line endings other than `\\n` never shift a line or a caret, names from files are
escaped before they reach a terminal, and `parse` takes any bytes-like object.
"""

from __future__ import annotations

import math
import random
import struct
from pathlib import Path

import numpy as np
import pytest

import stlc
from stlc import ir
from stlc.ast import Span
from stlc.checker_fold import fold_constant as _fold
from stlc.codegen import generate
from stlc.diagnostics import (
    Diagnostic,
    Source,
    StlError,
    normalize_newlines,
    printable,
    render_github,
    render_text,
)
from stlc.lower import lower_spec
from stlc.parser import parse, parse_formula
from stlc.schema import MAX_SCHEMA_BYTES, Schema
from stlc.source import MAX_SOURCE_BYTES


def _bits(x: float) -> bytes:
    """Equality that tells NaN from NaN-free values and 0.0 from -0.0 (all NaNs alike)."""
    return b"nan" if math.isnan(x) else struct.pack("<d", x)


def _spec(text: str, schema: Schema | None = None) -> stlc.program.Spec:
    program = stlc.check(parse(text), schema)
    return next(iter(program.specs.values()))


def _errors(text: str, schema: Schema | None = None) -> tuple[Diagnostic, ...]:
    with pytest.raises(StlError) as info:
        stlc.check(parse(text), schema, source=Source("<input>", text))
    return info.value.diagnostics


# --------------------------------------------------------------------------------------------
# Constant folding is IEEE and agrees with the kernels
# --------------------------------------------------------------------------------------------

DIVISIONS = [
    ("1 / 0", math.inf), ("-1 / 0", -math.inf), ("0 / 0", math.nan), ("1 / -0.0", -math.inf),
    ("-1 / -0.0", math.inf), ("min(1, 0 / 0)", math.nan), ("min(0 / 0, 1)", math.nan),
    ("max(1, 0 / 0)", math.nan), ("max(0 / 0, 1)", math.nan), ("abs(-1 / 0)", math.inf),
    ("1 / 0 - 1 / 0", math.nan), ("0 * (1 / 0)", math.nan), ("1e308 * 10", math.inf),
    ("min(1, 2, 0 / 0, 3)", math.nan), ("-(0 / 0)", math.nan),
]


@pytest.mark.parametrize(("expr", "value"), DIVISIONS, ids=[e for e, _ in DIVISIONS])
@pytest.mark.parametrize("backend", ["numpy", "torch"])
def test_constant_division_never_raises(expr: str, value: float, backend: str) -> None:
    if backend == "torch":
        pytest.importorskip("torch")
    spec = _spec(f"signal x: float\nspec s = x < {expr}")
    kernel = stlc.compile(spec, backend)
    got = kernel(np.zeros((2, 3, 1)))
    got = np.asarray(got.detach() if hasattr(got, "detach") else got)
    assert all(_bits(float(g)) == _bits(value) for g in got)


@pytest.mark.parametrize(("expr", "value"), DIVISIONS[:8], ids=[e for e, _ in DIVISIONS[:8]])
def test_generated_module_of_a_constant_division_runs(expr: str, value: float) -> None:
    source = generate(_spec(f"signal x: float\nspec s = x < {expr} and always (x < {expr})"),
                      "numpy")
    namespace: dict[str, object] = {}
    exec(compile(source, "<generated>", "exec"), namespace)
    robustness = namespace["robustness"]
    assert callable(robustness)
    assert _bits(float(robustness(np.zeros((3, 1))))) == _bits(value)


def test_numba_backend_folds_the_same() -> None:
    pytest.importorskip("numba")
    for expr, value in DIVISIONS[:6]:
        kernel = stlc.compile(_spec(f"signal x: float\nspec s = always (x < {expr})"), "numba")
        assert _bits(float(kernel(np.zeros((3, 1))))) == _bits(value), expr


def test_a_const_that_folds_to_nan_is_an_error_whatever_the_order() -> None:
    for body in ("min(1, 0/0)", "min(0/0, 1)", "max(1, 0/0)", "max(0/0, 1)", "1/0"):
        (d,) = _errors(f"signal x: float\nconst c = {body}\nspec s = x < c")
        assert d.code == "E0205" and "not a finite number" in d.message, body


LITERALS = ["0", "-0.0", "1", "-1", "2.5", "1e308", "-1e308", "3e-324"]


def _random_expr(rng: random.Random, leaves: list[str], depth: int = 0) -> str:
    if depth >= 4 or rng.random() < 0.25:
        leaves.append(rng.choice(LITERALS))
        return f"L{len(leaves) - 1}"
    pick = rng.random()
    if pick < 0.55:
        op = rng.choice("+-*/")
        left, right = _random_expr(rng, leaves, depth + 1), _random_expr(rng, leaves, depth + 1)
        return f"({left} {op} {right})"
    if pick < 0.65:
        return f"-({_random_expr(rng, leaves, depth + 1)})"
    if pick < 0.75:
        return f"abs({_random_expr(rng, leaves, depth + 1)})"
    func = rng.choice(["min", "max"])
    args = [_random_expr(rng, leaves, depth + 1) for _ in range(rng.randint(2, 3))]
    return f"{func}({', '.join(args)})"


def test_folded_constants_equal_the_kernel_on_the_unfolded_form() -> None:
    """Each random constant expression three ways, bit for bit: folded by the checker
    (`const`'s folding), folded by lowering (a spec comparing a signal with it), and computed
    by the numpy kernel from signals holding the same numbers (nothing to fold)."""
    rng = random.Random(11)
    for _ in range(300):
        leaves: list[str] = []
        shape = _random_expr(rng, leaves)
        literal = shape
        for i in reversed(range(len(leaves))):
            literal = literal.replace(f"L{i}", f"({leaves[i]})")
        unfolded = shape
        for i in reversed(range(len(leaves))):
            unfolded = unfolded.replace(f"L{i}", f"c{i}")
        folded_by_checker = _fold(parse_formula(literal))

        spec = _spec(f"signal z: float\nspec s = ({literal}) > z")
        root = lower_spec(spec)
        assert root.kind in ("sub", "const"), ir.render(root)
        from_lowering = stlc.compile(spec, "numpy")(np.zeros((1, 1, 1)))

        signals = "\n".join(f"signal c{i}: float" for i in range(len(leaves)))
        open_spec = _spec(f"signal z: float\n{signals}\nspec s = ({unfolded}) > z")
        values = [float(v) for v in leaves]
        trace = np.array([[[0.0, *values]]])
        with np.errstate(all="ignore"):
            from_kernel = stlc.compile(open_spec, "numpy")(trace)
        expected = _bits(float(from_kernel[0]))
        assert _bits(folded_by_checker) == expected, literal
        assert _bits(float(from_lowering[0])) == expected, literal


def test_ir_fold_min_max_match_numpy_on_ties_and_nan() -> None:
    values = [0.0, -0.0, 1.0, math.inf, -math.inf, math.nan]
    for a in values:
        for b in values:
            assert _bits(ir.fold("min", a, b)) == _bits(float(np.minimum(a, b)))
            assert _bits(ir.fold("max", a, b)) == _bits(float(np.maximum(a, b)))
            with np.errstate(all="ignore"):
                expected = float(np.divide(np.float64(a), np.float64(b)))
            assert _bits(ir.fold("div", a, b)) == _bits(expected), (a, b)


# --------------------------------------------------------------------------------------------
# Intervals too large to count
# --------------------------------------------------------------------------------------------


def test_huge_interval_bounds_are_located_errors() -> None:
    cartpole = "schema cartpole\n"
    for body, column in (("always[0s, 1e307s] x > 0", 21), ("always[0, 1e300] x > 0", 20),
                         ("eventually[1e20s, inf] x > 0", 21),
                         ("x > 0 until[0, 1e17] x < 1", 25)):
        (d,) = _errors(cartpole + f"spec s = {body}")
        assert (d.code, d.span.line, d.span.column) == ("E0307", 2, column), body
        assert "inf" in d.help


def test_tiny_dt_makes_seconds_too_many_steps(tmp_path: Path) -> None:
    tiny = Schema.from_data({"name": "tiny", "dt": 5e-324, "signals": [{"name": "x"}]})
    (d,) = _errors("spec s = always[0s, 1s] x > 0", tiny)
    assert d.code == "E0307" and "5e-324" in d.message
    # a bound right at the limit is fine, and compiles on every backend
    spec = _spec(f"signal x: float\nspec s = always[0, {2**53}] x > 0")
    assert float(stlc.compile(spec, "numpy")(np.ones((4, 1)))) == 1.0


# --------------------------------------------------------------------------------------------
# Schema files: size and nesting
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [
    "[" * 1000 + "]" * 1000,
    "{a = " * 1000 + "1" + "}" * 1000,
])
def test_deeply_nested_schema_is_e0401(tmp_path: Path, value: str) -> None:
    path = tmp_path / "deep.schema.toml"
    path.write_text(f'name = "deep"\nsignals = {value}\n', encoding="utf-8")
    with pytest.raises(StlError) as info:
        Schema.load(path)
    (d,) = info.value.diagnostics
    assert d.code == "E0401" and "nested too deeply" in d.message and d.path == str(path)


def test_moderately_nested_values_are_named_not_printed(tmp_path: Path) -> None:
    path = tmp_path / "odd.schema.toml"
    nested = "[" * 200 + "]" * 200
    path.write_text(f'name = "odd"\ndescription = {nested}\n[[signals]]\nname = "x"\n'
                    f"unit = {nested}\nsource = {nested}\n", encoding="utf-8")
    with pytest.raises(StlError) as info:
        Schema.load(path)
    messages = [d.message for d in info.value.diagnostics]
    assert any("`description` must be a string, not an array" in m for m in messages)
    assert any("`unit` must be a string, not an array" in m for m in messages)
    assert all(len(m) < 200 for m in messages)


def test_schema_file_size_is_capped(tmp_path: Path) -> None:
    path = tmp_path / "big.schema.toml"
    body = 'name = "big"\n[[signals]]\nname = "x"\n'
    path.write_text(body + "#" * (MAX_SCHEMA_BYTES - len(body) - 1) + "\n", encoding="utf-8")
    assert Schema.load(path).names == ("x",)  # exactly at the limit
    with path.open("a", encoding="utf-8") as f:
        f.write("#")
    with pytest.raises(StlError) as info:
        Schema.load(path)
    assert info.value.diagnostics[0].code == "E0401"
    assert "larger than" in info.value.diagnostics[0].message


def test_schema_with_crlf_or_lone_cr_reads(tmp_path: Path) -> None:
    for newline in ("\r\n", "\r"):
        path = tmp_path / "cr.schema.toml"
        path.write_bytes(newline.join(['name = "cr"', "[[signals]]", 'name = "x"', ""]).encode())
        assert Schema.load(path).names == ("x",)


# --------------------------------------------------------------------------------------------
# Line endings and invisible characters
# --------------------------------------------------------------------------------------------

ODD = ["\f", "\v", "\x85", "\u2028", "\u2029", "\x1c", "\x1d", "\x1e"]


@pytest.mark.parametrize("odd", ODD, ids=[f"U+{ord(c):04X}" for c in ODD])
def test_quoted_line_and_caret_after_odd_characters(odd: str) -> None:
    # the odd character sits in a comment on line 2; the error is on line 3
    text = f"signal x: float\n# before {odd} after\nspec s = always (y > 0)\n"
    (d,) = _errors(text)
    assert (d.code, d.span.line, d.span.column) == ("E0101", 3, 18)
    rendered = render_text([d], [Source(d.path, text)])
    lines = rendered.splitlines()
    quoted = next(line for line in lines if line.startswith("3 | "))
    assert quoted == "3 | spec s = always (y > 0)"
    caret = lines[lines.index(quoted) + 1]
    assert caret.index("^") == quoted.index("(y") + 1


@pytest.mark.parametrize("newline", ["\r\n", "\r"])
def test_crlf_and_lone_cr_count_lines(newline: str) -> None:
    text = newline.join(["signal x: float", "", "spec s = always (y > 0)", ""])
    for source in (text, text.encode()):
        with pytest.raises(StlError) as info:
            stlc.check(parse(source))
        (d,) = info.value.diagnostics
        assert (d.span.line, d.span.column) == (3, 18)


def test_source_lines_split_on_newline_only() -> None:
    source = Source("a", "one\x0btwo\u2028three\r\nfour\rfive")
    assert [source.line_text(i) for i in range(1, 5)] == [
        "one\x0btwo\u2028three", "four", "five", ""]
    assert normalize_newlines("a\r\nb\rc\n") == "a\nb\nc\n"


# --------------------------------------------------------------------------------------------
# Names from files never reach the terminal raw
# --------------------------------------------------------------------------------------------


def test_printable_escapes_controls_and_keeps_text() -> None:
    assert printable("x\nerror[E9999]: fake") == "x\\nerror[E9999]: fake"
    assert printable("\x1b[31mred\x1b[0m") == "\\x1b[31mred\\x1b[0m"
    assert printable("tab\there\r") == "tab\\there\\r"
    assert printable("\u2028\x85\x00\ud800") == "\\u2028\\x85\\x00\\ud800"
    for kept in ("θ < 12°", "naïve ∧ ≤", "back\\slash", "plain"):
        assert printable(kept) == kept


def test_render_text_escapes_every_user_field() -> None:
    evil = "x\nerror[E9999]: fake\x1b[2J"
    d = Diagnostic("E0101", f"unknown name `{evil}`", Span(0, 1, 1, 1, 1, 2), label=evil,
                   help=evil, notes=(evil,), path=f"dir/{evil}.stl")
    for sources in ([Source(d.path, "x\x1b[31m > 0\n")], []):
        out = render_text([d], sources, colour=False)
        assert "\x1b" not in out
        assert not any(line.startswith("error[E9999]") for line in out.splitlines())
        assert out.count("\n") == render_text([d], sources).count("\n")


def test_render_github_cannot_be_split_or_injected() -> None:
    d = Diagnostic("E0101", "bad `a%0A::error::x`\n::warning::y", Span(3, 4, 2, 4, 2, 5),
                   label="a,b:c", help="do\rthis", path="we,ird:name\n.stl")
    out = render_github([d])
    assert out.count("\n") == 1 and out.endswith("\n")
    head, _, body = out.rstrip("\n").partition("::")[2].partition("::")
    assert head.startswith("error file=we%2Cird%3Aname\\n.stl,line=2,col=4,endLine=2,endColumn=5,")
    assert head.endswith("title=E0101")
    assert "%250A" in body and "\\n::warning::y" in body and "%0Ahelp: do\\rthis" in body
    unlocated = render_github([Diagnostic("E0009", "file is too large", path="a.stl")])
    assert unlocated == "::error file=a.stl,title=E0009::file is too large\n"


# --------------------------------------------------------------------------------------------
# What `parse` accepts
# --------------------------------------------------------------------------------------------


def test_parse_accepts_bytes_like_objects() -> None:
    data = b"signal x: float\r\nspec s = x > 0\r\n"
    expected = parse(data.decode())
    for given in (data, bytearray(data), memoryview(data), memoryview(bytearray(data))):
        assert parse(given) == expected
        assert parse_formula(given[-7:-2] if not isinstance(given, memoryview)
                             else bytes(given)[-7:-2]) == parse_formula("x > 0")


def test_parse_refuses_other_types_clearly() -> None:
    for bad in (None, 12, ["spec s = true"], Path("a.stl")):
        with pytest.raises(TypeError, match=r"str.*bytes"):
            parse(bad)  # type: ignore[arg-type]


def test_bytes_like_inputs_are_capped_too() -> None:
    big = bytearray(b"#" * (MAX_SOURCE_BYTES + 1))
    with pytest.raises(StlError) as info:
        parse(big)
    assert info.value.diagnostics[0].code == "E0009"


def test_stl_error_text_is_one_line_per_diagnostic() -> None:
    error = StlError([Diagnostic("E0101", "unknown name `a\nb\x1b`", path="x\n.stl")])
    assert str(error) == "x\\n.stl:0:0: error[E0101]: unknown name `a\\nb\\x1b`"
