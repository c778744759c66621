"""Check a parsed `.stl` file against its signal schema and resolve it for the compiler.

What goes in: a `SpecFile` from `stlc.parser`; optionally a `Schema` (what `--schema` names),
the `Source` the file was parsed from (so diagnostics can quote it) and folders to search for
the file's `schema NAME` before the shipped specs.
What comes out: a `stlc.program.Program` whose specs are resolved as `stlc.program` documents
(`let`s inlined, `const`s folded to base-unit `Num`s, intervals in integer steps, or in
seconds with `dense=True`, every `Name` a signal of the schema), or one `StlError` carrying
every diagnostic found in the file.

This module is the entry point; each pass is its own module, run in this order, each adding
its diagnostics to one `Report` (`stlc.checker_report`) and none raising:

    (1) checker_schema.settle_schema    the file's schema: named, inline, given, or a mix that
                                        must agree (read by `stlc.schema.SchemaSearch`)
    (2) checker_names.bind_names        every declared name bound, duplicates found
    (3) checker_names.dependency_order  `const`s and `let`s after what they use; cycles
    (4) checker_types.check_bodies      each const, let and spec body typed once, bottom-up
                                        (units: checker_units, intervals: checker_intervals,
                                        const values: checker_fold, parameters'
                                        ranges and uses: checker_params)
    (5) checker_params.spec_params      each parameter's polarity in each spec, and the uses
                                        robustness is not monotone in (E0601-E0606)

Reading, decoding and parsing a file before this pass is `stlc.loader`'s job (`stlc.load`); the
checker sees only the tree, reads no file (a `schema NAME` line is read by `stlc.schema`), and
takes the reserved words and the nesting limit from `stlc.syntax`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from stlc import ast
from stlc.checker_intervals import MAX_STEPS, Intervals
from stlc.checker_names import bind_names, dependency_order
from stlc.checker_params import ParamRanges, spec_params
from stlc.checker_report import Report
from stlc.checker_schema import settle_schema
from stlc.checker_types import MAX_NODES, check_bodies
from stlc.diagnostics import Source
from stlc.program import Program, Spec
from stlc.schema import Schema, SchemaSearch

__all__ = ["MAX_NODES", "MAX_STEPS", "check"]


def check(
    file: ast.SpecFile,
    schema: Schema | None = None,
    *,
    source: Source | None = None,
    search: Sequence[Path] = (),
    dense: bool = False,
) -> Program:
    """Check `file` and resolve its specs; raise `StlError` with every problem found.

    `schema` (the CLI's `--schema`) is used instead of loading the file's `schema NAME`; when
    the file names one too, the names must match. `search` is where `schema NAME` looks for
    `NAME.schema.toml` before the shipped specs.

    `dense=True` resolves the specs for dense time (timestamped traces, `stlc.dense`): every
    interval is `Interval(lo_s, hi_s, seconds=True)` in seconds, bounds written in seconds as
    they are (no `dt` needed) and bounds in steps times the schema's `dt` (E0309 without
    one); `next` is E0308. Such a spec is evaluated with sample times only (`stlc.dense`,
    `kernel(trace, time=ts)`): the discrete kernels refuse it. A file whose schema declares an
    `interpolation` (a schema of timestamped signals) is checked for dense time whatever
    `dense` says, and so is, when read by `stlc.load`, a file whose opening comments hold
    `# stlc: dense` (`stlc.source.dense_pragma`); `Program.dense` says which it was.

    >>> from stlc import parse
    >>> program = check(parse("signal x: float\\nspec s = always[0, 5] (x < 1)"))
    >>> program.spec("s").formula.interval
    Interval(lo=0, hi=5, seconds=False)
    >>> dense = check(parse("signal x: float\\nspec s = always[0s, 2.5s] (x < 1)"), dense=True)
    >>> dense.spec("s").formula.interval
    Interval(lo=0.0, hi=2.5, seconds=True)
    """
    report = Report(source)
    settled = settle_schema(file, schema, SchemaSearch.of(search), report)  # (1)
    dense = dense or settled.schema.interpolation is not None
    scope = bind_names(file, settled, report)  # (2)
    order, cyclic = dependency_order(scope, report)  # (3)
    params = ParamRanges(scope.params(), Intervals(settled, report, dense=dense), report, dense)
    resolved = check_bodies(file, settled, scope, order, cyclic, report, dense=dense,
                            params=params)  # (4)
    polarities = {decl.name: spec_params(formula, params) for decl, formula in resolved} \
        if params.decls else {}  # (5)
    if not file.specs:
        report.error("E0104", "no spec in this file", label="",
                     help="add one, e.g. `spec safe = always (x < 1)`; `let` and `const` "
                          "only name parts of specs")
    report.raise_if_any()
    specs = {decl.name: Spec(decl.name, formula, settled.schema, decl.span, source,
                             polarities.get(decl.name, ()))
             for decl, formula in resolved}
    return Program(settled.schema, specs, source, dense)
