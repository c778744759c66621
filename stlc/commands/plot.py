"""`stlc plot FILE --trace TRACE -o OUT [--spec NAME] [--force]`.

What goes in: a `.stl` file, the spec to draw (`--spec` may be left out when the file holds
one spec) and a recorded trace (CSV or `.npz`, as for `stlc eval`; `-` reads CSV from
standard input).
What comes out: OUT, a PNG (or SVG, PDF: by its suffix) of the signals the spec reads with
its thresholds, the spec's robustness over time and its top-level sub-formulas', the
violated steps shaded and the critical step marked (`stlc.plot`). OUT is published with
`stlc.files.publish`, as `stlc compile -o` does: never over an existing file without
`--force`, and never over anything but a regular file.
Needs matplotlib: without it, `error: ... pip install 'stlc[plot]'` and exit 2.
Exit status: 0 written, 1 the spec file or the trace has errors, 2 usage or I/O.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from stlc.commands.common import (
    STDIN_NAME,
    IOStreams,
    cannot_read,
    folder_missing,
    load_specs,
    report_errors,
)
from stlc.diagnostics import StlError, printable
from stlc.exitcodes import EXIT_OK, EXIT_USAGE
from stlc.explain import signal_names
from stlc.files import OutputError
from stlc.traces import read_csv, read_trace

PIP = "pip install 'stlc[plot]'"
"""The line that installs what `stlc plot` needs."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="the `.stl` file")
    parser.add_argument("--trace", required=True, metavar="TRACE",
                        help="a `.csv` or `.npz` trace, as for `stlc eval`; `-` reads CSV "
                             "from stdin")
    parser.add_argument("--spec", metavar="NAME",
                        help="the spec to draw (needed when the file holds several)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT",
                        help="the image to write: .png, .svg or .pdf")
    parser.add_argument("--force", action="store_true", help="overwrite an existing OUT")


def run(args: argparse.Namespace, io: IOStreams) -> int:
    try:
        from stlc import plot
    except ModuleNotFoundError as exc:
        if (exc.name or "").split(".")[0] != "matplotlib":
            raise
        io.err.write(f"error: `stlc plot` needs `matplotlib`, which is not installed: {PIP}\n")
        return EXIT_USAGE
    if Path(args.output).suffix.lower() not in plot.FORMATS:
        io.err.write(f"error: `{printable(args.output)}`: `stlc plot` writes .png, .svg or "
                     ".pdf, chosen by the suffix\n")
        return EXIT_USAGE
    if folder_missing(io, args.output):
        return EXIT_USAGE
    specs = load_specs(args.file, args.spec, io, all_when_several=False,
                       command="plot")
    if isinstance(specs, int):
        return specs
    spec = specs[0]
    needed = set(spec.schema.names) & set(signal_names(spec.formula))
    try:
        if args.trace == "-":
            trace = read_csv(io.stdin, STDIN_NAME, spec.schema, needed)
        else:
            trace = read_trace(args.trace, spec.schema, needed)
    except OSError as exc:
        return cannot_read(io, args.trace, exc)
    except StlError as exc:
        return report_errors(io, exc)
    fig = plot.figure(spec, trace.columns)
    try:
        out = plot.save(fig, args.output, overwrite=args.force)
    except (OutputError, ValueError) as exc:
        io.err.write(f"error: {printable(str(exc))}\n")
        return EXIT_USAGE
    io.err.write(f"wrote {printable(str(out))} (spec `{spec.name}`, {trace.steps} steps)\n")
    return EXIT_OK
