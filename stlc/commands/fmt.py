"""`stlc fmt FILE... [--check | --write]`.

What goes in: `.stl` paths (`-` reads standard input).
What comes out: by default the canonical form of each file on stdout (see `stlc.fmt`; with
several files, each preceded by a `# ==> PATH <==` comment line); with `--check`, nothing on
stdout and `would reformat PATH` on stderr for each file that is not canonical; with
`--write`, each file that is not canonical rewritten in place (atomically: a temporary file in
the same folder, then `os.replace`) and `reformatted PATH` on stderr.
Syntax errors are rendered as diagnostics on stderr. Exit status: 0 all canonical (or
printed), 1 a file has syntax errors or (`--check`) is not canonical, 2 usage or I/O, the
larger when both happen.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from stlc.cli import EXIT_ERRORS, EXIT_OK, EXIT_USAGE, IOStreams
from stlc.diagnostics import StlError, render_text, use_colour
from stlc.fmt import format_source
from stlc.parser import decode


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="`.stl` files to format; `-` reads standard input")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true",
                      help="print nothing; exit 1 if some file is not in canonical form")
    mode.add_argument("--write", "-w", action="store_true",
                      help="rewrite files that are not in canonical form, in place")


def run(args: argparse.Namespace, io: IOStreams) -> int:
    if args.write and "-" in args.files:
        io.err.write("error: `--write` cannot rewrite standard input (`-`)\n")
        return EXIT_USAGE
    status = EXIT_OK
    colour = use_colour(io.err)
    several = len(args.files) > 1
    for path in args.files:
        try:
            data = sys.stdin.buffer.read() if path == "-" else Path(path).read_bytes()
        except OSError as exc:
            io.err.write(f"error: cannot read `{path}`: {exc.strerror or exc}\n")
            status = max(status, EXIT_USAGE)
            continue
        name = "<stdin>" if path == "-" else path
        try:
            text = decode(data, name)
            formatted = format_source(text, name)
        except StlError as exc:
            io.err.write(render_text(exc.diagnostics, exc.sources, colour=colour))
            status = max(status, EXIT_ERRORS)
            continue
        if args.check:
            if formatted != text:
                io.err.write(f"would reformat {name}\n")
                status = max(status, EXIT_ERRORS)
        elif args.write:
            if formatted != text:
                try:
                    _replace(Path(path), formatted)
                except OSError as exc:
                    io.err.write(f"error: cannot write `{path}`: {exc.strerror or exc}\n")
                    status = max(status, EXIT_USAGE)
                    continue
                io.err.write(f"reformatted {name}\n")
        else:
            if several:
                io.out.write(f"# ==> {name} <==\n")
            io.out.write(formatted)
    return status


def _replace(path: Path, text: str) -> None:
    """Write `text` to `path` so that readers see the old file or the new, never half."""
    mode = path.stat().st_mode & 0o7777
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
