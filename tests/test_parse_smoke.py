"""Smoke tests of the foundation: the shipped specs parse and the schemas load."""

from pathlib import Path

import pytest

from stlc import StlError, parse
from stlc.schema import Schema, shipped_specs_dir

SPECS = sorted(shipped_specs_dir().glob("*.stl"))
SCHEMAS = sorted(shipped_specs_dir().glob("*.schema.toml"))


def test_the_five_tasks_are_shipped() -> None:
    names = {p.stem for p in SPECS}
    assert {"cartpole", "mountaincar", "fetchreach", "acc", "parking"} <= names
    assert {p.name.removesuffix(".schema.toml") for p in SCHEMAS} >= names


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.stem)
def test_shipped_spec_parses(path: Path) -> None:
    file = parse(path.read_text(), str(path))
    assert file.specs, "a shipped spec file holds at least one spec"


@pytest.mark.parametrize("path", SCHEMAS, ids=lambda p: p.name)
def test_shipped_schema_loads(path: Path) -> None:
    schema = Schema.load(path)
    assert schema.name == path.name.removesuffix(".schema.toml")
    assert all(s.source is not None for s in schema.signals)


def test_syntax_error_is_a_diagnostic_not_a_traceback() -> None:
    with pytest.raises(StlError) as info:
        parse("spec a = x && y", "a.stl")
    (d,) = info.value.diagnostics
    assert (d.code, d.path, d.span.line, d.span.column) == ("E0002", "a.stl", 1, 12)


def test_a_long_source_line_is_cut_around_the_caret() -> None:
    from stlc.diagnostics import render_text

    text = "spec a = " + "x + " * 5000 + "y &&& z"
    with pytest.raises(StlError) as info:
        parse(text, "long.stl")
    rendered = render_text(info.value.diagnostics, info.value.sources)
    lines = rendered.splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.startswith("1 |"))
    source_line, caret_line = lines[at], lines[at + 1]
    assert len(source_line) < 200
    assert "&&" in source_line
    caret_col = caret_line.index("^")
    assert source_line[caret_col : caret_col + 2] == "&&"


def test_shipped_specs_are_in_canonical_form() -> None:
    from stlc.cli import main

    assert main(["fmt", "--check", *map(str, SPECS)]) == 0
