"""`stlc fmt FILE... [--check | --write] [--stdin-filename NAME]`.

What goes in: `.stl` paths (`-` reads standard input, reported as `--stdin-filename NAME`, or
`<stdin>`).
What comes out: by default the canonical form of each file on stdout (see `stlc.fmt`; with
several files, each preceded by a `# ==> PATH <==` comment line); with `--check`, nothing on
stdout and `would reformat PATH` on stderr for each file that is not canonical; with
`--write`, each file that is not canonical rewritten in place and `reformatted PATH` on
stderr. A rewrite goes through `stlc.files.publish` (a temporary file beside it, then one
rename: readers see the old file or the new, never half), keeps the file's permission bits,
and writes through a symbolic link to the file it points to; a target that is not a regular
file (a FIFO, a device) is refused.
Syntax errors are rendered as diagnostics on stderr. Exit status: 0 all canonical (or
printed), 1 a file has syntax errors or (`--check`) is not canonical, 2 usage or I/O, the
larger when both happen.
"""

from __future__ import annotations

import argparse
import os
import stat
from pathlib import Path

from stlc.cli import EXIT_ERRORS, EXIT_OK, EXIT_USAGE, IOStreams
from stlc.commands.check import read_input
from stlc.diagnostics import StlError, printable, render_text
from stlc.files import OutputError, publish
from stlc.fmt import format_source
from stlc.source import decode


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="`.stl` files to format; `-` reads standard input")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true",
                      help="print nothing; exit 1 if some file is not in canonical form")
    mode.add_argument("--write", "-w", action="store_true",
                      help="rewrite files that are not in canonical form, in place")
    parser.add_argument("--stdin-filename", metavar="NAME",
                        help="the name to report standard input (`-`) under")


def run(args: argparse.Namespace, io: IOStreams) -> int:
    if args.write and "-" in args.files:
        io.err.write("error: `--write` cannot rewrite standard input (`-`)\n")
        return EXIT_USAGE
    if args.files.count("-") > 1:
        io.err.write("error: standard input (`-`) can be read only once\n")
        return EXIT_USAGE
    status = EXIT_OK
    colour = io.colour()
    several = len(args.files) > 1
    for path in args.files:
        shown = printable(args.stdin_filename or "<stdin>") if path == "-" else printable(path)
        try:
            data, name = read_input(path, args.stdin_filename, io)
            text = decode(data, name)
            formatted = format_source(text, name)
        except OSError as exc:
            io.err.write(f"error: cannot read `{shown}`: {exc.strerror or exc}\n")
            status = max(status, EXIT_USAGE)
            continue
        except StlError as exc:
            io.err.write(render_text(exc.diagnostics, exc.sources, colour=colour))
            status = max(status, EXIT_ERRORS)
            continue
        # `decode` normalises line endings; a file written with `\r\n` is still not canonical
        canonical = formatted == data.decode("utf-8-sig")
        if args.check:
            if not canonical:
                io.err.write(f"would reformat {shown}\n")
                status = max(status, EXIT_ERRORS)
        elif args.write:
            if not canonical:
                try:
                    rewrite(Path(path), formatted)
                except OutputError as exc:
                    io.err.write(f"error: {printable(str(exc))}\n")
                    status = max(status, EXIT_USAGE)
                    continue
                io.err.write(f"reformatted {shown}\n")
        else:
            if several:
                io.out.write(f"# ==> {shown} <==\n")
            io.out.write(formatted)
    return status


def rewrite(path: Path, text: str) -> None:
    """Replace the regular file `path` (a symbolic link: the file it points to) with `text`,
    atomically, keeping its permission bits. Raises `OutputError` with the reason."""
    target = Path(os.path.realpath(path))
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except OSError as exc:
        raise OutputError(f"cannot write `{path}`: {exc.strerror or exc}") from None

    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        os.chmod(tmp, mode)

    publish(target, write, overwrite=True)
