"""The spec files the benchmarks and docs/results.md evaluate (`benchmarks/**/*.stl`) stay valid:
each checks against its schema with `stlc check` and names at least one spec."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from stlc.cli import IOStreams, main

ROOT = Path(__file__).resolve().parent.parent
SPEC_FILES = sorted((ROOT / "benchmarks").glob("**/*.stl"))


def test_there_are_benchmark_specs() -> None:
    assert SPEC_FILES, "benchmarks/ ships .stl files that docs/results.md evaluates"


@pytest.mark.parametrize("path", SPEC_FILES, ids=lambda p: p.name)
def test_benchmark_spec_checks(path: Path) -> None:
    out, err = io.StringIO(), io.StringIO()
    assert main(["check", str(path)], IOStreams(out, err)) == 0, err.getvalue()
    assert " ok (" in out.getvalue() and "0 specs" not in out.getvalue()
