"""The `stlc` command line: a thin `main(argv) -> int` over the library.

Each subcommand lives in `stlc/commands/<name>.py`, which defines `add_arguments(parser)` and
`run(args, io) -> int`; what they share (`IOStreams`, reading inputs, reporting why a file
cannot be used) is `stlc/commands/common.py`. Exit codes (`stlc.exitcodes`): 0 ok, 1 the input
has errors, 2 usage or I/O, 101 a bug in stlc (with a request to report it, never a bare
traceback), 130 interrupted.

Conventions shared by every subcommand (docs/cli.md): `-V`/`--version`; `--color
auto|always|never` before or after the subcommand (the choice lands in `IOStreams.color`;
`auto` follows `FORCE_COLOR`, then `NO_COLOR`, then whether stderr is a terminal); a file
argument `-` reads standard input (`IOStreams.stdin`); a mistyped option or subcommand gets
the closest real one, and `--help` shows defaults (`stlc.cli_parser.HintingParser`).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
import traceback
from collections.abc import Sequence

from stlc import __version__
from stlc.cli_parser import HintingParser
from stlc.commands.common import IOStreams, StdoutError
from stlc.exitcodes import EXIT_BUG, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE

__all__ = ["COMMANDS", "IOStreams", "build_parser", "entry", "main"]

COMMANDS: tuple[tuple[str, str], ...] = (
    ("check", "type-check .stl files against their signal schemas"),
    ("fmt", "print .stl files in canonical form"),
    ("explain", "explain an error code, e.g. `stlc explain E0101`"),
    ("compile", "compile a spec to a standalone numpy or torch kernel module"),
    ("eval", "evaluate specs on a recorded trace (CSV or .npz)"),
    ("mine", "find the tightest values of a spec's parameters that recorded traces satisfy"),
    ("monitor", "print a spec's robustness step by step as samples arrive on standard input"),
    ("plot", "draw a spec's robustness over a recorded trace (needs the `plot` extra)"),
    ("lsp", "run the language server over stdio, for editors (needs the `lsp` extra)"),
)


def _global_options(parser: argparse.ArgumentParser, *, top: bool) -> None:
    # Given before the subcommand the top parser sets the default; a subparser's copy has
    # no default of its own (SUPPRESS), so `stlc --color never check` is not undone.
    parser.add_argument(
        "--color", "--colour", choices=("auto", "always", "never"),
        default="auto" if top else argparse.SUPPRESS,
        help="colour diagnostics: `auto` (default) on a terminal unless NO_COLOR is set, "
             "or whenever FORCE_COLOR is")


def build_parser() -> argparse.ArgumentParser:
    parser = HintingParser(prog="stlc", description="Signal Temporal Logic specs: check, format, "
                     "compile and evaluate.")
    parser.add_argument("-V", "--version", action="version", version=f"stlc {__version__}")
    _global_options(parser, top=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=HintingParser)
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
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return EXIT_OK
    except StdoutError as exc:
        return _cannot_write_stdout(io, exc.reason)
    except Exception:
        io.err.write(
            "error: internal error in stlc (this is a bug, not a problem with your input)\n"
            "please report it with the input that caused it and this trace:\n\n"
        )
        io.err.write(traceback.format_exc())
        return EXIT_BUG


def _cannot_write_stdout(io: IOStreams, reason: str) -> int:
    io.err.write(f"error: cannot write standard output: {reason}\n")
    return EXIT_USAGE


def entry() -> None:
    """The `stlc` program: `main`, then standard output flushed here, where an error writing
    it (a full disk, a closed pipe) is still reported, rather than at the interpreter's exit
    (where it would print a traceback and exit 120)."""
    status = main()
    try:
        if sys.stdout is not None:
            sys.stdout.flush()
    except BrokenPipeError:
        pass
    except OSError as exc:
        status = max(status, _cannot_write_stdout(IOStreams(), exc.strerror or str(exc)))
    except ValueError:  # closed by the command itself (`stlc lsp` at `exit`): nothing is left
        raise SystemExit(status) from None
    else:
        raise SystemExit(status)
    # what is left in the buffer can never be written: send it nowhere, so the exit is quiet
    with contextlib.suppress(OSError, ValueError):  # a stream without a descriptor
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    raise SystemExit(status)


if __name__ == "__main__":
    entry()
