"""The schema checker: every shipped spec resolves to the form the compiler relies on, every
error is found (all of them, once each, at the right place), and hostile trees are refused
without a `RecursionError`."""

from __future__ import annotations

import math
from decimal import Decimal
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from temporal_nodes import (
    Always,
    Eventually,
    Historically,
    Next,
    Once,
    Release,
    Since,
    Until,
    has_op,
)

from stlc import ast, check, load, operators, parse
from stlc.checker import MAX_NODES
from stlc.diagnostics import Diagnostic, Source, StlError
from stlc.program import Program
from stlc.schema import Schema, shipped_specs_dir

SPECS = sorted(shipped_specs_dir().glob("*.stl"))
SPECS_DIR = shipped_specs_dir()


def checked(text: str, schema: Schema | None = None) -> Program:
    return check(parse(text, "t.stl"), schema, source=Source("t.stl", text),
                 search=(SPECS_DIR,))


def errors(text: str, schema: Schema | None = None) -> list[Diagnostic]:
    with pytest.raises(StlError) as info:
        checked(text, schema)
    assert all(d.path for d in info.value.diagnostics), "every diagnostic names its file"
    return list(info.value.diagnostics)


def codes(text: str, schema: Schema | None = None) -> list[str]:
    return [d.code for d in errors(text, schema)]


def walk(node: ast.Node) -> list[ast.Node]:
    out, stack = [], [node]
    while stack:
        n = stack.pop()
        out.append(n)
        stack.extend(ast.children(n))
    return out


def assert_resolved(program: Program) -> None:
    """The contract of stlc/program.py, checked node by node."""
    for spec in program.specs.values():
        assert spec.schema is program.schema
        for node in walk(spec.formula):
            match node:
                case ast.Name(id=name):
                    assert name in program.schema, f"{name} is not a signal"
                case ast.Num(unit=unit):
                    assert unit is None
                case ast.Temporal() | ast.BinaryTemporal() if node.op.interval == "window":
                    iv = node.interval
                    assert iv is not None and not iv.seconds
                    assert isinstance(iv.lo, int) and iv.lo >= 0
                    assert isinstance(iv.hi, int) or iv.hi == math.inf
                    assert iv.lo <= iv.hi


# --------------------------------------------------------------------------------------------
# The shipped specs, and the resolved form
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.stem)
def test_every_shipped_spec_checks_and_resolves(path: Path) -> None:
    program = load(path)
    assert program.specs
    assert program.schema.name == path.stem
    assert program.source is not None and program.source.path == str(path)
    assert_resolved(program)


def test_cartpole_resolves_exactly() -> None:
    program = load(SPECS_DIR / "cartpole.stl")
    assert program.schema.names == ("x", "x_dot", "theta", "theta_dot")
    expected = Always(ast.UNBOUNDED, ast.And(
        ast.Compare("<", ast.Call("abs", (ast.Name("x"),)), ast.Num(0.1)),
        ast.Compare("<", ast.Call("abs", (ast.Name("theta"),)), ast.Num(math.radians(12))),
    ))
    assert program.spec("balance").formula == expected


def test_lets_and_consts_are_inlined_and_units_converted() -> None:
    program = checked(
        "schema cartpole\n"
        "const limit = 2 * half\nconst half = 0.05\nconst tilt = -6 deg\n"
        "let upright = abs(theta) < -tilt\n"
        "spec s = always[0, 10] (abs(x) < limit and upright)\n"
    )
    formula = program.spec("s").formula
    assert has_op(formula, operators.ALWAYS)
    assert formula.interval == ast.Interval(0, 10)
    assert formula.operand == ast.And(
        ast.Compare("<", ast.Call("abs", (ast.Name("x"),)), ast.Num(0.1)),
        ast.Compare("<", ast.Call("abs", (ast.Name("theta"),)),
                    ast.Neg(ast.Num(math.radians(-6)))),
    )
    assert_resolved(program)


def test_a_let_used_twice_is_shared_and_its_errors_reported_once() -> None:
    diags = errors("schema cartpole\nlet bad = abs(thetaa) < 1\nspec a = G bad\nspec b = F bad\n")
    assert [d.code for d in diags] == ["E0101"]
    program = checked("schema cartpole\nlet ok = x > 0\nspec a = G ok\nspec b = F ok\n")
    a, b = program.spec("a").formula, program.spec("b").formula
    assert has_op(a, operators.ALWAYS) and has_op(b, operators.EVENTUALLY)
    assert a.operand == b.operand == ast.Compare(">", ast.Name("x"), ast.Num(0.0))


def test_missing_interval_is_zero_to_infinity() -> None:
    formula = checked("signal x: float\nspec s = x > 0 until (x < 1)").spec().formula
    assert has_op(formula, operators.UNTIL) and formula.interval == ast.Interval(0, math.inf)


def test_seconds_convert_exactly() -> None:
    # 2.5 / 0.02 is 125.00000000000001 in floating point; the checker must say 125.
    formula = checked("schema cartpole\nspec s = F[0.5s, 2.5s] (x > 0)").spec().formula
    assert has_op(formula, operators.EVENTUALLY)
    assert formula.interval == ast.Interval(25, 125)
    assert isinstance(formula.interval.hi, int)
    formula = checked("schema acc\nspec s = G[0s, inf] (d_rel > 15)").spec().formula
    assert has_op(formula, operators.ALWAYS) and formula.interval == ast.Interval(0, math.inf)


@given(k=st.integers(0, 100_000), dt=st.sampled_from(["0.02", "0.04", "0.1", "0.2", "0.05",
                                                       "0.001", "0.3", "1", "2.5"]))
def test_any_whole_number_of_steps_converts_to_exactly_that(k: int, dt: str) -> None:
    seconds = format((Decimal(k) * Decimal(dt)).normalize(), "f")
    schema = Schema.from_signals("s", {"x": "float"}, dt=float(dt))
    formula = checked(f"spec s = F[0, {seconds}s] (x > 0)", schema).spec().formula
    assert has_op(formula, operators.EVENTUALLY) and formula.interval == ast.Interval(0, k)


def test_seconds_off_the_grid_suggest_the_nearest_multiples() -> None:
    (d,) = errors("schema cartpole\nspec s = F[0s, 0.03s] (x > 0)")
    assert d.code == "E0305"
    assert "`0.02s` (1 step)" in d.help and "`0.04s` (2 steps)" in d.help


def test_bool_signals_are_formulas() -> None:
    program = checked("signal door: bool\nsignal x: float\nspec s = G (door -> x > 0)")
    assert program.spec().formula == Always(
        ast.UNBOUNDED, ast.Implies(ast.Name("door"), ast.Compare(">", ast.Name("x"),
                                                                  ast.Num(0.0))))
    assert program.schema.names == ("door", "x")
    assert program.schema.dt is None


def test_inline_signals_that_agree_with_the_schema() -> None:
    program = checked("schema cartpole\nsignal theta: float\nspec s = G (theta < 1)")
    assert program.schema.name == "cartpole" and len(program.schema.signals) == 4


def test_a_given_schema_is_used_and_must_match_the_named_one() -> None:
    cartpole = Schema.load(SPECS_DIR / "cartpole.schema.toml")
    assert checked("schema cartpole\nspec s = G (x < 1)", cartpole).schema is cartpole
    assert checked("spec s = G (x < 1)", cartpole).schema is cartpole
    # The named schema wins nothing here: a mismatch is one error, not a cascade of unknowns.
    assert codes("schema acc\nspec s = G (d_rel > 1)", cartpole) == ["E0406"]


# --------------------------------------------------------------------------------------------
# Every error, by code
# --------------------------------------------------------------------------------------------

CASES = [
    ("E0101", "schema cartpole\nspec s = G (abs(thetaa) < 1)"),
    ("E0101", "spec s = G (x < 1)"),
    ("E0101", "schema cartpole\nspec a = G (x < 1)\nspec b = a and F (x > 0)"),
    ("E0101", "schema cartpole\nconst c = x_\nspec s = G (x < c)"),
    ("E0102", "schema cartpole\nlet x = theta > 0\nspec s = G (theta < 1)"),
    ("E0102", "signal x: float\nsignal x: float\nspec s = G (x < 1)"),
    ("E0102", "schema cartpole\nsignal x: float\nsignal x: float\nspec s = G (x < 1)"),
    ("E0102", "schema cartpole\nspec s = G (x < 1)\nspec s = F (x < 1)"),
    ("E0103", "schema cartpole\nlet a = a and x > 0\nspec s = G a"),
    ("E0103", "schema cartpole\nconst a = b + 1\nconst b = a\nspec s = G (x < a)"),
    ("E0104", ""),
    ("E0104", "schema cartpole\n# only a let\nlet a = x > 0"),
    ("E0201", "schema cartpole\nspec s = G x"),
    ("E0201", "schema cartpole\nspec s = 3"),
    ("E0201", "schema cartpole\nspec s = not (x + 1)"),
    ("E0201", "schema cartpole\nspec s = (x > 0) and x_dot"),
    ("E0201", "schema cartpole\nlet e = x - 1\nspec s = F e"),
    ("E0202", "schema cartpole\nspec s = G ((x > 0) + 1 > 0)"),
    ("E0202", "schema cartpole\nspec s = G (abs(x < 1) > 0)"),
    ("E0202", "schema cartpole\nspec s = G (true < 1)"),
    ("E0202", "schema cartpole\nlet p = x > 0\nspec s = G (p * 2 > 1)"),
    ("E0203", "signal door: bool\nspec s = G (door + 1 > 0)"),
    ("E0204", "schema cartpole\nspec s = G (x < 12 deg)"),
    ("E0204", "schema cartpole\nconst lim = 12 deg\nspec s = G (abs(x - 0.1) < lim)"),
    ("E0205", "schema cartpole\nconst c = x\nspec s = G (x < c)"),
    ("E0205", "schema cartpole\nlet l = 1\nconst c = l\nspec s = G (x < c)"),
    ("E0205", "schema cartpole\nconst c = x > 1\nspec s = G (x < c)"),
    ("E0205", "schema cartpole\nconst c = 1 / 0\nspec s = G (x < c)"),
    ("E0205", "schema cartpole\nconst c = 1e308 * 10\nspec s = G (x < c)"),
    ("E0206", "signal x: int\nspec s = G (x < 1)"),
    ("E0207", "schema cartpole\nspec s = G (abs(x, theta) < 1)"),
    ("E0207", "schema cartpole\nspec s = G (max(x) < 1)"),
    ("E0301", "schema cartpole\nspec s = G[5, 2] (x < 1)"),
    ("E0301", "schema cartpole\nspec s = G[0.5s, 0.1s] (x < 1)"),
    ("E0302", "schema cartpole\nspec s = G[-1, 3] (x < 1)"),
    ("E0302", "schema cartpole\nspec s = O[-2s, 0s] (x < 1)"),
    ("E0303", "schema cartpole\nspec s = G[0, 2.5] (x < 1)"),
    ("E0303", "schema cartpole\nspec s = (x > 0) U[0.5, 2] (x < 1)"),
    ("E0304", "schema mountaincar\nspec s = F[0s, 1s] (x > 0.4)"),
    ("E0304", "signal x: float\nspec s = F[0s, 1s] (x > 0.4)"),
    ("E0305", "schema cartpole\nspec s = G[0s, 0.03s] (x < 1)"),
    ("E0306", "schema cartpole\nspec s = G[inf, inf] (x < 1)"),
    ("E0403", "schema cartpol\nspec s = G (x < 1)"),
    ("E0404", "schema cartpole\nsignal angle: float\nspec s = G (angle < 1)"),
    ("E0405", "schema cartpole\nsignal x: bool\nspec s = G x"),
    ("E0406", "schema cartpole\nschema acc\nspec s = G (x < 1)"),
]


@pytest.mark.parametrize(("code", "text"), CASES, ids=[f"{c}-{i}" for i, (c, _) in
                                                       enumerate(CASES)])
def test_each_error_is_reported_alone(code: str, text: str) -> None:
    diags = errors(text)
    assert [d.code for d in diags] == [code], [f"{d.code}: {d.message}" for d in diags]
    (d,) = diags
    assert d.message and (d.message[0].islower() or d.message[0] == "`")
    assert not d.message.endswith(".")
    assert d.help, "every checker diagnostic says how to fix it"


def test_every_error_in_a_file_is_collected_in_source_order() -> None:
    text = ("schema cartpole\n"
            "const limit = 0.1\n"
            "let upright = abs(thetaa) < 12 deg\n"           # E0101
            "spec a = always[0, 2.5] (abs(x) < limt)\n"      # E0303, E0101
            "spec b = eventually[5, 2] x\n"                  # E0301, E0201
            "spec a = G (x < 12 deg)\n")                     # E0102, E0204
    assert codes(text) == ["E0101", "E0303", "E0101", "E0301", "E0201", "E0102", "E0204"]


def test_spans_point_at_the_smallest_offending_node() -> None:
    text = "schema cartpole\nspec s = G (abs(x) < 0.1 and abs(thetaa) < 12 deg)"
    (d,) = errors(text)
    assert (d.span.line, d.span.column, d.span.end_column) == (2, 34, 40)
    assert text.splitlines()[1][d.span.column - 1 : d.span.end_column - 1] == "thetaa"
    assert d.help == "did you mean `theta`?"
    (d,) = errors("schema cartpole\nspec s = G (x < 12 deg)")
    assert (d.span.column, d.span.end_column) == (17, 23)  # `12 deg`, not the comparison
    (d,) = errors("schema cartpole\nspec s = G[0s, 0.03s] (x < 1)")
    assert (d.code, d.span.column, d.span.end_column) == ("E0305", 16, 21)  # `0.03s`
    (d,) = errors("schema cartpole\nspec s = G[ 1 , -3 ] (x < 1)")
    assert (d.code, d.span.column, d.span.end_column) == ("E0302", 17, 19)  # `-3`
    (d,) = errors("schema cartpol\nspec s = G (x < 1)")
    assert (d.span.line, d.span.column, d.span.end_column) == (1, 8, 15)
    assert "did you mean `cartpole`?" in d.help


def test_unknown_schema_lists_the_available_ones() -> None:
    (d,) = errors("schema nosuch\nspec s = G (x < 1)")
    assert d.code == "E0403"
    for name in ("acc", "cartpole", "fetchreach", "mountaincar", "parking"):
        assert f"`{name}`" in d.help


def test_broken_schema_file_is_reported_and_its_names_stay_quiet(tmp_path: Path) -> None:
    (tmp_path / "bad.schema.toml").write_text('name = "bad"\nsignals = 3\n')
    (tmp_path / "a.stl").write_text("schema bad\nspec s = G (x < 1) and F (y > 2)\n")
    with pytest.raises(StlError) as info:
        load(tmp_path / "a.stl")
    assert [d.code for d in info.value.diagnostics] == ["E0401"]
    assert info.value.diagnostics[0].path == str(tmp_path / "bad.schema.toml")


def test_schema_is_found_beside_the_file_first(tmp_path: Path) -> None:
    (tmp_path / "cartpole.schema.toml").write_text(
        'name = "cartpole"\n[[signals]]\nname = "only"\n')
    (tmp_path / "a.stl").write_text("schema cartpole\nspec s = G (only < 1)\n")
    assert load(tmp_path / "a.stl").schema.names == ("only",)


def test_angle_literals_and_units() -> None:
    degrees = Schema.from_data({"name": "d", "signals": [
        {"name": "h", "unit": "deg"}, {"name": "r", "unit": "rad"}, {"name": "u"}]})
    assert codes("spec s = G (h < 12 deg)", degrees) == ["E0204"]
    assert codes("spec s = G (min(h, 3) + 1 deg < 12)", degrees) == ["E0204"]
    checked("spec s = G (h < 12 and r < 12 deg and u < 1 rad and 2 * r > -1 deg)", degrees)
    checked("spec s = G (abs(r) * 2 < 3 deg)", degrees)


def test_recursive_cycle_is_reported_once_however_long() -> None:
    n = 1500
    lets = "".join(f"let a{i} = a{(i + 1) % n} and x > 0\n" for i in range(n))
    assert codes(f"schema cartpole\n{lets}spec s = G a0") == ["E0103"]


def test_long_chains_of_lets_do_not_recurse() -> None:
    n = 1500
    lets = "let a0 = x > 0\n" + "".join(f"let a{i} = a{i - 1}\n" for i in range(1, n))
    program = checked(f"schema cartpole\n{lets}spec s = G a{n - 1}")
    assert program.spec().formula == Always(ast.UNBOUNDED,
                                                ast.Compare(">", ast.Name("x"), ast.Num(0.0)))


def test_inlining_limits() -> None:
    lets = "let a0 = x > 0\n" + "".join(f"let a{i} = not a{i - 1}\n" for i in range(1, 250))
    diags = errors(f"schema cartpole\n{lets}spec s = G a249")
    assert [d.code for d in diags] == ["E0105"] and "nested too deeply" in diags[0].message
    lets = "let a0 = x > 0\n" + "".join(f"let a{i} = a{i - 1} or a{i - 1}\n"
                                        for i in range(1, 40))
    diags = errors(f"schema cartpole\n{lets}spec s = G a39")
    assert [d.code for d in diags] == ["E0105"]
    assert f"{MAX_NODES:,}" in diags[0].help


def test_trees_built_by_code_with_reserved_names() -> None:
    file = ast.SpecFile((ast.SignalDecl("x", "float"),
                         ast.LetDecl("G", ast.Compare(">", ast.Name("x"), ast.Num(0.0))),
                         ast.SpecDecl("s", Always(None, ast.Name("G")))))
    with pytest.raises(StlError) as info:
        check(file)
    assert [d.code for d in info.value.diagnostics] == ["E0010"]


def test_load_reports_unreadable_files_as_oserror(tmp_path: Path) -> None:
    with pytest.raises(OSError):
        load(tmp_path / "missing.stl")


def test_load_refuses_huge_files_without_reading_them(tmp_path: Path) -> None:
    big = tmp_path / "big.stl"
    with big.open("wb") as f:
        f.truncate(10 * 1024 * 1024)  # sparse: 10 MB of zero bytes
    with pytest.raises(StlError) as info:
        load(big)
    (d,) = info.value.diagnostics
    assert d.code == "E0009" and "10,485,760 bytes" in d.message


def _schema_row(schema: Schema) -> str:
    signals = ", ".join(f"`{s.name}`" + (f" ({s.unit})" if s.unit else "")
                        for s in schema.signals)
    dt = "—" if schema.dt is None else f"{schema.dt:g}"
    return f"| `{schema.name}` | `{schema.env}` | {dt} | {signals} |"


def test_docs_table_of_shipped_schemas_matches_the_files() -> None:
    doc = (Path(__file__).resolve().parent.parent / "docs" / "schemas.md").read_text()
    for path in sorted(SPECS_DIR.glob("*.schema.toml")):
        row = _schema_row(Schema.load(path))
        assert row in doc, f"docs/schemas.md is stale; its row for {path.name} should be\n{row}"


def test_docs_python_example() -> None:
    schema = Schema.from_signals("mine", {"x": "float", "door": "bool"}, dt=0.1)
    program = check(parse("spec s = always[0s, 1s] (door -> x > 0)"), schema)
    formula = program.spec("s").formula
    assert has_op(formula, operators.ALWAYS)
    assert repr(formula.interval) == "Interval(lo=0, hi=10, seconds=False)"


# --------------------------------------------------------------------------------------------
# Any tree: a resolved program or diagnostics, never another exception
# --------------------------------------------------------------------------------------------

_PAGES = {p.stem for p in (Path(__file__).resolve().parent.parent / "docs" / "errors").glob(
    "*.md")}
_NAMES = st.sampled_from(["x", "theta", "door", "c", "half", "p", "q", "nope", "s0", "G"])
_BOUND = st.one_of(st.integers(-2, 6).map(float), st.sampled_from([0.5, 2.5, 0.02, 0.03]),
                   st.just(math.inf))
_INTERVALS = st.one_of(st.none(), st.builds(ast.Interval, _BOUND, _BOUND, st.booleans()))


def _trees() -> st.SearchStrategy[ast.Node]:
    leaves = st.one_of(
        st.builds(ast.Num, st.floats(-10, 10, allow_nan=False),
                  st.sampled_from([None, None, "deg", "rad"])),
        st.builds(ast.Name, _NAMES),
        st.builds(ast.BoolConst, st.booleans()),
    )

    def extend(kids: st.SearchStrategy[ast.Node]) -> st.SearchStrategy[ast.Node]:
        two = st.tuples(kids, kids)
        return st.one_of(
            st.builds(ast.Neg, kids), st.builds(ast.Not, kids), st.builds(Next, kids),
            st.builds(ast.BinOp, st.sampled_from(["+", "-", "*", "/"]), kids, kids),
            st.builds(ast.Compare, st.sampled_from(["<", "<=", ">", ">="]), kids, kids),
            st.builds(ast.Call, st.sampled_from(["abs", "min", "max"]),
                      st.lists(kids, min_size=0, max_size=3).map(tuple)),
            *(two.map(lambda ab, c=c: c(*ab)) for c in (ast.And, ast.Or, ast.Implies,
                                                         ast.Iff)),
            *(st.builds(c, _INTERVALS, kids) for c in (Always, Eventually,
                                                       Historically, Once)),
            *(st.builds(c, _INTERVALS, kids, kids) for c in (Until, Release,
                                                             Since)),
        )

    return st.recursive(leaves, extend, max_leaves=12)


_FILES = st.builds(
    lambda schema, signals, consts, lets, specs: ast.SpecFile(tuple(
        [*schema, *signals, *consts, *lets, *specs])),
    st.sampled_from([(), (ast.SchemaRef("cartpole"),), (ast.SchemaRef("nosuch"),)]),
    st.lists(st.builds(ast.SignalDecl, _NAMES, st.sampled_from(["float", "bool", "int"])),
             max_size=3),
    st.lists(st.builds(ast.ConstDecl, _NAMES, _trees()), max_size=2),
    st.lists(st.builds(ast.LetDecl, _NAMES, _trees()), max_size=2),
    st.lists(st.builds(ast.SpecDecl, _NAMES, _trees()), max_size=2),
)


@given(_FILES)
def test_any_tree_is_resolved_or_diagnosed(file: ast.SpecFile) -> None:
    try:
        program = check(file, search=(SPECS_DIR,))
    except StlError as exc:
        assert exc.diagnostics
        assert {d.code for d in exc.diagnostics} <= _PAGES
        return
    assert_resolved(program)
    assert list(program.specs) == [d.name for d in file.specs]


def _well_typed() -> st.SearchStrategy[ast.Node]:
    signals = st.sampled_from(["x", "x_dot", "theta", "theta_dot"]).map(ast.Name)
    numbers = st.recursive(
        st.one_of(signals, st.builds(ast.Num, st.floats(-5, 5, allow_nan=False))),
        lambda kids: st.one_of(
            st.builds(ast.Neg, kids),
            st.builds(ast.BinOp, st.sampled_from(["+", "-", "*", "/"]), kids, kids),
            st.builds(lambda a: ast.Call("abs", (a,)), kids),
            st.builds(ast.Call, st.sampled_from(["min", "max"]),
                      st.lists(kids, min_size=2, max_size=3).map(tuple)),
        ), max_leaves=4)
    steps = st.builds(lambda lo, width: ast.Interval(lo, lo + width),
                      st.integers(0, 5), st.one_of(st.integers(0, 5), st.just(math.inf)))
    def in_seconds(k: int) -> float:  # what a user writes: `1.38s`, not 69 * 0.02
        return float(Decimal(k) * Decimal("0.02"))

    seconds = st.builds(lambda lo, width: ast.Interval(in_seconds(lo), in_seconds(lo + width),
                                                       True),
                        st.integers(0, 200), st.integers(0, 200))
    intervals = st.one_of(st.none(), steps, seconds)
    atoms = st.one_of(st.builds(ast.BoolConst, st.booleans()),
                      st.builds(ast.Compare, st.sampled_from(["<", "<=", ">", ">="]),
                                numbers, numbers))
    return st.recursive(atoms, lambda kids: st.one_of(
        st.builds(ast.Not, kids), st.builds(Next, kids),
        *(st.builds(c, kids, kids) for c in (ast.And, ast.Or, ast.Implies, ast.Iff)),
        *(st.builds(c, intervals, kids) for c in (Always, Eventually,
                                                  Historically, Once)),
        *(st.builds(c, intervals, kids, kids) for c in (Until, Release, Since)),
    ), max_leaves=8)


@given(_well_typed())
def test_well_typed_trees_check_and_resolve(formula: ast.Node) -> None:
    file = ast.SpecFile((ast.SchemaRef("cartpole"), ast.SpecDecl("s", formula)))
    program = check(file, search=(SPECS_DIR,))
    assert_resolved(program)
    # Resolution changes only intervals: without any, the tree comes back as it went in.
    if not any(isinstance(n, ast.Temporal | ast.BinaryTemporal) for n in walk(formula)):
        assert program.spec().formula == formula


# --------------------------------------------------------------------------------------------
# Dense time (`dense=True`, issue 23): intervals in seconds, `next` refused
# --------------------------------------------------------------------------------------------


def _dense(text: str, schema: Schema | None = None) -> Program:
    return check(parse(text, "d.stl"), schema, source=Source("d.stl", text),
                 search=(SPECS_DIR,), dense=True)


def _dense_codes(text: str) -> list[str]:
    try:
        _dense(text)
    except StlError as exc:
        return [d.code for d in exc.diagnostics]
    return []


def test_dense_seconds_are_used_as_written_without_dt() -> None:
    program = _dense("signal x: float\nspec s = always[0.25s, 1.5s] (x < 1) "
                     "and (x > 0) until[2s, inf] (x > 1) and eventually (x > 0)")
    intervals = [n.interval for n in walk(program.spec("s").formula)
                 if isinstance(n, ast.Temporal | ast.BinaryTemporal)]
    assert sorted(intervals, key=lambda i: (i.lo, i.hi)) == [
        ast.Interval(0.0, math.inf, True), ast.Interval(0.25, 1.5, True),
        ast.Interval(2.0, math.inf, True)]
    assert all(isinstance(i.lo, float) for i in intervals if i is not None)


def test_dense_steps_are_times_dt_and_seconds_need_not_be_whole_steps() -> None:
    # cartpole has dt = 0.02: 5 steps are 0.1 s, and 0.03 s (1.5 steps, E0305 in discrete
    # time) is fine in dense time
    f = _dense("schema cartpole\nspec s = always[0, 5] (abs(x) < 1) and "
               "eventually[0s, 0.03s] (x > 0)").spec("s").formula
    assert isinstance(f, ast.And)
    assert isinstance(f.left, ast.Temporal) and isinstance(f.right, ast.Temporal)
    assert f.left.interval == ast.Interval(0.0, 5 * 0.02, True)
    assert f.right.interval == ast.Interval(0.0, 0.03, True)
    assert codes("schema cartpole\nspec s = eventually[0s, 0.03s] (x > 0)") == ["E0305"]


def test_dense_steps_without_dt_are_e0309_at_the_interval() -> None:
    text = "signal x: float\nspec s = always[0, 5] (x < 1)"
    with pytest.raises(StlError) as info:
        _dense(text)
    (d,) = info.value.diagnostics
    assert d.code == "E0309" and text[d.span.start:d.span.end] == "[0, 5]"
    assert "`[0s, 2.5s]`" in d.help
    # bounds of 0 and inf mean the same in steps and in seconds
    assert _dense_codes("signal x: float\nspec s = always[0, inf] (x < 1) and "
                        "historically[0, 0] (x < 1)") == []


def test_next_in_dense_time_is_e0308_at_its_keyword_everywhere() -> None:
    text = ("signal x: float\nlet up = next (x > 0)\nspec a = always (x < 0 -> up)\n"
            "spec b = X x > 1\nspec c = always[0s, 1s] (X (x > 0))")
    with pytest.raises(StlError) as info:
        _dense(text)
    found = [(d.code, text[d.span.start:d.span.end]) for d in info.value.diagnostics]
    assert found == [("E0308", "next"), ("E0308", "X"), ("E0308", "X")]
    assert check(parse("signal x: float\nspec b = X x > 1")).spec("b")  # discrete keeps it


def test_dense_mode_keeps_the_other_interval_errors() -> None:
    assert _dense_codes("signal x: float\nspec s = always[2s, 1s] (x < 1)") == ["E0301"]
    assert _dense_codes("signal x: float\nspec s = always[-1s, 1s] (x < 1)") == ["E0302"]
    assert _dense_codes("signal x: float\nspec s = always[inf, inf] (x < 1)") == ["E0306"]


def test_discrete_checking_is_unchanged_by_the_dense_option() -> None:
    text = "signal x: float\nspec s = always[0s, 1s] (x < 1)"
    assert codes(text) == ["E0304"]
    assert check(parse("schema cartpole\nspec s = always[0s, 0.1s] (x < 1)"),
                 search=(SPECS_DIR,), dense=False).spec("s").formula.interval == \
        ast.Interval(0, 5, False)


def test_load_takes_dense(tmp_path: Path) -> None:
    path = tmp_path / "a.stl"
    path.write_text("signal x: float\nspec s = always[0s, 1s] (x < 1)\n", encoding="utf-8")
    assert load(path, dense=True).spec("s").formula.interval == ast.Interval(0.0, 1.0, True)
    with pytest.raises(StlError):
        load(path)


def test_a_dense_spec_is_refused_by_the_discrete_kernels() -> None:
    import numpy as np

    import stlc
    from stlc.lower import DenseSpecError, lower_spec

    spec = _dense("signal x: float\nspec s = always[0s, 1s] (x < 1)").spec("s")
    with pytest.raises(DenseSpecError, match="checked for dense time"):
        lower_spec(spec)
    assert issubclass(DenseSpecError, ValueError)
    kernel = stlc.compile(spec)  # evaluates it with sample times only
    trace = {"x": np.array([0.5, 2.0])}
    with pytest.raises(ValueError, match="dense time"):
        kernel(trace)
    assert kernel(trace, time=np.array([0.0, 1.5])) == 0.5
