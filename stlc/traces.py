"""Recorded traces for `stlc eval`: CSV and `.npz` files to checked columns.

What goes in: a path (or, for CSV, an open binary stream such as standard input) and the
`Schema` the trace should follow, plus the signals the specs to evaluate read.
What comes out: a `Trace` (`columns: dict[str, np.ndarray]`, each float64 of shape `(T,)`,
T >= 1), or `StlError` with one located diagnostic per problem (E0501-E0511, at most
`MAX_ERRORS` of them); a file that cannot be read at all raises `OSError` with the operating
system's reason (a folder, a FIFO or a device is refused as such, without reading from it).
A CSV stream that has no end yet (`stlc monitor`) goes through `CsvRowReader` instead: bytes
in as they arrive, each row's checked values out as soon as its line ends, the same checks
and diagnostics, and nothing held but the line not yet ended.

Formats (docs/traces.md says the same for users):

* CSV, read with the standard `csv` module: a header line of signal names (quoted or not),
  then one line per step of comma-separated numbers. Lines end in `\\n`, `\\r\\n` or `\\r`;
  nothing else breaks a line. Blank lines and lines starting with `#` are skipped (a comment
  may say how the trace was made). Numbers are what CSV writers emit: `0.25`, `-1e-3`, `+2`,
  `.5`, with ASCII spaces around them allowed; digit separators (`1_000`), non-ASCII digits
  and other spaces are refused. Bool signals take `0`/`1` or `true`/`false`. Two extra columns
  are understood: a `time` column (seconds, evenly spaced by the schema's `dt`; without a `dt`
  it counts steps), and a leading column with an empty name holding consecutive integers (the
  index pandas writes by default). At most `MAX_CSV_BYTES`.
* `.npz` (`numpy.savez` or `savez_compressed`): one 1-D numeric array per signal, all of one
  length. Each member's header is checked against the member's size before its data is read,
  and all the arrays together may hold at most `MAX_NPZ_BYTES`, so no archive can make the
  reader allocate more than that (a zip bomb is refused from its directory).

Dense time (`dense=True`, what `stlc eval --interpolation` reads): the `time` column, or a
`time` array in a `.npz`, holds each sample's time in seconds, any start, irregular gaps
allowed, but strictly increasing (E0510 at the first row that is not after the one before);
an index column beside it is not read (a frame after `dropna()` keeps gaps in it). Without a
`time` column the samples are `k * dt` apart, and without a `dt` either the trace is E0501.
`Trace.time` holds the times. Discrete reading (the default) is unchanged.

Every signal a spec reads must be present (E0501), every column must be a schema signal
(E0502), and every value must be a finite number (E0504, E0506): a NaN or inf in a recorded
trace is almost always a logging bug, and robustness computed from it would not mean much.
Names and values read from a file are shown with non-printable characters escaped
(`x\\n`, `\\x1b[31m`), so a file cannot write to the terminal through a diagnostic.
"""

from __future__ import annotations

import csv
import difflib
import errno
import itertools
import math
import os
import re
import stat
import struct
import unicodedata
import zipfile
import zlib
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import IO, BinaryIO, NamedTuple

import numpy as np

from stlc.ast import Span
from stlc.diagnostics import Diagnostic, Source, StlError, normalize_newlines, printable
from stlc.schema import Schema

MAX_ERRORS = 20
MAX_CSV_BYTES = 64 << 20
"""Largest CSV trace read (64 MiB, some ten million values); at most one byte more is read."""
MAX_NPZ_BYTES = 256 << 20
"""Most array data (uncompressed, all members together) a `.npz` trace may hold: 256 MiB."""
MAX_NPZ_MEMBERS = 1024
"""Most arrays a `.npz` trace may hold (one per signal)."""
_MAX_DIRECTORY_BYTES = 1 << 20  # bounds what zipfile reads before we see a single member
TIME_COLUMN = "time"
DT_TOLERANCE = 1e-3
"""How far (as a fraction of `dt`) a `time` value may be from `time[0] + k * dt`."""

_BOOLS = {"0": 0.0, "1": 1.0, "true": 1.0, "false": 0.0, "0.0": 0.0, "1.0": 1.0}
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NON_FINITE = re.compile(r"[+-]?(?:inf|infinity|nan)", re.IGNORECASE)
_BLANKS = " \t"
_NO_SPAN = Span(0, 0, 0, 0, 0, 0)
_NPY = ".npy"


@dataclass(frozen=True, slots=True)
class Trace:
    path: str
    columns: dict[str, np.ndarray]
    steps: int
    time: np.ndarray | None = None
    """Read with `dense=True`: the sample times in seconds, float64 `(steps,)`, finite and
    strictly increasing (the `time` column or array; `k * dt` when there is none). None in
    discrete time."""


def read_trace(path: str | Path, schema: Schema, needed: Collection[str] = (), *,
               dense: bool = False) -> Trace:
    """Read a CSV or `.npz` trace over `schema`; `needed` signals must be present.

    The file is opened once; anything but a regular file is refused with `OSError` before a
    byte is read, so a FIFO cannot block and a device cannot stream forever.

    `dense=True` (`stlc eval --interpolation`) reads timestamped samples: the `time` column
    (CSV) or array (`.npz`) may be irregular, but must increase strictly (E0510); without one
    the times are `k * dt` (E0501 when the schema has no `dt` either). `Trace.time` holds them.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".npz", ".csv", ".txt"):
        raise StlError([Diagnostic(
            "E0509", f"unknown trace format `{printable(p.suffix or p.name)}`", path=str(p),
            help="give a `.csv` file (a header of signal names, a row per step) or a `.npz` "
                 "file (one 1-D array per signal)")])
    with open_regular(p) as f:
        if suffix == ".npz":
            return _read_npz(f, str(p), schema, needed, dense)
        return read_csv(f, str(p), schema, needed, dense=dense)


def read_csv(stream: BinaryIO, name: str, schema: Schema,
             needed: Collection[str] = (), *, dense: bool = False) -> Trace:
    """Read a CSV trace from an open binary stream (`name` is what diagnostics call it).

    Reads at most `MAX_CSV_BYTES` + 1 bytes, so an endless stream is refused, not exhausted.
    `dense`: as `read_trace`'s.
    """
    data = _read_at_most(stream, MAX_CSV_BYTES + 1)
    if len(data) > MAX_CSV_BYTES:
        raise StlError([Diagnostic(
            "E0509", f"the trace is larger than {MAX_CSV_BYTES:,} bytes", path=name,
            help=f"a CSV trace may be at most {MAX_CSV_BYTES >> 20} MiB; save long traces as "
                 "`.npz` (numpy.savez), or split them")])
    if data.startswith((b"PK\x03\x04", b"\x93NUMPY")):
        raise StlError([Diagnostic(
            "E0509", "the trace is a numpy file, not CSV text", path=name,
            help="give `.npz` traces as a file whose name ends in `.npz`")])
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise StlError([Diagnostic(
            "E0509", f"trace is not UTF-8 text (byte {exc.start})", path=name,
            help="save the CSV as UTF-8")]) from None
    return _read_csv_text(name, text, schema, needed, dense)


# --------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------


class NotRegularFileError(OSError):
    """The trace path names a FIFO, a device or a socket; `strerror` says which."""


def open_regular(path: Path) -> BinaryIO:
    """`path` opened for binary reading, or `OSError` if it is not a regular file
    (`NotRegularFileError` for a FIFO, a device or a socket, `IsADirectoryError`)."""
    # stat first, so a device or FIFO is never opened (opening one can block or act); then
    # open without blocking and check again, in case the path changed in between
    _refuse_special(path, os.stat(path).st_mode)
    nonblock = getattr(os, "O_NONBLOCK", 0)
    fd = os.open(path, os.O_RDONLY | nonblock | getattr(os, "O_BINARY", 0))
    try:
        _refuse_special(path, os.fstat(fd).st_mode)
        if nonblock:
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def _refuse_special(path: Path, mode: int) -> None:
    if stat.S_ISREG(mode):
        return
    if stat.S_ISDIR(mode):
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
    kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(mode) else
            "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else
            "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
    raise NotRegularFileError(
        None, f"it is {kind}, not a regular file (pipe its content to `--trace -` instead)",
        str(path))


def _read_at_most(stream: IO[bytes], limit: int) -> bytes:
    chunks: list[bytes] = []
    left = limit
    while left > 0:
        chunk = stream.read(min(left, 1 << 20))
        if not chunk:
            break
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


# --------------------------------------------------------------------------------------------
# Diagnostics shared by both formats
# --------------------------------------------------------------------------------------------


class _Errors:
    def __init__(self, path: str) -> None:
        self.path = path
        self.items: list[Diagnostic] = []

    def add(self, code: str, message: str, span: Span | None = None, label: str = "",
            help: str = "") -> None:
        if len(self.items) < MAX_ERRORS:
            self.items.append(Diagnostic(code, message, span or _NO_SPAN, label, help,
                                         path=self.path))

    def full(self) -> bool:
        return len(self.items) >= MAX_ERRORS

    def raise_any(self, sources: tuple[Source, ...] = ()) -> None:
        if self.items:
            raise StlError(self.items, sources)


def _check_names(errors: _Errors, names: list[str], spans: list[Span | None], schema: Schema,
                 needed: Collection[str], header_span: Span | None, what: str,
                 extra: Collection[str] = (), first_hint: str = "") -> None:
    """Duplicates (E0507), names that are no signal (E0502), needed signals missing (E0501).

    `extra` names are accepted without being signals; `first_hint` is added to the help of
    an unknown first column that resembles no signal.
    """
    seen: set[str] = set()
    for position, (name, span) in enumerate(zip(names, spans, strict=True)):
        shown = printable(name)
        if name in seen:
            errors.add("E0507", f"{what} `{shown}` appears twice", span, "again here",
                       "each signal is one column; remove or rename the duplicate")
        seen.add(name)
        if name not in schema and name not in extra:
            close = difflib.get_close_matches(name, schema.names, n=1)
            hint = f"did you mean `{close[0]}`? " if close else ""
            tail = first_hint if position == 0 and not close else ""
            errors.add("E0502", f"{what} `{shown}` is not a signal of schema `{schema.name}`",
                       span, "unknown signal",
                       f"{hint}the signals are " + ", ".join(f"`{n}`" for n in schema.names)
                       + tail)
    missing = [n for n in schema.names if n in needed and n not in seen]
    if missing:
        listed = ", ".join(f"`{n}`" for n in missing)
        errors.add("E0501", f"the trace has no {what} for signal{'s' if len(missing) > 1 else ''}"
                   f" {listed}", header_span, "the specs read " + listed,
                   f"add {'them' if len(missing) > 1 else 'it'} to the trace")


# --------------------------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------------------------


class _Line(NamedTuple):
    number: int
    start: int  # offset of the line's first character in the normalised text
    text: str

    @property
    def span(self) -> Span:
        return Span(self.start, self.start + len(self.text), self.number, 1, self.number,
                    len(self.text) + 1)

    def field_spans(self) -> list[Span]:
        """Where each comma-separated field is, quotes respected, blanks around it left out."""
        bounds: list[tuple[int, int]] = []
        begin, quoted = 0, False
        for i, ch in enumerate(self.text):
            if ch == '"':
                quoted = not quoted  # a doubled quote toggles twice
            elif ch == "," and not quoted:
                bounds.append((begin, i))
                begin = i + 1
        bounds.append((begin, len(self.text)))
        spans: list[Span] = []
        for a, b in bounds:
            field = self.text[a:b]
            c0 = a + len(field) - len(field.lstrip(_BLANKS))
            width = max(len(field.strip(_BLANKS)), 1)
            spans.append(Span(self.start + c0, self.start + c0 + width, self.number, c0 + 1,
                              self.number, c0 + 1 + width))
        return spans

    def field_span(self, index: int) -> Span:
        spans = self.field_spans()
        return spans[index] if index < len(spans) else self.span


def _split_lines(text: str) -> list[_Line]:
    """The lines that hold data: `\\r\\n` and lone `\\r` end lines as `\\n` does, nothing else."""
    raw = text.split("\n")
    starts = itertools.accumulate((len(line) + 1 for line in raw), initial=0)
    return [_Line(number, start, line)
            for number, (start, line) in enumerate(zip(starts, raw, strict=False), start=1)
            if (body := line.lstrip(_BLANKS)) and body[0] != "#"]


def _fields(errors: _Errors, line: _Line, what: str) -> list[str] | None:
    try:
        record = next(csv.reader((line.text,), strict=True, skipinitialspace=True))
    except csv.Error as exc:
        errors.add("E0509", f"{what} is not valid CSV: {printable(str(exc))}", line.span,
                   "here", 'quote a field as a whole (`"x"`) and double a quote inside it')
        return None
    return [field.strip(_BLANKS) for field in record]


def _is_data(line: _Line) -> bool:
    """Whether a line holds data: not blank, not a `#` comment."""
    body = line.text.lstrip(_BLANKS)
    return bool(body) and body[0] != "#"


@dataclass(frozen=True, slots=True)
class _Header:
    """The checked header of a CSV trace: what each column holds."""

    line: _Line
    names: tuple[str, ...]
    index_col: int | None
    time_col: int | None
    kinds: tuple[str, ...]  # how each column's values are read: "float", "bool", ...
    shown: tuple[str, ...]  # what diagnostics call each column

    @property
    def signal_cols(self) -> list[int]:
        """The columns holding signals (neither the index nor `time`), in header order."""
        return [c for c in range(len(self.names)) if c not in (self.index_col, self.time_col)]


def _read_header(errors: _Errors, head: _Line, schema: Schema, needed: Collection[str],
                 source: tuple[Source, ...]) -> _Header:
    """The header line's columns, checked against the schema (raises `StlError`)."""
    names = _fields(errors, head, "the header")
    errors.raise_any(source)
    assert names is not None
    header_spans: list[Span | None] = list(head.field_spans())
    if len(header_spans) != len(names):  # cannot happen with valid quoting; stay located
        header_spans = [head.span] * len(names)
    index_col = 0 if len(names) > 1 and names[0] == "" else None
    time_col = names.index(TIME_COLUMN) if TIME_COLUMN in names and \
        TIME_COLUMN not in schema else None
    signal_cols = [c for c in range(len(names)) if c != index_col]
    for c in signal_cols:
        name, span = names[c], header_spans[c]
        if not name:
            errors.add("E0504", "empty column name in the header", span, "here",
                       "the first line names the signals, e.g. `x,theta` (only a leading "
                       "index column may have no name)")
        elif any(ch.isspace() for ch in name):
            errors.add("E0504", f"column name `{printable(name)}` has spaces in it", span,
                       "here", "the first line names the signals, e.g. `x,theta`")
    named = [c for c in signal_cols if names[c] and not any(ch.isspace() for ch in names[c])]
    _check_names(errors, [names[c] for c in named], [header_spans[c] for c in named], schema,
                 needed, head.span, "column", extra=(TIME_COLUMN,) if time_col is not None
                 else (), first_hint="; a time column must be named `time`, or have no name "
                 "if it is a step index" if named and named[0] == 0 else "")
    errors.raise_any(source)
    kinds = tuple("float" if c in (index_col, time_col) else schema[names[c]].type
                  for c in range(len(names)))
    shown = tuple("the index column" if c == index_col else f"column `{TIME_COLUMN}`"
                  if c == time_col else f"signal `{printable(names[c])}`"
                  for c in range(len(names)))
    return _Header(head, tuple(names), index_col, time_col, kinds, shown)


def _no_rows(errors: _Errors, head: _Line) -> None:
    errors.add("E0505", "the trace is empty: a header but no rows", head.span,
               "only a header", "add one row of values per step after the header")


def _no_header(errors: _Errors) -> None:
    errors.add("E0505", "the trace is empty: no header and no rows", None, "",
               "a CSV trace is a header of signal names, then one row of numbers per step")


def _read_csv_text(path: str, text: str, schema: Schema, needed: Collection[str],
                   dense: bool = False) -> Trace:
    errors = _Errors(path)
    text = normalize_newlines(text)
    source = (Source(path, text),)  # the renderer escapes what it quotes of it
    lines = _split_lines(text)
    if not lines:
        _no_header(errors)
        errors.raise_any()
    header = _read_header(errors, lines[0], schema, needed, source)
    rows = lines[1:]
    if not rows:
        _no_rows(errors, header.line)
        errors.raise_any(source)
    if dense and header.time_col is None:
        _no_times(errors, schema, header.line.span, "column")
        errors.raise_any(source)
    values = _rows_values(errors, rows, header, schema, dense=dense)
    errors.raise_any(source)
    assert values is not None
    time = None if not dense else _uniform_times(schema, len(rows)) if header.time_col is None \
        else values[:, header.time_col].copy()
    return Trace(path, {header.names[c]: values[:, c].copy() for c in header.signal_cols},
                 len(rows), time)


def _no_times(errors: _Errors, schema: Schema, span: Span | None, what: str) -> None:
    """Dense time without a `time` column (array): E0501, unless `dt` gives the times."""
    if schema.dt is None:
        errors.add("E0501", f"the trace has no `{TIME_COLUMN}` {what}, and schema "
                   f"`{schema.name}` gives no `dt`", span, "no sample times",
                   f"dense time (`--interpolation`) needs each sample's time: add a "
                   f"`{TIME_COLUMN}` {what} in seconds, or give the schema a `dt`")


def _uniform_times(schema: Schema, steps: int) -> np.ndarray:
    assert schema.dt is not None  # `_no_times` refused the trace otherwise
    return np.arange(steps, dtype=np.float64) * schema.dt


def _rows_values(errors: _Errors, rows: list[_Line], header: _Header, schema: Schema,
                 before: int = 0, first: tuple[float, float] | None = None, *,
                 dense: bool = False, previous: float | None = None) -> np.ndarray | None:
    """The values of `rows`, `(len(rows), columns)`, or None with `errors` saying why.

    `before` rows came earlier in the trace (diagnostics count rows from there), and `first`
    holds their first row's index and `time` values (the start the steps are counted from).
    `dense`: `time` must increase strictly (from `previous`, the time of the row before
    these, if any), and an index column beside it is not checked.
    """
    names = header.names
    records = _records(errors, rows, len(names), before)
    if errors.items:
        return None
    values = np.empty((len(rows), len(names)), dtype=np.float64)
    slow: list[int] = []  # columns with a value the fast conversion refuses: find each one
    for c, column in enumerate(zip(*records, strict=True)):
        converted = _convert(column, header.kinds[c])
        if converted is None:
            slow.append(c)
        else:
            values[:, c] = converted
    for r, (line, record) in enumerate(zip(rows, records, strict=True) if slow else (),
                                       start=before + 1):
        for c in slow:
            value = _parse(record[c].strip(_BLANKS), header.kinds[c])
            if isinstance(value, float):
                values[r - before - 1, c] = value
            else:
                code, message, label, help = value
                errors.add(code, f"row {r}: " + message.format(
                    field=printable(record[c].strip(_BLANKS)), name=header.shown[c]),
                    line.field_span(c), label, help)
        if errors.full():
            break
    if errors.items:
        return None
    _check_columns(errors, values, rows, header, schema, before, first, dense, previous)
    return None if errors.items else values


def _check_columns(errors: _Errors, values: np.ndarray, rows: list[_Line], header: _Header,
                   schema: Schema, before: int, first: tuple[float, float] | None,
                   dense: bool, previous: float | None = None) -> None:
    """The index column counts steps and `time` advances by `dt` (in dense time, `time`
    increases strictly and the index, which `dropna()` leaves with gaps, is not read)."""
    index_col, time_col = header.index_col, header.time_col
    if dense and time_col is not None:
        _check_increasing(errors, values[:, time_col], rows, time_col, before, previous)
        return
    if index_col is not None:
        _check_steps(errors, values[:, index_col], rows, index_col, "the index column",
                     "stlc eval reads every row as one step: write the frame with "
                     "`df.reset_index(drop=True).to_csv(...)`, or with `index=False`; a "
                     "first column of seconds must be named `time`",
                     None if first is None else first[0], before)
    if time_col is not None:
        start = None if first is None else first[1]
        if schema.dt is None:
            _check_steps(errors, values[:, time_col], rows, time_col, "`time`",
                         f"schema `{schema.name}` has no `dt`, so `time` counts steps; give "
                         "the schema a `dt` to read `time` in seconds, drop the column, or "
                         "read irregular times in seconds with `stlc eval --interpolation "
                         "constant|linear`",
                         start, before)
        else:
            _check_times(errors, values[:, time_col], rows, time_col, schema.dt, start, before)


def _records(errors: _Errors, rows: list[_Line], width: int,
             before: int = 0) -> list[list[str]]:
    """Each row's fields (E0509 for bad quoting, E0503 for a row of another width); `before`
    rows came earlier.

    One `csv.reader` reads every row; only when it fails, or a quoted field swallowed a line
    end, is each row read alone to say which."""
    try:
        records = list(csv.reader([line.text for line in rows], strict=True,
                                  skipinitialspace=True))
    except csv.Error:
        records = []
    if len(records) != len(rows):
        records = [_fields(errors, line, f"row {r}") or []
                   for r, line in enumerate(rows, start=before + 1)]
        if errors.items:
            return records
    for r, (line, record) in enumerate(zip(rows, records, strict=True), start=before + 1):
        if len(record) != width:
            errors.add("E0503", f"row {r} has {len(record)} value"
                       f"{'s' if len(record) != 1 else ''}, but the header names {width} "
                       "columns", line.span, f"{len(record)} here",
                       "every row needs one value per header column")
            if errors.full():
                break
    return records


_NOT_IN_NUMBERS = re.compile(r"[^0-9eE+\-. \t\n]")


def _convert(column: tuple[str, ...], kind: str) -> np.ndarray | None:
    """A whole column at once, or None when some value needs `_parse` to say what is wrong.

    With only digits, `.`, `e`, `E`, signs and blanks in it, `float` takes exactly the
    values `_NUMBER` describes (or raises), so the check is one scan of the column.
    """
    if kind == "bool":
        table = {v: _BOOLS.get(v.strip(_BLANKS).lower()) for v in set(column)}
        if None in table.values():
            return None
        return np.fromiter((table[v] for v in column), dtype=np.float64, count=len(column))
    if _NOT_IN_NUMBERS.search("\n".join(column)):
        return None
    try:
        values = np.fromiter(map(float, column), dtype=np.float64, count=len(column))
    except ValueError:
        return None
    return values if np.isfinite(values).all() else None


_Problem = tuple[str, str, str, str]  # code, message ({field}, {name}), label, help


def _parse(field: str, kind: str) -> float | _Problem:
    if kind == "bool":
        value = _BOOLS.get(field.lower())
        if value is None:
            return ("E0504", "`{field}` is not a bool for {name}",
                    "not 0, 1, true or false", "bool signals take 0/1 or true/false")
        return value
    if _NUMBER.fullmatch(field):
        number = float(field)
        if math.isfinite(number):
            return number
    elif not _NON_FINITE.fullmatch(field):
        if not field:
            return ("E0504", "the value of {name} is empty", "empty value",
                    "values are decimal numbers such as `0.25` or `-1e-3`")
        return ("E0504", "`{field}` is not a number ({name})", "not a number",
                _number_help(field))
    return ("E0506", "{name} is {field}", "not finite",
            "stlc eval needs finite values; fix or drop the step that logged it")


def _number_help(field: str) -> str:
    odd = next((c for c in field if not c.isascii()), None)
    if odd is not None:
        name = unicodedata.name(odd, "").lower() or "a character without a name"
        return (f"numbers are written with ASCII digits, `.`, `e`, `+` and `-`, and only ASCII "
                f"spaces around them; this value holds U+{ord(odd):04X} ({name})")
    if "_" in field:
        return "write numbers without digit separators (`1000`, not `1_000`)"
    return "values are decimal numbers such as `0.25` or `-1e-3`"


def _too_coarse(errors: _Errors, column: np.ndarray, rows: list[_Line], col: int,
                shown: str, spacing: float, apart: str, before: int) -> bool:
    """E0511 at the first row whose value is so large that a float cannot tell it from its
    neighbour `spacing` away (`apart` says what those are): beyond it two rows could carry
    the same value and pass the checks of consecutive steps or times unseen."""
    with np.errstate(all="ignore"):
        ulp = np.spacing(np.abs(column))
    coarse = np.flatnonzero(ulp > 1) if spacing == 1 else np.flatnonzero(16 * ulp > spacing)
    if not coarse.size:
        return False
    k = int(coarse[0])
    written = _written(rows[k], col)
    errors.add("E0511", f"row {before + k + 1}: {shown} is {printable(written)}, too large for "
               f"a float to tell {apart} apart", rows[k].field_span(col),
               "too large to tell apart",
               "beyond this size consecutive values may read as one number, so repeated or "
               "missing rows would go unseen; count from the start of the run (subtract the "
               "first value), or log at a coarser rate")
    return True


def _check_steps(errors: _Errors, column: np.ndarray, rows: list[_Line], col: int,
                 shown: str, help: str, start: float | None = None, before: int = 0) -> None:
    """`column` must count steps: consecutive integers from its first value (or, when
    `before` rows came earlier, from `start`, the value of the trace's first row); when they
    do, each small enough to be told from the next (E0511)."""
    first = column[0] if start is None else start
    with np.errstate(all="ignore"):  # near the largest double, `expected` may overflow
        expected = first + (before + np.arange(column.size))
        whole = column == np.round(column)
        off = np.flatnonzero((column != expected) | ~whole)
    if off.size:
        k = int(off[0])
        if not whole[k]:
            message, label = f"{shown} is {column[k]:.12g}, not a whole number of steps", \
                "not a step number"
        else:
            message, label = (f"{shown} is {column[k]:.12g} where {expected[k]:.12g} was "
                              f"expected (consecutive steps from {first:.12g})",
                              f"expected {expected[k]:.12g}")
        errors.add("E0510", f"row {before + k + 1}: {message}", rows[k].field_span(col), label,
                   "rows must be consecutive steps (none missing, repeated or out of order); "
                   + help)
        return
    _too_coarse(errors, column, rows, col, shown, 1, "consecutive steps", before)


def _check_times(errors: _Errors, column: np.ndarray, rows: list[_Line], col: int,
                 dt: float, start: float | None = None, before: int = 0) -> None:
    """`column` must be `column[0] + k * dt` within `DT_TOLERANCE * dt` (or, when `before`
    rows came earlier, `start + (before + k) * dt`); when they are, each small enough to be
    told from a time `dt` away (E0511)."""
    first = column[0] if start is None else start
    with np.errstate(all="ignore"):  # near the largest double, `expected` may overflow
        expected = first + dt * (before + np.arange(column.size))
        tolerance = DT_TOLERANCE * dt + 4 * np.finfo(np.float64).eps * np.abs(expected)
        off = np.flatnonzero(~(np.abs(column - expected) <= tolerance))
    if off.size:
        k = int(off[0])
        errors.add("E0510", f"row {before + k + 1}: `time` is {column[k]:.12g}, but steps of "
                   f"dt = {dt:g} s from {first:.12g} put this row at {expected[k]:.12g}",
                   rows[k].field_span(col), f"expected {expected[k]:.12g}",
                   "rows must be evenly spaced by the schema's `dt` (a step is missing, "
                   "repeated or out of order, or the trace was logged at another rate); "
                   "evaluate the timestamps as they are with `stlc eval --interpolation "
                   "constant|linear`, or drop the `time` column to evaluate the rows as steps")
        return
    _too_coarse(errors, column, rows, col, "`time`", dt, f"times dt = {dt:g} s", before)


def _written(row: _Line, col: int) -> str:
    """Field `col` of `row` as the file spells it (blanks around it left out)."""
    span = row.field_span(col)
    return row.text[span.column - 1: span.end_column - 1]


def _check_increasing(errors: _Errors, column: np.ndarray, rows: list[_Line],
                      col: int, before: int = 0, previous: float | None = None) -> None:
    """Dense time: `time` must increase strictly from row to row (E0510 at the first row
    that does not), from `previous` (the time on row `before`) when rows came before these;
    finite it already is (E0506)."""
    times = column if previous is None else np.concatenate([[previous], column])
    off = np.flatnonzero(~(times[1:] > times[:-1]))
    if off.size:
        k = int(off[0]) + (previous is None)  # the bad row's index in `column`
        last = float(times[off[0]])
        if k > 0 and column[k] == column[k - 1] and np.spacing(abs(column[k])) > 1 \
                and _written(rows[k], col) != _written(rows[k - 1], col):
            errors.add("E0511", f"row {before + k + 1}: `time` {printable(_written(rows[k], col))} "
                       f"reads as {float(column[k])!r}, the same float as row {before + k}'s "
                       f"{printable(_written(rows[k - 1], col))}",
                       rows[k].field_span(col), "too large to tell apart",
                       "a float holds about 16 significant digits: beyond that two times "
                       "read as one; write times from the start of the run (subtract the "
                       "first time)")
            return
        errors.add("E0510", f"row {before + k + 1}: `time` is {column[k]:.12g}, not after "
                   f"{last:.12g} on row {before + k}", rows[k].field_span(col),
                   f"not after {last:.12g}",
                   "sample times must increase strictly (one row per moment, in order); sort "
                   "the rows by `time` and drop repeated times, e.g. "
                   "`df.sort_values(\"time\").drop_duplicates(\"time\")`")


# --------------------------------------------------------------------------------------------
# CSV a row at a time (`stlc monitor`)
# --------------------------------------------------------------------------------------------

MAX_LINE_BYTES = 1 << 20
"""Longest line `CsvRowReader` holds while waiting for its end (1 MiB)."""
_NUMPY_MAGIC = (b"PK\x03\x04", b"\x93NUMPY")
_BOM = b"\xef\xbb\xbf"


@dataclass(frozen=True, slots=True)
class _OneLine(Source):
    """One line of a stream, the only one a diagnostic about it quotes (the stream itself is
    not kept)."""

    number: int = 0

    def line_text(self, line: int) -> str:
        return self.text if line == self.number else ""


class RowsRead(NamedTuple):
    """What `CsvRowReader` made of the bytes it was given."""

    values: np.ndarray
    """`(k, len(signals))` float64: the rows completed by these bytes, all valid."""
    error: StlError | None
    """What stopped the reading (the rows in `values` came before it), or None."""
    time: np.ndarray | None = None
    """With `dense=True`: the rows' times in seconds, `(k,)` float64."""


class CsvRowReader:
    """A CSV trace read as it arrives: bytes in (`feed`, then `end`), each row's values out as
    soon as its line is complete.

    The format, the checks and the diagnostics are `read_csv`'s (docs/traces.md), with three
    differences that let a stream be endless: there is no size limit but `MAX_LINE_BYTES` a
    line, nothing is kept but the line not yet ended (and the first row's index and `time`),
    and reading stops at the first bad row, with every row before it returned. Line numbers
    and columns in diagnostics count from the start of the stream.

    `dense=True` (`stlc monitor --interpolation`) reads timestamped rows as `read_csv` with
    `dense=True` does: `time` strictly increasing across the whole stream (E0510), or the
    schema's `dt` without a `time` column (E0501 without either), returned in `RowsRead.time`.
    """

    def __init__(self, name: str, schema: Schema, needed: Collection[str] = (), *,
                 dense: bool = False) -> None:
        self.name, self.schema, self.needed = name, schema, needed
        self.dense = dense
        self._last_time: float | None = None  # dense: the last row's time
        self.header: _Header | None = None
        self.rows = 0
        """How many rows have been returned."""
        self.error: StlError | None = None
        self._pending = b""  # the line not ended yet
        self._after_cr = False  # the last line ended in `\r`: a `\n` next ends nothing
        self._started = False  # the stream's start has been checked (magic, BOM)
        self._lines = 0  # lines completed
        self._chars = 0  # characters in them (with one line end each), for spans
        self._bytes = 0  # bytes consumed before `_pending`
        self._first: tuple[float, float] = (0.0, 0.0)  # index and `time` of the first row

    @property
    def signals(self) -> tuple[str, ...]:
        """The signals of the columns of `RowsRead.values` (header order); () before the
        header is read."""
        if self.header is None:
            return ()
        return tuple(self.header.names[c] for c in self.header.signal_cols)

    def feed(self, data: bytes) -> RowsRead:
        """The rows whose lines `data` completes."""
        return self._consume(data, final=False)

    def end(self) -> RowsRead:
        """The end of the stream: the last line even without a line end; E0505 for a stream
        without rows."""
        read = self._consume(b"", final=True)
        if self.error is None and self.rows == 0:
            errors = _Errors(self.name)
            if self.header is None:
                _no_header(errors)
                self.error = StlError(errors.items)
            else:
                _no_rows(errors, self.header.line)
                self.error = StlError(errors.items, (self._source(self.header.line),))
            return RowsRead(read.values, self.error)
        return read

    # ----------------------------------------------------------------------------------------

    def _empty(self) -> np.ndarray:
        return np.empty((0, len(self.signals) + self.dense), dtype=np.float64)

    def _source(self, line: _Line) -> Source:
        return _OneLine(self.name, line.text, line.number)

    def _fail(self, code: str, message: str, line: int, column: int, help: str) -> None:
        start = self._chars + column - 1  # `line` is the one after those completed
        span = Span(start, start + 1, line, column, line, column + 1)
        self.error = StlError([Diagnostic(code, message, span, "", help, path=self.name)])

    def _consume(self, data: bytes, *, final: bool) -> RowsRead:
        if self.error is not None:
            return RowsRead(self._empty(), self.error)
        buffer = self._pending + data
        if buffer and self._after_cr:
            self._after_cr = False
            if buffer[:1] == b"\n":  # the `\n` of a `\r\n` split between two reads
                buffer = buffer[1:]
                self._bytes += 1
        cut = len(buffer) if final else max(buffer.rfind(b"\n"), buffer.rfind(b"\r")) + 1
        if not self._started and (cut or len(buffer) >= 6 or final):
            self._started = True
            if buffer.startswith(_NUMPY_MAGIC):
                self.error = StlError([Diagnostic(
                    "E0509", "the trace is a numpy file, not CSV text", path=self.name,
                    help="a streamed trace is CSV text; evaluate `.npz` traces with "
                         "`stlc eval`")])
                return RowsRead(self._empty(), self.error)
            if buffer.startswith(_BOM):
                buffer, cut = buffer[len(_BOM):], max(0, cut - len(_BOM))
                self._bytes += len(_BOM)
        elif not self._started:
            self._pending = buffer
            return RowsRead(self._empty(), None)
        complete, self._pending = buffer[:cut], buffer[cut:]
        if not final:
            self._after_cr = complete.endswith(b"\r")
        read = self._take(self._decode(complete))
        if self.error is None and len(self._pending) > MAX_LINE_BYTES:
            self._fail("E0509", f"line {self._lines + 1} is longer than {MAX_LINE_BYTES:,} "
                       "bytes", self._lines + 1, 1,
                       "a CSV trace holds one row of numbers a line; is this the right file?")
        if self.dense:  # the time travels as a last column (`_batch`)
            return RowsRead(read.values[:, :-1], self.error, read.values[:, -1].copy())
        return RowsRead(read.values, self.error)

    def _decode(self, complete: bytes) -> list[_Line]:
        """The lines of `complete` (which ends a line, or is the stream's last); on bytes that
        are not UTF-8, those before the line holding them, and `self.error` set."""
        bad: UnicodeDecodeError | None = None
        try:
            text = complete.decode("utf-8")
        except UnicodeDecodeError as exc:
            bad = exc
            good = max(complete.rfind(b"\n", 0, exc.start), complete.rfind(b"\r", 0, exc.start))
            text = complete[:good + 1].decode("utf-8")
        parts = normalize_newlines(text).split("\n")
        if parts[-1] == "" or bad is not None:
            parts.pop()  # what follows the last line end (nothing, or the bad line)
        lines: list[_Line] = []
        for part in parts:
            self._lines += 1
            lines.append(_Line(self._lines, self._chars, part))
            self._chars += len(part) + 1
        if bad is not None:
            before = complete[len(text.encode("utf-8")):bad.start].decode("utf-8")
            self._fail("E0509", f"trace is not UTF-8 text (byte {self._bytes + bad.start})",
                       self._lines + 1, len(before) + 1, "save the CSV as UTF-8")
        self._bytes += len(complete)
        return lines

    def _take(self, lines: list[_Line]) -> RowsRead:
        """The values of the data rows among `lines` (the header first, if not read yet)."""
        error = self.error  # a decoding error comes after these lines
        self.error = None
        data = [line for line in lines if _is_data(line)]
        if self.header is None and data:
            head, data = data[0], data[1:]
            try:
                errors = _Errors(self.name)
                self.header = _read_header(errors, head, self.schema, self.needed,
                                           (self._source(head),))
                if self.dense and self.header.time_col is None:
                    _no_times(errors, self.schema, self.header.line.span, "column")
                    errors.raise_any((self._source(head),))
            except StlError as exc:
                self.error = exc
                return RowsRead(self._empty(), exc)
        values = self._rows(data) if data else self._empty()
        self.error = self.error or error
        return RowsRead(values, self.error)

    def _rows(self, lines: list[_Line]) -> np.ndarray:
        """All of `lines` at once; if one is bad, one at a time up to it (`self.error`)."""
        values = self._batch(lines)
        if values is not None:
            return values
        good: list[np.ndarray] = []
        for line in lines:
            one = self._batch([line], report=True)
            if one is None:
                break
            good.append(one)
        return np.concatenate(good) if good else self._empty()

    def _batch(self, lines: list[_Line], *, report: bool = False) -> np.ndarray | None:
        header = self.header
        assert header is not None
        errors = _Errors(self.name)
        values = _rows_values(errors, lines, header, self.schema, self.rows,
                              self._first if self.rows else None, dense=self.dense,
                              previous=self._last_time)
        if values is None:
            if report:
                self.error = StlError(errors.items, (self._source(lines[0]),))
            return None
        if not self.rows:
            first = values[0]
            self._first = (float(first[header.index_col]) if header.index_col is not None
                           else 0.0,
                           float(first[header.time_col]) if header.time_col is not None
                           else 0.0)
        self.rows += len(lines)
        if not self.dense:
            return values[:, header.signal_cols]
        if header.time_col is not None:
            time = values[:, header.time_col]
        else:  # `dt` apart, as `read_csv` places them (E0501 without a `dt`, at the header)
            assert self.schema.dt is not None
            time = np.arange(self.rows - len(lines), self.rows, dtype=np.float64) * self.schema.dt
        self._last_time = float(time[-1])
        return np.concatenate([values[:, header.signal_cols], time[:, None]], axis=1)


# --------------------------------------------------------------------------------------------
# .npz
# --------------------------------------------------------------------------------------------

_NPZ_HELP = "write it with numpy.savez(path, x=..., theta=...)"
# What zipfile and numpy.lib.format raise on malformed archives and headers (a hostile file
# reaches each of these); an OSError with an errno is the operating system's and propagates
_MALFORMED = (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, ValueError,
              NotImplementedError, RuntimeError, struct.error, OverflowError, IndexError,
              KeyError)


def _read_npz(f: BinaryIO, path: str, schema: Schema, needed: Collection[str],
              dense: bool = False) -> Trace:
    errors = _Errors(path)
    archive, members = _members(f, path)
    names = [info.filename[:-len(_NPY)] for info in members]
    timed = dense and TIME_COLUMN in names and TIME_COLUMN not in schema
    _check_names(errors, names, [None] * len(names), schema, needed, None, "array",
                 extra=(TIME_COLUMN,) if timed else ())
    if dense and not timed:
        _no_times(errors, schema, None, "array")
    errors.raise_any()
    columns: dict[str, np.ndarray] = {}
    for name, info in zip(names, members, strict=True):
        kind = "float" if timed and name == TIME_COLUMN else schema[name].type
        values = _read_member(errors, archive, info, printable(name), kind)
        if values is not None:
            columns[name] = values
    errors.raise_any()
    lengths = {n: a.shape[0] for n, a in columns.items()}
    if len(set(lengths.values())) > 1:
        errors.add("E0503", "arrays differ in length: " + ", ".join(
            f"`{printable(n)}` has {k}" for n, k in lengths.items()),
            help="every signal needs one value per step")
    elif not columns or next(iter(lengths.values())) == 0:
        errors.add("E0505", "the trace is empty: no steps",
                   help="save at least one step per signal")
    errors.raise_any()
    steps = next(iter(lengths.values()))
    if not dense:
        return Trace(path, columns, steps)
    time = columns.pop(TIME_COLUMN) if timed else _uniform_times(schema, steps)
    off = np.flatnonzero(~(time[1:] > time[:-1]))
    if off.size:
        k = int(off[0]) + 1
        errors.add("E0510", f"array `{TIME_COLUMN}` is {float(time[k])!r} at step {k}, not after "
                   f"{float(time[k - 1])!r} at step {k - 1}",
                   help="sample times must increase strictly (one sample per moment, in order)")
    errors.raise_any()
    return Trace(path, columns, steps, time)


def _members(f: BinaryIO, path: str) -> tuple[zipfile.ZipFile, list[zipfile.ZipInfo]]:
    """The archive's members, each a plain `.npy`, with the sizes their headers claim bounded.

    Nothing is decompressed here: the zip directory is sized from its end record before
    `zipfile` reads it, and every refusal names the member.
    """
    def refuse(message: str, help: str = _NPZ_HELP) -> StlError:
        return StlError([Diagnostic("E0509", message, path=path, help=help)])

    if not zipfile.is_zipfile(f):  # np.load would try it as a pickle and say so
        f.seek(0)
        if f.read(6) == b"\x93NUMPY":
            raise refuse("a single .npy array, not a .npz archive",
                         "save the signals with numpy.savez(path, x=..., theta=...)")
        raise refuse("not a .npz archive (no zip header)")
    entries, directory, size = _directory_size(f)
    if entries > MAX_NPZ_MEMBERS or directory > _MAX_DIRECTORY_BYTES:
        raise refuse(f"the archive's directory lists more than {MAX_NPZ_MEMBERS} members "
                     "or is over 1 MiB", "a trace holds one array per signal")
    try:
        archive = zipfile.ZipFile(f)
        members = archive.infolist()
    except _MALFORMED as exc:
        raise refuse(f"not a readable .npz file: {printable(str(exc))}") from None
    except OSError as exc:
        if exc.errno is not None:
            raise
        raise refuse(f"not a readable .npz file: {printable(str(exc))}") from None
    if len(members) > MAX_NPZ_MEMBERS:
        raise refuse(f"the archive holds more than {MAX_NPZ_MEMBERS} members",
                     "a trace holds one array per signal")
    problems: list[Diagnostic] = []
    for info in members:
        shown = printable(info.filename)
        if not info.filename.endswith(_NPY) or info.is_dir():
            problems.append(Diagnostic(
                "E0509", f"archive member `{shown}` is not a .npy array", path=path,
                help="a .npz trace holds only the `NAME.npy` arrays numpy.savez writes"))
        elif not 0 <= info.header_offset <= info.header_offset + info.compress_size <= size:
            problems.append(Diagnostic(
                "E0509", f"archive member `{shown}` lies outside the file", path=path,
                help="the archive is truncated or corrupt; write it again with numpy.savez"))
        elif info.flag_bits & 0x1:
            problems.append(Diagnostic(
                "E0509", f"archive member `{shown}` is encrypted", path=path,
                help="save the trace without a password, with numpy.savez"))
        elif info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            problems.append(Diagnostic(
                "E0509", f"archive member `{shown}` is compressed with method "
                f"{info.compress_type}", path=path,
                help="numpy.savez and numpy.savez_compressed write stored or deflated members"))
    total = sum(info.file_size for info in members)
    if total > MAX_NPZ_BYTES:
        problems.append(Diagnostic(
            "E0509", f"the arrays would take {total:,} bytes, more than the {MAX_NPZ_BYTES:,} "
            "a trace may hold", path=path,
            help=f"a .npz trace may hold at most {MAX_NPZ_BYTES >> 20} MiB of arrays; split "
                 "it, or evaluate it with the Python API (stlc.compile)"))
    if problems:
        raise StlError(problems[:MAX_ERRORS])
    return archive, members


def _directory_size(f: BinaryIO) -> tuple[int, int, int]:
    """(members, bytes) of the zip directory as its end record states them, found as
    `zipfile` finds it (a zip64 end record, over 65 535 members or 4 GiB, counts as too
    many), and the size of the file."""
    f.seek(0, os.SEEK_END)
    size = f.tell()
    tail_size = min(size, 22 + 0xFFFF)
    f.seek(size - tail_size)
    tail = f.read(tail_size)
    at = len(tail) - 22
    if not (tail[at:at + 4] == b"PK\x05\x06" and tail[-2:] == b"\0\0"):
        at = tail.rfind(b"PK\x05\x06")
    if at < 0 or len(tail) - at < 22 or (at >= 20 and tail[at - 20:at - 16] == b"PK\x06\x07"):
        return (MAX_NPZ_MEMBERS + 1, 0, size)
    *_, entries, directory, _offset, _comment = struct.unpack("<4s4H2LH", tail[at:at + 22])
    return int(entries), int(directory), size


def _read_member(errors: _Errors, archive: zipfile.ZipFile, info: zipfile.ZipInfo, name: str,
                 kind: str) -> np.ndarray | None:
    """One signal's values as float64, after checking its header against the member's size."""
    fmt = np.lib.format
    try:
        with archive.open(info) as member:
            version = fmt.read_magic(member)
            if version == (1, 0):
                shape, _, dtype = fmt.read_array_header_1_0(member)
            elif version == (2, 0):
                shape, _, dtype = fmt.read_array_header_2_0(member)
            else:
                errors.add("E0509", f"array `{name}` is in .npy format {version[0]}.{version[1]}"
                           ", which stlc does not read", help=_NPZ_HELP)
                return None
            if len(shape) != 1:
                errors.add("E0508", f"array `{name}` has shape {shape}; a signal is one "
                           "dimension (one value per step)",
                           help="save each signal as its own 1-D array")
                return None
            if dtype.hasobject or dtype.kind not in "biuf":
                errors.add("E0504", f"array `{name}` holds {printable(str(dtype))} values, not "
                           "numbers", help="save signals as float or int arrays")
                return None
            data_size = info.file_size - member.tell()
            claimed = math.prod(shape) * dtype.itemsize
            if claimed != data_size:
                errors.add("E0509", f"array `{name}` claims {shape[0]:,} values "
                           f"({claimed:,} bytes) but its member holds {max(data_size, 0):,} "
                           "bytes", help=_NPZ_HELP)
                return None
            raw = _read_at_most(member, data_size)
            if len(raw) != data_size or member.read(1):  # reading to the end checks the CRC
                raise zipfile.BadZipFile("the member is shorter than its header says")
    except _MALFORMED as exc:
        errors.add("E0509", f"cannot read array `{name}`: {printable(str(exc))}", help=_NPZ_HELP)
        return None
    except OSError as exc:
        if exc.errno is not None:
            raise
        errors.add("E0509", f"cannot read array `{name}`: {printable(str(exc))}", help=_NPZ_HELP)
        return None
    values: np.ndarray
    if dtype.kind == "b":
        values = (np.frombuffer(raw, dtype=np.uint8) != 0).astype(np.float64)
    else:
        with np.errstate(over="ignore"):  # float128 past float64's range: inf (E0506)
            values = np.frombuffer(raw, dtype=dtype).astype(np.float64)
    if kind == "bool" and not np.isin(values, (0.0, 1.0)).all():
        step = int(np.flatnonzero(~np.isin(values, (0.0, 1.0)))[0])
        errors.add("E0504", f"array `{name}` is a bool signal but holds "
                   f"{float(values[step])!r} at step {step}", help="bool signals take 0 or 1")
        return None
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        errors.add("E0506", f"array `{name}` is {float(values[bad[0]])!r} at step {int(bad[0])}"
                   + (f" (and {bad.size - 1} more steps)" if bad.size > 1 else ""),
                   help="stlc eval needs finite values; fix or drop those steps")
        return None
    return values
