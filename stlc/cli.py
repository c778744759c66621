"""The `stlc` command line: a thin `main(argv) -> int` over the library.

Each subcommand lives in `stlc/commands/<name>.py`, which defines `add_arguments(parser)` and
`run(args, io) -> int`. Exit codes: 0 ok, 1 the input has errors, 2 usage or I/O, 101 a bug in
stlc (with a request to report it, never a bare traceback).

Conventions shared by every subcommand (docs/cli.md): `-V`/`--version`; `--color
auto|always|never` before or after the subcommand (the choice lands in `IOStreams.color`;
`auto` follows `FORCE_COLOR`, then `NO_COLOR`, then whether stderr is a terminal); a file
argument `-` reads standard input (`IOStreams.stdin`).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import IO, BinaryIO, cast

from stlc import __version__
from stlc.diagnostics import ColourChoice, use_colour

COMMANDS: tuple[tuple[str, str], ...] = (
    ("check", "type-check .stl files against their signal schemas"),
    ("fmt", "print .stl files in canonical form"),
    ("explain", "explain an error code, e.g. `stlc explain E0101`"),
    ("compile", "compile a spec to a standalone numpy or torch kernel module"),
    ("eval", "evaluate specs on a recorded trace (CSV or .npz)"),
)

EXIT_OK, EXIT_ERRORS, EXIT_USAGE, EXIT_BUG = 0, 1, 2, 101


class _ProcessStdin:
    """`sys.stdin.buffer`, found when first read rather than when `IOStreams` is made."""

    def _stream(self) -> BinaryIO:
        stream = getattr(sys.stdin, "buffer", None)
        if stream is None:
            raise OSError(0, "there is no standard input")
        return cast(BinaryIO, stream)

    def read(self, n: int = -1) -> bytes:
        return self._stream().read(n)

    def fileno(self) -> int:
        return self._stream().fileno()

    def __getattr__(self, name: str) -> object:
        return getattr(self._stream(), name)


@dataclass
class IOStreams:
    """Where a command reads and writes; tests pass `io.StringIO`s (and an `io.BytesIO`)."""

    out: IO[str] = field(default_factory=lambda: sys.stdout)
    err: IO[str] = field(default_factory=lambda: sys.stderr)
    stdin: BinaryIO = field(default_factory=lambda: cast(BinaryIO, _ProcessStdin()))
    """What a file argument `-` reads: by default the process's standard input, looked up
    only when read (an embedder's `sys.stdin` may be None, or text without a buffer)."""
    color: ColourChoice = "auto"
    """The `--color` choice; `main` sets it."""

    def colour(self) -> bool:
        """Whether diagnostics on `err` are coloured (see `stlc.diagnostics.use_colour`)."""
        return use_colour(self.err, self.color)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def _global_options(parser: argparse.ArgumentParser, *, top: bool) -> None:
    # Given before the subcommand the top parser sets the default; a subparser's copy has
    # no default of its own (SUPPRESS), so `stlc --color never check` is not undone.
    parser.add_argument(
        "--color", "--colour", choices=("auto", "always", "never"),
        default="auto" if top else argparse.SUPPRESS,
        help="colour diagnostics: `auto` (default) on a terminal unless NO_COLOR is set, "
             "or whenever FORCE_COLOR is")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="stlc", description="Signal Temporal Logic specs: check, format, "
                     "compile and evaluate.")
    parser.add_argument("-V", "--version", action="version", version=f"stlc {__version__}")
    _global_options(parser, top=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, help_text in COMMANDS:
        try:
            module = importlib.import_module(f"stlc.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"stlc.commands.{name}":
                raise
            continue
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
        _global_options(p, top=False)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None, io: IOStreams | None = None) -> int:
    io = io or IOStreams()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else EXIT_USAGE
    if not getattr(args, "_run", None):
        parser.print_help(io.err)
        return EXIT_USAGE
    io.color = args.color
    try:
        return int(args._run(args, io))
    except KeyboardInterrupt:
        io.err.write("stlc: interrupted\n")
        return 130
    except BrokenPipeError:
        return EXIT_OK
    except Exception:
        io.err.write(
            "error: internal error in stlc (this is a bug, not a problem with your input)\n"
            "please report it with the input that caused it and this trace:\n\n"
        )
        io.err.write(traceback.format_exc())
        return EXIT_BUG


def entry() -> None:
    raise SystemExit(main())


if __name__ == "__main__":
    entry()
