"""The checker's first pass: settle which schema a file is checked against.

What goes in: the `SpecFile`; the `Schema` the caller gives (the CLI's `--schema`), if any; a
`SchemaSearch`, which reads the schema a `schema NAME` line names (this pass reads no file);
the `Report` to add diagnostics to.
What comes out: a `SettledSchema`: the schema named or given, else one made of the file's
inline `signal` lines (named after the file), with whether loading a named schema failed.
The `signal` lines are checked here against a named schema (they must agree) and for their
types (E0206); a second `schema` line, a schema that cannot be found or read, and a file
naming another schema than the one given are E0403/E0406 (a bad schema file brings its own
E0401/E0402).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import PurePath

from stlc import ast
from stlc.ast import Span
from stlc.checker_report import Report, listing
from stlc.diagnostics import StlError
from stlc.schema import IDENTIFIER, Schema, SchemaSearch, Signal


@dataclass(frozen=True, slots=True)
class SettledSchema:
    schema: Schema
    """What the file's names and intervals are checked against (trace columns in its order)."""
    named: Schema | None
    """The schema given or named by `schema NAME`; None for inline signals only."""
    failed: bool
    """The schema could not be loaded: unknown names are its fault, not reported again."""


def settle_schema(file: ast.SpecFile, given: Schema | None, search: SchemaSearch,
                  report: Report) -> SettledSchema:
    refs = [d for d in file.decls if isinstance(d, ast.SchemaRef)]
    for extra in refs[1:]:
        report.error("E0406", "the schema is named more than once", _tail(extra.span, extra.name),
                     label="second `schema` line",
                     notes=[f"the first names `{refs[0].name}` at {_where(refs[0].span)}"],
                     help="a file has one schema; keep one `schema` line")
    named: Schema | None = None
    failed = False
    if given is not None:
        named = given
        if refs and refs[0].name != given.name:
            failed = True  # its names are the file's schema's, not these
            report.error("E0406", f"this file names schema `{refs[0].name}`, but it is being "
                         f"checked against schema `{given.name}`",
                         _tail(refs[0].span, refs[0].name), label="named here",
                         help=f"check it against `{refs[0].name}` (drop `--schema`), or "
                              "remove this line")
    elif refs:
        named = _load_named(refs[0], search, report)
        failed = named is None
    inline = _check_inline_signals(file, named, report)
    if named is not None:
        return SettledSchema(named, named, failed)
    stem = PurePath(report.path).stem
    name = stem if IDENTIFIER.match(stem) else "inline"
    return SettledSchema(Schema(name, tuple(inline)), None, failed)


def _load_named(ref: ast.SchemaRef, search: SchemaSearch, report: Report) -> Schema | None:
    span = _tail(ref.span, ref.name)
    try:
        found = search.load(ref.name)
    except StlError as exc:  # the schema file's own problems (E0401, E0402)
        report.extend(exc)
        return None
    if found is None:
        names = search.names()
        close = difflib.get_close_matches(ref.name, names, n=1)
        listed = ", ".join(f"`{n}`" for n in names) or "none"
        help = (f"did you mean `{close[0]}`? " if close else "") + f"available: {listed}"
        where = " and ".join(
            [*(f"`{p}`" for p in search.folders), "the shipped specs"])
        report.error("E0403", f"unknown schema `{ref.name}`", span,
                     label=f"no `{ref.name}.schema.toml` found",
                     notes=[f"looked in {where}"], help=help,
                     fixes=report.replace(span, close[0]) if close else [])
    return found


def _check_inline_signals(file: ast.SpecFile, named: Schema | None,
                          report: Report) -> list[Signal]:
    """Validate `signal` lines; return the signals an inline-only schema holds."""
    signals: list[Signal] = []
    seen: dict[str, ast.SignalDecl] = {}
    for decl in file.decls:
        if not isinstance(decl, ast.SignalDecl):
            continue
        type_span = _tail(decl.span, decl.type)
        valid = decl.type in ("float", "bool")
        if not valid:
            close = difflib.get_close_matches(decl.type, ["float", "bool"], n=1, cutoff=0.5)
            report.error("E0206", f"unknown signal type `{decl.type}`", type_span,
                         label="not a signal type",
                         help=(f"did you mean `{close[0]}`? " if close else "")
                         + "a signal is `float` (a real number) or `bool`",
                         fixes=report.replace(type_span, close[0]) if close else [])
        if decl.name in seen:
            continue  # reported as a duplicate by `checker_names.bind_names`
        seen[decl.name] = decl
        if named is not None:
            if decl.name not in named:
                close = difflib.get_close_matches(decl.name, named.names, n=1)
                report.error("E0404", f"signal `{decl.name}` is not in schema `{named.name}`",
                             decl.name_span, label="not in the schema",
                             help=(f"did you mean `{close[0]}`? " if close else "")
                             + f"schema `{named.name}` has {listing(named.names)}",
                             fixes=report.replace(decl.name_span, close[0]) if close else [])
            elif valid and named[decl.name].type != decl.type:
                theirs = named[decl.name].type
                report.error("E0405", f"signal `{decl.name}` is `{decl.type}` here but "
                             f"`{theirs}` in schema `{named.name}`", type_span,
                             label=f"schema `{named.name}` says `{theirs}`",
                             help=f"write `signal {decl.name}: {theirs}`, or drop the line: "
                                  "the schema already declares it",
                             fixes=report.replace(type_span, theirs))
        elif valid:
            signals.append(Signal(decl.name, decl.type))
    return signals


def _where(span: Span) -> str:
    return f"line {span.line}" if span.line else "elsewhere"


def _tail(span: Span, text: str) -> Span:
    """The span of `text` where it ends `span` (a declaration's last token)."""
    if span.line == 0:
        return span
    n = len(text)
    return Span(span.end - n, span.end, span.end_line, span.end_column - n, span.end_line,
                span.end_column)
