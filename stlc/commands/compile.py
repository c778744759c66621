"""`stlc compile FILE [--spec NAME] [--backend numpy|torch] [--smooth TAU] [-o OUT] [--force]`.

What goes in: a `.stl` file and the spec to compile (`--spec` may be left out when the file
holds one spec).
What comes out: a standalone Python module (`stlc.codegen`) depending only on numpy or torch,
on stdout or in `-o OUT`. OUT is published with `stlc.files.publish_text`: written to a hidden
temporary file beside it and then linked or renamed into place, so it is never half-written;
it gets the mode `0666` less the umask, as any new file. Without `--force` nothing that exists
is replaced (a dangling symbolic link included; of two concurrent runs exactly one wins), and
even with `--force` only a regular file is: a device, a FIFO, a folder or a symbolic link at
OUT is refused.
Exit status: 0 written, 1 the spec file has errors, 2 usage or I/O.
"""

from __future__ import annotations

import argparse

from stlc.codegen import BACKENDS, generate
from stlc.commands.common import IOStreams, folder_missing, load_specs
from stlc.diagnostics import printable
from stlc.exitcodes import EXIT_OK, EXIT_USAGE
from stlc.files import OutputError, publish_text


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="the `.stl` file")
    parser.add_argument("--spec", metavar="NAME",
                        help="the spec to compile (needed when the file holds several)")
    parser.add_argument("--backend", choices=BACKENDS, default="numpy",
                        help="what the generated module computes with (default: numpy)")
    parser.add_argument("--smooth", type=float, metavar="TAU",
                        help="log-sum-exp soft min/max at this temperature (an approximation)")
    parser.add_argument("-o", "--output", metavar="OUT",
                        help="write the module here instead of stdout")
    parser.add_argument("--force", action="store_true", help="overwrite an existing OUT")


def run(args: argparse.Namespace, io: IOStreams) -> int:
    if args.smooth is not None and not 0 < args.smooth < float("inf"):
        io.err.write(f"error: --smooth must be a positive temperature, not {args.smooth}\n")
        return EXIT_USAGE
    specs = load_specs(args.file, args.spec, io, all_when_several=False,
                       command="compile")
    if isinstance(specs, int):
        return specs
    text = generate(specs[0], args.backend, smooth=args.smooth)
    if args.output is None:
        io.out.write(text)
        return EXIT_OK
    if folder_missing(io, args.output):
        return EXIT_USAGE
    try:
        out = publish_text(args.output, text, overwrite=args.force,
                           hint="pass --force to overwrite it")
    except OutputError as exc:
        io.err.write(f"error: {printable(str(exc))}\n")
        return EXIT_USAGE
    io.err.write(f"wrote {printable(str(out))} (spec `{specs[0].name}`, {args.backend})\n")
    return EXIT_OK
