"""`stlc monitor FILE [--spec NAME] [--format csv|jsonl] [--trace PATH [--follow]]
[--interpolation constant|linear]`.

What goes in: a `.stl` file, and a CSV trace arriving row by row on standard input (or from
`--trace PATH`; with `--follow`, as that file is appended to, until SIGINT, SIGTERM or
`--idle-timeout SECONDS` without new data). The CSV format and its checks are `stlc eval`'s
(`stlc.traces.CsvRowReader`, docs/traces.md). Without `--spec`, every spec in the file is
monitored.
What comes out, on stdout, flushed after each batch of rows read: each step's robustness as
soon as the streaming monitor (`stlc.monitor`) has it final, then, at the end of the input,
the remaining steps (windows clipped at the end of the trace):

* csv: a `step,NAME...` header (one column per spec), then a row per step, printed once every
  spec's value at that step is final. Values as `stlc eval --signal` prints them (Python's
  shortest round-trip repr; `+inf`, `-inf`, `nan`).
* jsonl: one object a line per step and spec, `{"step": 12, "spec": "NAME", "robustness":
  R}`, each as soon as it is final; +inf, -inf and NaN are the strings `"+inf"`, `"-inf"`
  and `"nan"`, as in `stlc eval --format json`.

With `--interpolation constant|linear` the rows are timestamped samples (dense time,
`stlc.monitor_dense`): the spec file is checked for dense time and the trace read with
`dense=True` (a `time` column in seconds, irregular allowed, strictly increasing across the
stream: E0510), each value printed once a row at or after its time plus the spec's horizon
has arrived; csv rows start with the sample's `time` instead of the step, and jsonl objects
carry `"time"` beside `"step"`.

A bad row stops the run: its located diagnostic goes to stderr (then `NAME: 1 error`), exit
status 1; every value printed before it stays valid (it was final), and no value is printed
for the steps left open. Exit status: 0 the trace ended and every value was printed, 1 the
spec file or the trace has errors, 2 usage or I/O (a file that cannot be read, an unknown
`--spec`, a spec with an operator the monitor does not support yet).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import IO, Any, BinaryIO

import numpy as np

from stlc.commands.common import (
    STDIN_NAME,
    IOStreams,
    cannot_read,
    pick_specs,
    report_errors,
    settle_interpolation,
)
from stlc.commands.eval_dense import INTERPOLATIONS, signals_read
from stlc.diagnostics import StlError, printable
from stlc.exitcodes import EXIT_ERRORS, EXIT_OK, EXIT_USAGE
from stlc.loader import load
from stlc.lower import lower_spec
from stlc.monitor import Monitor
from stlc.plan import reads
from stlc.program import Program, Spec
from stlc.traces import CsvRowReader, RowsRead, open_regular

CHUNK_BYTES = 1 << 16
"""Most bytes read at once: what is already there, up to this (a slow stream is read line by
line as it arrives, a fast one in chunks)."""
POLL_SECONDS = 0.1
"""How often `--follow` looks for new data at the end of the file."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="the `.stl` file")
    parser.add_argument("--spec", metavar="NAME", help="monitor only this spec")
    parser.add_argument("--format", choices=("csv", "jsonl"), default="csv",
                        help="`csv` (default): a `step,NAME...` header, a row per step; "
                             "`jsonl`: one {\"step\", \"spec\", \"robustness\"} object a line "
                             "(infinities and NaN as \"+inf\", \"-inf\", \"nan\")")
    parser.add_argument("--trace", metavar="PATH",
                        help="read the CSV rows from this file instead of standard input "
                             "(`-`: standard input)")
    parser.add_argument("--follow", action="store_true",
                        help="with --trace PATH: keep reading as the file grows, until "
                             "SIGINT/SIGTERM or --idle-timeout, then end the trace there")
    parser.add_argument("--idle-timeout", type=float, metavar="SECONDS",
                        help="with --follow: end the trace after this long without new data")
    parser.add_argument("--interpolation", choices=INTERPOLATIONS,
                        help="dense time: read the `time` column (seconds, irregular "
                             "allowed) and hold each value until the next sample "
                             "(`constant`) or join samples by straight lines (`linear`); "
                             "rows are printed with their time")


def run(args: argparse.Namespace, io: IOStreams) -> int:
    from_stdin = args.trace in (None, "-")
    if args.follow and from_stdin:
        io.err.write("error: --follow needs --trace PATH (standard input is read to its end "
                     "anyway)\n")
        return EXIT_USAGE
    if args.idle_timeout is not None and not (args.follow and args.idle_timeout > 0):
        io.err.write("error: --idle-timeout needs --follow and a number of seconds above 0\n")
        return EXIT_USAGE
    program = _load(args, io)
    if isinstance(program, int):
        return program
    specs = pick_specs(program, args.spec, args.file, io, all_when_several=True)
    if isinstance(specs, int):
        return specs
    monitors = _monitors(specs, args.file, args.interpolation, io)
    if isinstance(monitors, int):
        return monitors
    name = STDIN_NAME if from_stdin else args.trace
    try:
        stream = io.stdin if from_stdin else open_regular(Path(args.trace))
    except OSError as exc:
        return cannot_read(io, name, exc)
    with contextlib.ExitStack() as stack:
        if not from_stdin:
            stack.enter_context(stream)
        stop = stack.enter_context(_Stop()) if args.follow else None
        chunks = _chunks(stream, stop, args.idle_timeout,
                         None if from_stdin else Path(args.trace))
        output = _output(args.format, specs, io.out, timed=args.interpolation is not None)
        return _stream(monitors, chunks, name, output, io)


def _load(args: argparse.Namespace, io: IOStreams) -> Program | int:
    """The checked program, or the exit status after reporting why there is none. It is
    checked for dense time with `--interpolation`, or when the file is written for it (then
    a timestamped schema's own `interpolation` is used, as `stlc eval` uses it; a
    `# stlc: dense` file needs `--interpolation`)."""
    try:
        program = load(args.file, dense=args.interpolation is not None)
    except OSError as exc:
        return cannot_read(io, args.file, exc)
    except StlError as exc:
        return report_errors(io, exc)
    refused = settle_interpolation(program, args, io)
    if refused is not None:
        return refused
    return program


def _monitors(specs: list[Spec], path: str, interpolation: str | None,
              io: IOStreams) -> list[Monitor] | int:
    """A monitor per spec, or `EXIT_USAGE` after saying which spec cannot be monitored yet."""
    monitors: list[Monitor] = []
    for spec in specs:
        try:
            monitors.append(Monitor(spec, interpolation=interpolation))
        except StlError as exc:  # a window longer than the monitor holds (E0701)
            report_errors(io, exc)
            io.err.write(f"{printable(path)}: 1 error\n")
            return EXIT_ERRORS
        except (NotImplementedError, ValueError) as exc:
            io.err.write(f"error: spec `{printable(spec.name)}` cannot be monitored: {exc}; "
                         f"`stlc eval {printable(path)} --trace TRACE --signal` evaluates it "
                         "on a recorded trace\n")
            return EXIT_USAGE
    return monitors


def _stream(monitors: list[Monitor], chunks: Iterator[bytes], name: str, output: _Output,
            io: IOStreams) -> int:
    specs = [m.spec for m in monitors]
    schema = specs[0].schema  # one schema per file
    timed = monitors[0].interpolation is not None
    needed = {signal for spec in specs for signal in signals_read(spec.formula)} if timed \
        else {signal for spec in specs for _, signal in reads(lower_spec(spec))}
    reader = CsvRowReader(name, schema, needed, dense=timed)
    columns: list[int] = []  # where each column of the rows goes among the schema's signals

    def take(read: RowsRead) -> StlError | None:
        if len(read.values):
            if not columns:
                columns.extend(schema.names.index(s) for s in reader.signals)
            # signals the trace leaves out are read by no spec; any value does for them
            samples = np.zeros((len(read.values), len(schema.names)), dtype=np.float64)
            samples[:, columns] = read.values
            if read.time is not None:
                output.clock.extend(read.time)
            with np.errstate(all="ignore"):  # 0 / 0 in a spec is NaN, not a warning
                output.write([m.push(samples, time=read.time) for m in monitors])
        return read.error

    while True:
        try:  # only reading: an error writing stdout (a closed pipe) is not the input's
            chunk = next(chunks, None)
        except OSError as exc:
            return cannot_read(io, name, exc)
        error = take(reader.end() if chunk is None else reader.feed(chunk))
        if error is not None:
            return _report(error, name, io)
        if chunk is None:
            break
    with np.errstate(all="ignore"):
        output.write([m.close() for m in monitors])
    return EXIT_OK


def _report(error: StlError, name: str, io: IOStreams) -> int:
    report_errors(io, error)
    n = len(error.diagnostics)
    io.err.write(f"{printable(name)}: {n} error{'s' if n != 1 else ''}\n")
    return EXIT_ERRORS


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------


class _Stop:
    """While entered (in the main thread), SIGINT and SIGTERM end a followed trace instead of
    the process: the handler only sets `requested`, read between two polls."""

    def __init__(self) -> None:
        self.requested = False
        self.previous: dict[int, Any] = {}

    def __enter__(self) -> _Stop:
        for number in (signal.SIGINT, signal.SIGTERM):
            try:
                self.previous[number] = signal.signal(number, self._handle)
            except ValueError:  # not the main thread: signals stay as they were
                break
        return self

    def __exit__(self, *exc: object) -> None:
        for number, handler in self.previous.items():
            signal.signal(number, handler)

    def _handle(self, number: int, frame: FrameType | None) -> None:
        self.requested = True


def _chunks(stream: BinaryIO, stop: _Stop | None, idle_timeout: float | None,
            path: Path | None = None) -> Iterator[bytes]:
    """The stream's bytes as they come: each read returns what is there (at most
    `CHUNK_BYTES`), waiting only when nothing is. Without `stop` the end of the stream ends
    it; with `stop` (`--follow`) the end is waited at, polling, until a signal or
    `idle_timeout` seconds without new data; `path`, the followed file's name, is watched
    for rotation and truncation (`_Watch`), each an `OSError`."""
    read = getattr(stream, "read1", None) or stream.read
    watch = _Watch(stream, path) if stop is not None else None
    idle_since = time.monotonic()
    while True:
        chunk = read(CHUNK_BYTES)
        if chunk:
            if watch is not None:
                watch.read(chunk)
            yield chunk
            idle_since = time.monotonic()
            continue
        if stop is None or stop.requested:
            return
        assert watch is not None
        watch.at_end()
        wait = POLL_SECONDS
        if idle_timeout is not None:
            left = idle_timeout - (time.monotonic() - idle_since)
            if left <= 0:
                return
            wait = min(wait, left)
        time.sleep(wait)
        if stop.requested:
            return


TAIL_BYTES = 1024
"""How many of the last bytes read `--follow` keeps, to see that they are still in the file
where they were read (a file truncated and written again keeps its name, inode and, when the
new content is longer, a size that only grew)."""


class _Watch:
    """A followed file's identity, watched between reads: the bytes just before the offset
    read so far must still be there (`read`, `at_end`), the file must not be shorter than that
    offset, and at the end of the file `path` must still name it (`at_end`). Each failure is
    an `OSError` whose `strerror` says what happened: the run ends with exit 2, and what was
    printed stays valid (it came from the file as it was)."""

    def __init__(self, stream: BinaryIO, path: Path | None) -> None:
        self.stream, self.path = stream, path
        self.fd = stream.fileno()
        self.tail = b""
        self.offset = stream.tell()  # the end of `tail` in the file

    def read(self, chunk: bytes) -> None:
        """`chunk` was read at `offset`: the bytes before it must be the ones read before
        it (a copytruncate that rewrote the file larger within one poll changed them)."""
        self._same_tail()
        self.tail = (self.tail + chunk)[-TAIL_BYTES:]
        self.offset += len(chunk)

    def at_end(self) -> None:
        if os.fstat(self.fd).st_size < self.offset:
            raise OSError(None, "it was truncated while it was followed (start again to "
                          "monitor the new content)")
        self._same_tail()
        if self.path is None:
            return
        try:
            now = os.stat(self.path)
        except FileNotFoundError:
            now = None
        here = os.fstat(self.fd)
        if now is None or (now.st_dev, now.st_ino) != (here.st_dev, here.st_ino):
            gone = "was removed or renamed" if now is None else "names another file"
            raise OSError(None, f"it was rotated while it was followed (the path {gone}; "
                          "start again to monitor the new content)")

    def _same_tail(self) -> None:
        pread = getattr(os, "pread", None)
        if not self.tail or pread is None:
            return
        start = self.offset - len(self.tail)
        if pread(self.fd, len(self.tail), start) != self.tail:
            raise OSError(None, "it was rewritten while it was followed (the bytes already "
                          "read changed, as when a log is truncated and written again; start "
                          "again to monitor the new content)")


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


class _Clock:
    """Dense time: the sample times of the steps not printed yet, from step `base` on."""

    def __init__(self) -> None:
        self.base = 0
        self.times = np.empty(0, dtype=np.float64)

    def extend(self, times: np.ndarray) -> None:
        self.times = np.concatenate([self.times, times])

    def texts(self, first: int, count: int) -> list[str]:
        """The times of steps first..first + count - 1, as Python prints them."""
        at = first - self.base
        return list(map(repr, self.times[at: at + count].tolist()))

    def forget(self, upto: int) -> None:
        """Every step before `upto` is printed."""
        self.times = self.times[upto - self.base:]
        self.base = upto


class _Output:
    """Each spec's newly final values in, lines on `out` (flushed after each `write`).

    A subclass says how a line looks and how +inf, -inf and NaN are spelled (`NON_FINITE`);
    finite values are Python's shortest round-trip repr, as `stlc eval` prints them. With
    `timed` (dense time) each step's sample time, from `clock`, goes with it."""

    NON_FINITE: tuple[str, str, str] = ("+inf", "-inf", "nan")

    def __init__(self, out: IO[str], names: list[str], timed: bool = False) -> None:
        self.out, self.names, self.timed = out, names, timed
        self.clock = _Clock()

    def write(self, values: list[np.ndarray]) -> None:
        raise NotImplementedError

    def texts(self, values: np.ndarray) -> list[str]:
        texts = list(map(repr, values.tolist()))
        plus, minus, nan = self.NON_FINITE
        for i in np.flatnonzero(~np.isfinite(values)).tolist():
            v = values[i]
            texts[i] = nan if np.isnan(v) else plus if v > 0 else minus
        return texts

    def emit(self, lines: list[str]) -> None:
        if lines:
            self.out.write("".join(lines))
            self.out.flush()


class _Csv(_Output):
    """A row per step (with `timed`, per sample time), once every spec's value at it is
    final."""

    def __init__(self, out: IO[str], names: list[str], timed: bool = False) -> None:
        super().__init__(out, names, timed)
        self.step = 0  # the first step not printed
        self.waiting = [np.empty(0) for _ in names]  # values of steps >= self.step
        self.emit([",".join(["time" if timed else "step", *names]) + "\n"])

    def write(self, values: list[np.ndarray]) -> None:
        self.waiting = [np.concatenate([w, v]) for w, v in zip(self.waiting, values,
                                                               strict=True)]
        ready = min(w.size for w in self.waiting)
        steps = self.clock.texts(self.step, ready) if self.timed \
            else map(str, range(self.step, self.step + ready))
        columns = [self.texts(w[:ready]) for w in self.waiting]
        self.emit([",".join(row) + "\n" for row in zip(steps, *columns, strict=True)])
        self.waiting = [w[ready:] for w in self.waiting]
        self.step += ready
        self.clock.forget(self.step)


class _Jsonl(_Output):
    """An object per step and spec, as soon as it is final; JSON has no infinities or NaN,
    so they are strings, as in `stlc eval --format json`."""

    NON_FINITE = ('"+inf"', '"-inf"', '"nan"')

    def __init__(self, out: IO[str], names: list[str], timed: bool = False) -> None:
        super().__init__(out, names, timed)
        self.steps = [0 for _ in names]  # per spec, the first step not printed
        self.quoted = [json.dumps(name) for name in names]

    def write(self, values: list[np.ndarray]) -> None:
        lines: list[str] = []
        for i, v in enumerate(values):
            first, spec = self.steps[i], self.quoted[i]
            if self.timed:
                lines.extend(f'{{"step": {first + k}, "time": {t}, "spec": {spec}, '
                             f'"robustness": {text}}}\n'
                             for k, (t, text) in enumerate(zip(
                                 self.clock.texts(first, v.size), self.texts(v), strict=True)))
            else:
                lines.extend(f'{{"step": {first + k}, "spec": {spec}, "robustness": {text}}}\n'
                             for k, text in enumerate(self.texts(v)))
            self.steps[i] += v.size
        self.emit(lines)
        self.clock.forget(min(self.steps))


def _output(format: str, specs: list[Spec], out: IO[str], *, timed: bool) -> _Output:
    kind = {"csv": _Csv, "jsonl": _Jsonl}[format]
    return kind(out, [spec.name for spec in specs], timed)
