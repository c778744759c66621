"""`stlc check FILE... [--schema NAME|PATH] [--format text|json|github] [--dense]
[--stdin-filename NAME]`.

What goes in: `.stl` paths (`-` reads standard input, reported as `--stdin-filename NAME`, or
`<stdin>`; its `schema NAME` is looked up beside NAME, or in the working folder), optionally a
schema to check them against (a shipped name such as `cartpole`, or a `.schema.toml` path);
`--dense` checks them for dense time (`stlc.check(..., dense=True)`), as `stlc eval
--interpolation` loads them.
What comes out: on stdout, one `path: ok (...)` line per clean file (text), one JSON list of
every diagnostic of the run (`--format json`, see `stlc.diagnostics.to_json`), or one GitHub
Actions annotation per diagnostic (`--format github`, `stlc.diagnostics.render_github`); on
stderr, with `text`, the diagnostics rendered as text (colour as `--color` says), a
`path: N errors` line per failing file and a pointer to `stlc explain`. A file that cannot be
read at all is not a diagnostic: it gets an `error: cannot read ...` line on stderr in every
format.
Exit status: 0 every file is clean, 1 some file has errors, 2 usage or I/O (a file or the
`--schema` cannot be read), the larger when both happen; every file is checked either way.
"""

from __future__ import annotations

import argparse
import difflib
from pathlib import Path

from stlc.commands.common import STDIN_NAME, IOStreams, cannot_read, read_input, report_errors
from stlc.diagnostics import Diagnostic, Source, StlError, printable, render_github, render_json
from stlc.exitcodes import EXIT_ERRORS, EXIT_OK, EXIT_USAGE
from stlc.loader import load_bytes
from stlc.program import Program
from stlc.schema import Schema, available_schemas, find_schema


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="`.stl` files to check; `-` reads standard input")
    parser.add_argument(
        "--schema", metavar="NAME|PATH",
        help="check against this schema: a shipped name (`cartpole`) or a `.schema.toml` path; "
             "a file that names a schema itself must name this one")
    parser.add_argument("--format", choices=("text", "json", "github"), default="text",
                        help="`json` prints every diagnostic as one JSON list on stdout; "
                             "`github` prints GitHub Actions annotations (`::error ...`)")
    parser.add_argument("--dense", action="store_true",
                        help="check for dense time, as `stlc eval --interpolation` does: "
                             "intervals in seconds need no `dt`, steps do, `next` is refused")
    parser.add_argument("--stdin-filename", metavar="NAME",
                        help="the name to report standard input (`-`) under; its "
                             "`schema NAME` is looked up beside it")


def run(args: argparse.Namespace, io: IOStreams) -> int:
    diagnostics: list[Diagnostic] = []
    sources: list[Source] = []
    status = EXIT_OK
    if args.files.count("-") > 1:
        io.err.write("error: standard input (`-`) can be read only once\n")
        return EXIT_USAGE

    def report(error: StlError) -> None:
        diagnostics.extend(error.diagnostics)
        sources.extend(error.sources)
        if args.format == "text":
            report_errors(io, error)

    def finish(found: list[Diagnostic]) -> None:
        if args.format == "json":
            io.out.write(render_json(found) + "\n")
        elif args.format == "github":
            io.out.write(render_github(found))

    schema: Schema | None = None
    if args.schema is not None:
        try:
            schema = _schema_argument(args.schema)
        except _UsageError as exc:
            io.err.write(f"error: {exc}\n")
            return EXIT_USAGE
        except StlError as exc:
            report(exc)
            finish(diagnostics)
            unreadable = any(d.code == "E0402" for d in exc.diagnostics)
            return EXIT_USAGE if unreadable else EXIT_ERRORS

    for path in args.files:
        given = (args.stdin_filename or STDIN_NAME) if path == "-" else path
        shown = printable(given)
        try:
            data, name = read_input(path, args.stdin_filename, io)
            search = (Path(name).parent if path != "-" or args.stdin_filename else Path("."),)
            program = load_bytes(data, name, schema, search=search, dense=args.dense)
        except OSError as exc:
            status = max(status, cannot_read(io, given, exc))
            continue
        except StlError as exc:
            report(exc)
            if args.format == "text":
                n = len(exc.diagnostics)
                io.err.write(f"{shown}: {n} error{'s' if n != 1 else ''}\n\n")
            status = max(status, EXIT_ERRORS)
            continue
        if args.format == "text":
            io.out.write(f"{shown}: ok ({_summary(program)})\n")

    if args.format != "text":
        finish(diagnostics)
    elif diagnostics:
        codes = sorted({d.code for d in diagnostics})
        if len(codes) == 1:
            io.err.write(f"for more information about this error, try `stlc explain {codes[0]}`\n")
        else:
            io.err.write("for more information about an error, try `stlc explain CODE` "
                         f"({', '.join(codes)})\n")
    return status


class _UsageError(Exception):
    pass


def _schema_argument(value: str) -> Schema:
    """`--schema`: a path when it looks like one, else a schema name."""
    if "/" in value or "\\" in value or value.endswith(".toml"):
        if not Path(value).is_file():
            raise _UsageError(f"no schema file `{printable(value)}`")
        return Schema.load(value)
    found = find_schema(value, (Path("."),))
    if found is None:
        names = available_schemas((Path("."),))
        close = difflib.get_close_matches(value, names, n=1)
        hint = f"; did you mean `{close[0]}`?" if close else ""
        raise _UsageError(f"unknown schema `{printable(value)}`{hint} "
                          f"(available: {', '.join(names)})")
    return Schema.load(found)


def _summary(program: Program) -> str:
    n = len(program.specs)
    specs = f"{n} spec{'s' if n != 1 else ''}"
    if program.schema.path:
        return f"{specs}, schema {program.schema.name}"
    k = len(program.schema.signals)
    return f"{specs}, {k} inline signal{'s' if k != 1 else ''}"
