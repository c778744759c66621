"""What every `stlc` command shares: its streams, reading its inputs, and reporting failures.

What goes in: a command's file arguments and its `IOStreams`.
What comes out: the bytes or the checked `Program` / `Spec`s the command works on, or the
exit status (`stlc.exitcodes`) after the reason was written to `io.err`: an `error: cannot
read ...` line for a file that cannot be read (exit 2), the rendered diagnostics of a
`StlError` (exit 1), an `error: ...` line for a `--spec` that names nothing (exit 2).

`stlc.cli` builds the argument parser and calls each command's `run(args, io)`; commands
import this module, never `stlc.cli` nor each other.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import IO, BinaryIO, cast

from stlc.diagnostics import ColourChoice, StlError, printable, render_text, use_colour
from stlc.exitcodes import EXIT_ERRORS, EXIT_USAGE
from stlc.loader import load
from stlc.program import Program, Spec
from stlc.source import open_source, read_stream

STDIN_NAME = "<stdin>"
"""What standard input (`-`) is reported as without `--stdin-filename`."""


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


class StdoutError(Exception):
    """Standard output cannot be written: it is closed, or the OS refused a write (a full
    disk, an I/O error). `stlc.cli.main` reports it as an I/O error, exit 2; a closed pipe
    (`| head`) stays a `BrokenPipeError`, a quiet exit 0."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class _ProcessStdout:
    """`sys.stdout`, found when first written, whose write errors become `StdoutError`."""

    def _stream(self) -> IO[str]:
        if sys.stdout is None:  # the process was started with its stdout closed
            raise StdoutError("it is closed")
        return sys.stdout

    def write(self, text: str) -> int:
        with _refused_writes():
            return self._stream().write(text)

    def flush(self) -> None:
        with _refused_writes():
            self._stream().flush()

    def __getattr__(self, name: str) -> object:
        return getattr(self._stream(), name)


@contextlib.contextmanager
def _refused_writes() -> Iterator[None]:
    try:
        yield
    except BrokenPipeError:
        raise
    except (OSError, ValueError) as exc:  # ValueError: the stream was closed in-process
        raise StdoutError(exc.strerror if isinstance(exc, OSError) and exc.strerror
                          else str(exc)) from None


@dataclass
class IOStreams:
    """Where a command reads and writes; tests pass `io.StringIO`s (and an `io.BytesIO`)."""

    out: IO[str] = field(default_factory=lambda: cast(IO[str], _ProcessStdout()))
    """Where results go: by default the process's standard output, looked up when written
    (its write errors are `StdoutError`)."""
    err: IO[str] = field(default_factory=lambda: sys.stderr)
    stdin: BinaryIO = field(default_factory=lambda: cast(BinaryIO, _ProcessStdin()))
    """What a file argument `-` reads: by default the process's standard input, looked up
    only when read (an embedder's `sys.stdin` may be None, or text without a buffer)."""
    color: ColourChoice = "auto"
    """The `--color` choice; `main` sets it."""

    def colour(self) -> bool:
        """Whether diagnostics on `err` are coloured (see `stlc.diagnostics.use_colour`)."""
        return use_colour(self.err, self.color)


# --------------------------------------------------------------------------------------------
# Reporting why there is nothing to work on
# --------------------------------------------------------------------------------------------


def report_errors(io: IOStreams, error: StlError) -> int:
    """Render `error`'s diagnostics as text on `io.err` (coloured as `io.colour()` says);
    the status is `EXIT_ERRORS`."""
    io.err.write(render_text(error.diagnostics, error.sources, colour=io.colour()))
    return EXIT_ERRORS


def folder_missing(io: IOStreams, path: str) -> bool:
    """Whether the folder `path` would be written into does not exist, said on `io.err`:
    an output is written into a folder the user made, never into one made silently for a
    mistyped path."""
    folder = os.path.dirname(path) or "."
    if os.path.isdir(folder):
        return False
    io.err.write(f"error: cannot write `{printable(path)}`: there is no folder "
                 f"`{printable(folder)}` (create it first)\n")
    return True


def cannot_read(io: IOStreams, name: str, exc: OSError) -> int:
    """Say on `io.err` that `name` cannot be read, with the OS's reason; `EXIT_USAGE`."""
    io.err.write(f"error: cannot read `{printable(name)}`: {exc.strerror or exc}\n")
    return EXIT_USAGE


# --------------------------------------------------------------------------------------------
# Reading inputs
# --------------------------------------------------------------------------------------------


def read_input(path: str, stdin_name: str | None, io: IOStreams) -> tuple[bytes, str]:
    """The bytes of a file argument (`-`: standard input) and the name to report it under.

    Raises `OSError` when it cannot be read and `StlError` (E0009) when it is too large."""
    if path == "-":
        name = stdin_name or STDIN_NAME
        return read_stream(io.stdin, name), name
    with open_source(path) as f:
        return read_stream(f, path), path


def settle_interpolation(program: Program, args: argparse.Namespace,
                         io: IOStreams) -> int | None:
    """`args.interpolation` for a program written for dense time that was given none: a
    timestamped schema's own (set on `args`), or, for a `# stlc: dense` file, `EXIT_USAGE`
    after saying that it needs `--interpolation`. None when the evaluation can go on."""
    if program.dense and args.interpolation is None:
        if program.schema.interpolation is None:  # `# stlc: dense` in the file
            io.err.write(f"error: `{printable(args.file)}` is written for dense time "
                         "(`# stlc: dense`): say how its signals run between samples, "
                         "`--interpolation constant` or `--interpolation linear`\n")
            return EXIT_USAGE
        args.interpolation = program.schema.interpolation  # a timestamped schema's own
    return None


def load_program(path: str, io: IOStreams, *, command: str | None = None) -> Program | int:
    """The checked program, or the exit status after reporting why there is none.

    `command` names a command that works in steps only (`compile`, `plot`): a file written
    for dense time (`# stlc: dense`, or a schema with an `interpolation`) is then a usage
    error that says where it does work."""
    try:
        program = load(path)
    except OSError as exc:
        return cannot_read(io, path, exc)
    except StlError as exc:
        return report_errors(io, exc)
    if command is not None and program.dense:
        why = ("its schema declares an `interpolation`" if program.schema.interpolation
               else "`# stlc: dense`")
        io.err.write(f"error: `{printable(path)}` is written for timestamped traces, dense "
                     f"time ({why}), and `stlc {command}` works in steps; evaluate it with "
                     "`stlc eval --trace T.csv --interpolation constant|linear`\n")
        return EXIT_USAGE
    return program


def pick_specs(program: Program, name: str | None, path: str, io: IOStreams,
               *, all_when_several: bool) -> list[Spec] | int:
    """`--spec NAME`'s spec, the only spec, or (if allowed) all of them; else report."""
    names = ", ".join(f"`{n}`" for n in program.specs)
    if name is not None:
        if name not in program.specs:
            io.err.write(f"error: `{printable(path)}` has no spec `{printable(name)}` "
                         f"(it has {names or 'none'})\n")
            return EXIT_USAGE
        return _plain([program.specs[name]], io)
    if not program.specs:
        io.err.write(f"error: `{printable(path)}` holds no spec\n")
        return EXIT_USAGE
    if len(program.specs) > 1 and not all_when_several:
        io.err.write(f"error: `{printable(path)}` holds several specs ({names}); "
                     "pick one with --spec\n")
        return EXIT_USAGE
    specs = list(program.specs.values())
    plain = [spec for spec in specs if not spec.params]
    if plain and len(plain) < len(specs):
        return plain  # the parametric specs are `stlc mine`'s
    return _plain(specs, io)


def _plain(specs: list[Spec], io: IOStreams) -> list[Spec] | int:
    """`specs` when none has parameters; else say that values are needed (exit 2)."""
    parametric = next((spec for spec in specs if spec.params), None)
    if parametric is None:
        return specs
    params = ", ".join(f"`{p.name}`" for p in parametric.params)
    io.err.write(f"error: spec `{parametric.name}` has parameters ({params}) and no values "
                 "for them: find the tightest values with `stlc mine`, or set them with "
                 "`stlc.compile(spec, params=...)` in Python\n")
    return EXIT_USAGE


def load_specs(path: str, name: str | None, io: IOStreams, *, all_when_several: bool,
               command: str | None = None) -> list[Spec] | int:
    """`load_program` then `pick_specs`: the specs to work on, or the exit status."""
    program = load_program(path, io, command=command)
    if isinstance(program, int):
        return program
    return pick_specs(program, name, path, io, all_when_several=all_when_several)
