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

from stlc.commands.common import STDIN_NAME, IOStreams, cannot_read, read_input, report_errors
from stlc.diagnostics import StlError, printable
from stlc.exitcodes import EXIT_ERRORS, EXIT_OK, EXIT_USAGE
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
    several = len(args.files) > 1
    for path in args.files:
        given = (args.stdin_filename or STDIN_NAME) if path == "-" else path
        shown = printable(given)
        try:
            data, name = read_input(path, args.stdin_filename, io)
            text = decode(data, name)
            formatted = format_source(text, name)
        except OSError as exc:
            status = max(status, cannot_read(io, given, exc))
            continue
        except StlError as exc:
            status = max(status, report_errors(io, exc))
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
