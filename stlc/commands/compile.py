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

from stlc.checker import load
from stlc.cli import EXIT_ERRORS, EXIT_OK, EXIT_USAGE, IOStreams
from stlc.codegen import generate
from stlc.diagnostics import StlError, printable, render_text
from stlc.files import OutputError, publish_text
from stlc.program import Program, Spec


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="the `.stl` file")
    parser.add_argument("--spec", metavar="NAME",
                        help="the spec to compile (needed when the file holds several)")
    parser.add_argument("--backend", choices=("numpy", "torch"), default="numpy",
                        help="what the generated module computes with (default: numpy)")
    parser.add_argument("--smooth", type=float, metavar="TAU",
                        help="log-sum-exp soft min/max at this temperature (an approximation)")
    parser.add_argument("-o", "--output", metavar="OUT",
                        help="write the module here instead of stdout")
    parser.add_argument("--force", action="store_true", help="overwrite an existing OUT")


def load_program(path: str, io: IOStreams) -> Program | int:
    """The checked program, or the exit status after reporting why there is none."""
    try:
        return load(path)
    except OSError as exc:
        io.err.write(f"error: cannot read `{printable(path)}`: {exc.strerror or exc}\n")
        return EXIT_USAGE
    except StlError as exc:
        io.err.write(render_text(exc.diagnostics, exc.sources, colour=io.colour()))
        return EXIT_ERRORS


def load_specs(path: str, name: str | None, io: IOStreams,
               *, all_when_several: bool) -> list[Spec] | int:
    """`load_program` then `pick_specs`: the specs to work on, or the exit status."""
    program = load_program(path, io)
    if isinstance(program, int):
        return program
    return pick_specs(program, name, path, io, all_when_several=all_when_several)


def pick_specs(program: Program, name: str | None, path: str, io: IOStreams,
               *, all_when_several: bool) -> list[Spec] | int:
    """`--spec NAME`'s spec, the only spec, or (if allowed) all of them; else report."""
    names = ", ".join(f"`{n}`" for n in program.specs)
    if name is not None:
        if name not in program.specs:
            io.err.write(f"error: `{printable(path)}` has no spec `{printable(name)}` "
                         f"(it has {names or 'none'})\n")
            return EXIT_USAGE
        return [program.specs[name]]
    if not program.specs:
        io.err.write(f"error: `{printable(path)}` holds no spec\n")
        return EXIT_USAGE
    if len(program.specs) > 1 and not all_when_several:
        io.err.write(f"error: `{printable(path)}` holds several specs ({names}); "
                     "pick one with --spec\n")
        return EXIT_USAGE
    return list(program.specs.values())


def run(args: argparse.Namespace, io: IOStreams) -> int:
    if args.smooth is not None and not 0 < args.smooth < float("inf"):
        io.err.write(f"error: --smooth must be a positive temperature, not {args.smooth}\n")
        return EXIT_USAGE
    specs = load_specs(args.file, args.spec, io, all_when_several=False)
    if isinstance(specs, int):
        return specs
    text = generate(specs[0], args.backend, smooth=args.smooth)
    if args.output is None:
        io.out.write(text)
        return EXIT_OK
    try:
        out = publish_text(args.output, text, overwrite=args.force,
                           hint="pass --force to overwrite it")
    except OutputError as exc:
        io.err.write(f"error: {printable(str(exc))}\n")
        return EXIT_USAGE
    io.err.write(f"wrote {printable(str(out))} (spec `{specs[0].name}`, {args.backend})\n")
    return EXIT_OK
