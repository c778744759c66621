"""Recorded traces for `stlc eval`: CSV and `.npz` files to checked columns.

What goes in: a path and the `Schema` the trace should follow, plus the signals the specs to
evaluate read.
What comes out: a `Trace` (`columns: dict[str, np.ndarray]`, each float64 of shape `(T,)`,
T >= 1), or `StlError` with one located diagnostic per problem (E0501-E0509, at most
`MAX_ERRORS` of them); a file that cannot be read at all raises `OSError`.

Formats:

* CSV: a header line of signal names, then one line per step of comma-separated numbers.
  Blank lines and lines starting with `#` are skipped (a comment may say how the trace was
  made). Bool signals take `0`/`1` or `true`/`false`.
* `.npz` (`numpy.savez`): one 1-D numeric array per signal, all of one length.

Every signal a spec reads must be present (E0501), every column must be a schema signal
(E0502), and every value must be a finite number (E0504, E0506): a NaN or inf in a recorded
trace is almost always a logging bug, and robustness computed from it would not mean much.
"""

from __future__ import annotations

import difflib
import math
import zipfile
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stlc.ast import Span
from stlc.diagnostics import Diagnostic, Source, StlError
from stlc.schema import Schema

MAX_ERRORS = 20
_BOOLS = {"0": 0.0, "1": 1.0, "true": 1.0, "false": 0.0, "0.0": 0.0, "1.0": 1.0}


@dataclass(frozen=True, slots=True)
class Trace:
    path: str
    columns: dict[str, np.ndarray]
    steps: int


def read_trace(path: str | Path, schema: Schema, needed: Collection[str] = ()) -> Trace:
    """Read a CSV or `.npz` trace over `schema`; `needed` signals must be present."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".npz":
        return _read_npz(p, schema, needed)
    if suffix in (".csv", ".txt"):
        data = p.read_bytes()
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise StlError([Diagnostic(
                "E0509", f"trace is not UTF-8 text (byte {exc.start})", path=str(p),
                help="save the CSV as UTF-8")]) from None
        return _read_csv(str(p), text, schema, needed)
    raise StlError([Diagnostic(
        "E0509", f"unknown trace format `{p.suffix or p.name}`", path=str(p),
        help="give a `.csv` file (a header of signal names, a row per step) or a `.npz` "
             "file (one 1-D array per signal)")])


class _Errors:
    def __init__(self, path: str) -> None:
        self.path = path
        self.items: list[Diagnostic] = []

    def add(self, code: str, message: str, span: Span | None = None, label: str = "",
            help: str = "") -> None:
        if len(self.items) < MAX_ERRORS:
            self.items.append(Diagnostic(code, message, span or Span(0, 0, 0, 0, 0, 0), label,
                                         help, path=self.path))

    def full(self) -> bool:
        return len(self.items) >= MAX_ERRORS

    def raise_any(self, sources: tuple[Source, ...] = ()) -> None:
        if self.items:
            raise StlError(self.items, sources)


def _check_names(errors: _Errors, names: list[str], spans: list[Span | None], schema: Schema,
                 needed: Collection[str], header_span: Span | None, what: str) -> None:
    seen: set[str] = set()
    for name, span in zip(names, spans, strict=True):
        if name in seen:
            errors.add("E0507", f"{what} `{name}` appears twice", span, "again here",
                       "each signal is one column; remove or rename the duplicate")
        seen.add(name)
        if name not in schema:
            close = difflib.get_close_matches(name, schema.names, n=1)
            hint = f"did you mean `{close[0]}`? " if close else ""
            errors.add("E0502", f"{what} `{name}` is not a signal of schema `{schema.name}`",
                       span, "unknown signal",
                       f"{hint}the signals are " + ", ".join(f"`{n}`" for n in schema.names))
    missing = [n for n in schema.names if n in needed and n not in seen]
    if missing:
        listed = ", ".join(f"`{n}`" for n in missing)
        errors.add("E0501", f"the trace has no {what} for signal{'s' if len(missing) > 1 else ''}"
                   f" {listed}", header_span, "the specs read " + listed,
                   f"add {'them' if len(missing) > 1 else 'it'} to the trace")


def _read_csv(path: str, text: str, schema: Schema, needed: Collection[str]) -> Trace:
    errors = _Errors(path)
    source = (Source(path, text),)
    lines: list[tuple[int, int, str]] = []  # (line number, offset of line start, text)
    offset = 0
    for number, raw in enumerate(text.splitlines(keepends=True), start=1):
        line = raw.rstrip("\r\n")
        if line.strip() and not line.lstrip().startswith("#"):
            lines.append((number, offset, line))
        offset += len(raw)
    if not lines:
        errors.add("E0505", "the trace is empty: no header and no rows", None, "",
                   "a CSV trace is a header of signal names, then one row of numbers per step")
        errors.raise_any()

    def fields(number: int, start: int, line: str) -> list[tuple[str, Span]]:
        out: list[tuple[str, Span]] = []
        col = 0
        for part in line.split(","):
            stripped = part.strip()
            lead = len(part) - len(part.lstrip())
            c0 = col + lead
            width = max(len(stripped), 1)
            out.append((stripped, Span(start + c0, start + c0 + width, number, c0 + 1, number,
                                       c0 + 1 + width)))
            col += len(part) + 1
        return out

    h_number, h_start, h_line = lines[0]
    header = fields(h_number, h_start, h_line)
    header_span = Span(h_start, h_start + len(h_line), h_number, 1, h_number, len(h_line) + 1)
    names = [name for name, _ in header]
    bad_header = [(n, s) for n, s in header if not n or any(c.isspace() for c in n)]
    for name, span in bad_header:
        errors.add("E0504", "empty column name in the header" if not name else
                   f"column name `{name}` has spaces in it", span, "here",
                   "the first line names the signals, e.g. `x,theta`")
    _check_names(errors, names, [s for _, s in header], schema, needed, header_span, "column")
    errors.raise_any(source)

    rows = lines[1:]
    if not rows:
        errors.add("E0505", "the trace is empty: a header but no rows", header_span,
                   "only a header", "add one row of values per step after the header")
        errors.raise_any(source)
    kinds = [schema[n].type for n in names]
    values = np.empty((len(rows), len(names)), dtype=np.float64)
    for r, (number, start, line) in enumerate(rows, start=1):
        row = fields(number, start, line)
        if len(row) != len(names):
            span = Span(start, start + len(line), number, 1, number, len(line) + 1)
            errors.add("E0503", f"row {r} has {len(row)} value{'s' if len(row) != 1 else ''}, "
                       f"but the header names {len(names)} columns", span,
                       f"{len(row)} here", "every row needs one value per header column")
        else:
            for c, (field, span) in enumerate(row):
                values[r - 1, c] = _parse(errors, field, span, names[c], kinds[c], r)
        if errors.full():
            break
    errors.raise_any(source)
    return Trace(path, {n: values[:, i].copy() for i, n in enumerate(names)}, len(rows))


def _parse(errors: _Errors, field: str, span: Span, name: str, kind: str, row: int) -> float:
    if kind == "bool":
        value = _BOOLS.get(field.lower())
        if value is None:
            errors.add("E0504", f"row {row}: `{field}` is not a bool for signal `{name}`",
                       span, "not 0, 1, true or false", "bool signals take 0/1 or true/false")
            return 0.0
        return value
    try:
        value = float(field)
    except ValueError:
        message = f"row {row}: `{field}` is not a number (signal `{name}`)" if field else \
            f"row {row}: the value of signal `{name}` is empty"
        errors.add("E0504", message, span, "not a number" if field else "empty value",
                   "values are decimal numbers such as `0.25` or `-1e-3`")
        return 0.0
    if not math.isfinite(value):
        errors.add("E0506", f"row {row}: signal `{name}` is {field}", span, "not finite",
                   "stlc eval needs finite values; fix or drop the step that logged it")
    return value


def _read_npz(p: Path, schema: Schema, needed: Collection[str]) -> Trace:
    path = str(p)
    errors = _Errors(path)
    if not zipfile.is_zipfile(p):  # np.load would try it as a pickle and say so
        if not p.is_file():
            raise FileNotFoundError(2, "No such file or directory", path)
        raise StlError([Diagnostic("E0509", "not a .npz archive (no zip header)", path=path,
                                   help="write it with numpy.savez(path, x=..., theta=...)")])
    try:
        with np.load(p, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except (zipfile.BadZipFile, ValueError, EOFError) as exc:
        raise StlError([Diagnostic("E0509", f"not a readable .npz file: {exc}", path=path,
                                   help="write it with numpy.savez(path, x=..., theta=...)")]) \
            from None
    names = list(arrays)
    _check_names(errors, names, [None] * len(names), schema, needed, None, "array")
    errors.raise_any()
    columns: dict[str, np.ndarray] = {}
    for name, a in arrays.items():
        if a.ndim != 1:
            errors.add("E0508", f"array `{name}` has shape {a.shape}; a signal is one "
                       "dimension (one value per step)", help="save each signal as its own "
                       "1-D array")
            continue
        if a.dtype.kind not in "biuf":
            errors.add("E0504", f"array `{name}` holds {a.dtype} values, not numbers",
                       help="save signals as float or int arrays")
            continue
        values = a.astype(np.float64)
        if schema[name].type == "bool" and not np.isin(values, (0.0, 1.0)).all():
            step = int(np.flatnonzero(~np.isin(values, (0.0, 1.0)))[0])
            errors.add("E0504", f"array `{name}` is a bool signal but holds "
                       f"{float(values[step])!r} at step {step}", help="bool signals take 0 or 1")
            continue
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            errors.add("E0506", f"array `{name}` is {float(values[bad[0]])!r} at step {int(bad[0])}"
                       + (f" (and {bad.size - 1} more steps)" if bad.size > 1 else ""),
                       help="stlc eval needs finite values; fix or drop those steps")
            continue
        columns[name] = values
    errors.raise_any()
    lengths = {n: a.shape[0] for n, a in columns.items()}
    if len(set(lengths.values())) > 1:
        errors.add("E0503", "arrays differ in length: " + ", ".join(
            f"`{n}` has {k}" for n, k in lengths.items()),
            help="every signal needs one value per step")
    elif not columns or next(iter(lengths.values())) == 0:
        errors.add("E0505", "the trace is empty: no steps",
                   help="save at least one step per signal")
    errors.raise_any()
    return Trace(path, columns, next(iter(lengths.values())))
