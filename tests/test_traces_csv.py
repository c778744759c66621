"""The CSV trace reader (`stlc.traces`): the dialect, lines, numbers, time and index columns.

docs/traces.md is the contract; each rule there has a case here. Every file is written in
`tmp_path`; endless input is a stream object, never a system device.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import numpy as np
import pytest

from stlc import traces
from stlc.diagnostics import StlError, render_text
from stlc.schema import Schema
from stlc.traces import Trace, read_csv, read_trace

SCHEMA = Schema.from_signals("s", {"x": "float", "ok": "bool"})
TIMED = Schema.from_signals("timed", {"x": "float", "ok": "bool"}, dt=0.02)


def read(tmp_path: Path, text: str | bytes, schema: Schema = SCHEMA) -> Trace:
    path = tmp_path / "t.csv"
    if isinstance(text, str):
        path.write_bytes(text.encode("utf-8"))
    else:
        path.write_bytes(text)
    return read_trace(path, schema, {"x", "ok"})


def errors(tmp_path: Path, text: str | bytes, schema: Schema = SCHEMA) -> StlError:
    with pytest.raises(StlError) as info:
        read(tmp_path, text, schema)
    return info.value


def codes(error: StlError) -> list[str]:
    return [d.code for d in error.diagnostics]


def test_quoted_header_and_values(tmp_path: Path) -> None:
    trace = read(tmp_path, '"x","ok"\n"0.5","true"\n" 0.25",0\n')
    assert trace.steps == 2 and list(trace.columns) == ["x", "ok"]
    assert trace.columns["x"].tolist() == [0.5, 0.25] and trace.columns["ok"].tolist() == [1, 0]


def test_bad_quoting_is_located(tmp_path: Path) -> None:
    error = errors(tmp_path, 'x,ok\n0.5,1\n"0.5"1,1\n')
    (d,) = error.diagnostics
    assert d.code == "E0509" and d.span.line == 3 and "not valid CSV" in d.message


def test_comments_and_blank_lines_are_skipped_anywhere(tmp_path: Path) -> None:
    trace = read(tmp_path, "# made by hand\n\n  # indented\nx,ok\n\n0.5,1\n# between\n \t\n1,0\n")
    assert trace.columns["x"].tolist() == [0.5, 1.0]


@pytest.mark.parametrize("end", ["\n", "\r\n", "\r"], ids=["lf", "crlf", "cr"])
def test_line_endings_read_alike_and_locate_alike(tmp_path: Path, end: str) -> None:
    good = end.join(["x,ok", "0.5,1", "1,0", ""])
    assert read(tmp_path, good).columns["x"].tolist() == [0.5, 1.0]
    (d,) = errors(tmp_path, end.join(["x,ok", "0.5,1", "abc,0", ""])).diagnostics
    assert (d.code, d.span.line, d.span.column) == ("E0504", 3, 1)


def test_unicode_line_separator_in_a_comment_is_not_a_line_break(tmp_path: Path) -> None:
    # str.splitlines() would make `y,z` a line of its own, and so the header
    trace = read(tmp_path, "# logged\u2028y,z\nx,ok\n0.5,1\n")
    assert list(trace.columns) == ["x", "ok"]


@pytest.mark.parametrize("char", ["\x85", "\x0c", "\x0b", "\u2029", "\x1c"])
def test_other_separators_stay_inside_their_line(tmp_path: Path, char: str) -> None:
    error = errors(tmp_path, f"x,ok\n0.5{char}0.25,1\n1,0\n")
    (d,) = error.diagnostics
    assert (d.code, d.span.line, d.span.column) == ("E0504", 2, 1)
    text = render_text(error.diagnostics, error.sources)
    assert "2 | " in text and "3 | " not in text  # the quoted line is the row's own line


@pytest.mark.parametrize("field, value", [
    ("1e-3", 1e-3), ("-0.5", -0.5), ("+2", 2.0), (".5", 0.5), ("1.", 1.0), ("-2.5E+07", -2.5e7),
    ("  0.25 ", 0.25), ("\t3\t", 3.0), ('"4"', 4.0), ("007", 7.0),
])
def test_numbers_csv_writers_emit(tmp_path: Path, field: str, value: float) -> None:
    assert read(tmp_path, f"x,ok\n{field},1\n").columns["x"].tolist() == [value]


@pytest.mark.parametrize("field, hint", [
    ("1_000", "digit separators"), ("\u0663", "U+0663"), ("\xa00.5", "U+00A0"),
    ("0.5\xa0", "U+00A0"), ("\u20070.5", "U+2007"), ("０.5", "U+FF10"), ("0x10", "decimal"),
    ("1e", "decimal"), ("--1", "decimal"), ("1,5e", None), ("abc", "decimal"),
])
def test_what_float_would_take_but_writers_do_not_emit_is_refused(
        tmp_path: Path, field: str, hint: str | None) -> None:
    error = errors(tmp_path, f"x,ok\n{field},1\n")
    if hint is None:  # a comma too many: the row is ragged instead
        assert codes(error) == ["E0503"]
        return
    (d,) = error.diagnostics
    assert d.code == "E0504" and d.span.line == 2 and hint in d.help
    assert d.message.isprintable()


@pytest.mark.parametrize("field", ["nan", "NaN", "inf", "-Infinity", "+INF", "1e999"])
def test_non_finite_values_are_read_then_refused(tmp_path: Path, field: str) -> None:
    assert codes(errors(tmp_path, f"x,ok\n{field},1\n")) == ["E0506"]


@pytest.mark.parametrize("field, value", [("True", 1.0), ("false", 0.0), (" 1 ", 1.0),
                                          ("0.0", 0.0)])
def test_bools(tmp_path: Path, field: str, value: float) -> None:
    assert read(tmp_path, f"x,ok\n0,{field}\n").columns["ok"].tolist() == [value]


def test_pandas_index_column(tmp_path: Path) -> None:
    trace = read(tmp_path, ",x,ok\n0,0.5,1\n1,0.25,0\n2,1,1\n")
    assert list(trace.columns) == ["x", "ok"] and trace.steps == 3
    assert read(tmp_path, ",x,ok\n100,0.5,1\n101,0.25,0\n").steps == 2  # a slice of a frame


@pytest.mark.parametrize("index, line, column", [("0 1 3", 4, 1), ("0 0 1", 3, 1),
                                                 ("1 0 2", 3, 1), ("0 0.5 1", 3, 1)])
def test_index_column_must_count_steps(tmp_path: Path, index: str, line: int,
                                       column: int) -> None:
    rows = "".join(f"{i},0.5,1\n" for i in index.split())
    (d,) = errors(tmp_path, ",x,ok\n" + rows).diagnostics
    assert (d.code, d.span.line, d.span.column) == ("E0510", line, column)
    assert "reset_index" in d.help


def test_only_the_first_column_may_be_unnamed(tmp_path: Path) -> None:
    (d,) = errors(tmp_path, "x,,ok\n0.5,1,1\n").diagnostics
    assert d.code == "E0504" and d.span.column == 3 and "empty column name" in d.message


def test_time_column_with_dt(tmp_path: Path) -> None:
    trace = read(tmp_path, "time,x,ok\n0,0.5,1\n0.02,0.25,0\n0.04,1,1\n", TIMED)
    assert list(trace.columns) == ["x", "ok"] and trace.steps == 3
    # any start, printed with a few digits, and jitter well under dt
    jittered = "time,x,ok\n12.5,0,1\n12.520001,0,1\n12.539999,0,1\n12.56,0,1\n"
    assert read(tmp_path, jittered, TIMED).steps == 4
    long = "time,x,ok\n" + "".join(f"{k * 0.02:.6f},0,1\n" for k in range(5000))
    assert read(tmp_path, long, TIMED).steps == 5000  # no drift from summing dt


@pytest.mark.parametrize("times, row", [("0 0.02 0.06", 3), ("0 0.02 0.02", 3),
                                        ("0 0.04 0.08", 2), ("0 0.021 0.04", 2)])
def test_time_column_must_follow_dt(tmp_path: Path, times: str, row: int) -> None:
    rows = "".join(f"0.5,{t},1\n" for t in times.split())
    (d,) = errors(tmp_path, "x,time,ok\n" + rows, TIMED).diagnostics
    assert (d.code, d.span.line, d.span.column) == ("E0510", row + 1, 5)
    assert f"row {row}:" in d.message and "dt = 0.02" in d.message


def test_time_column_without_dt_counts_steps(tmp_path: Path) -> None:
    assert read(tmp_path, "time,x,ok\n0,0.5,1\n1,0.25,0\n").steps == 2
    (d,) = errors(tmp_path, "time,x,ok\n0,0.5,1\n0.02,0.25,0\n").diagnostics
    assert d.code == "E0510" and d.span.line == 3 and "no `dt`" in d.help


def test_a_signal_called_time_is_a_signal(tmp_path: Path) -> None:
    schema = Schema.from_signals("s", {"time": "float", "x": "float"}, dt=0.5)
    trace = read_trace(_write(tmp_path, "time,x\n7,0\n3,1\n"), schema, {"time", "x"})
    assert trace.columns["time"].tolist() == [7.0, 3.0]


def test_two_time_columns(tmp_path: Path) -> None:
    assert codes(errors(tmp_path, "time,x,ok,time\n0,0,1,0\n")) == ["E0507"]


def test_unknown_first_column_hints_at_time(tmp_path: Path) -> None:
    (d,) = errors(tmp_path, "step,x,ok\n0,0,1\n").diagnostics
    assert d.code == "E0502" and "named `time`" in d.help


def test_names_and_values_are_escaped(tmp_path: Path) -> None:
    error = errors(tmp_path, "x,\x1b[31mred,ok\n0,0,1\n")
    text = render_text(error.diagnostics, error.sources)
    assert "\x1b" not in text and "\\x1b[31mred" in text
    error = errors(tmp_path, "x,ok\n\x1b]0;title\x07,1\n")
    (d,) = error.diagnostics
    assert "\x1b" not in d.message and "\\x1b]0;title\\x07" in d.message
    assert "\x1b" not in render_text(error.diagnostics, error.sources)


def test_size_cap(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(traces, "MAX_CSV_BYTES", 64)
    body = "x,ok\n" + "0.5,1\n" * 9  # 59 bytes
    assert read(tmp_path, body).steps == 9
    (d,) = errors(tmp_path, body + "0.25,1\n").diagnostics  # 66 bytes
    assert d.code == "E0509" and "larger than 64 bytes" in d.message


class _Endless(io.RawIOBase):
    """A stream that never ends, as the zero device would be."""

    def __init__(self) -> None:
        self.read_so_far = 0

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: bytearray) -> int:  # type: ignore[override]
        n = len(buffer)
        buffer[:n] = b"0" * n
        self.read_so_far += n
        return n


def test_an_endless_stream_is_refused_after_the_cap(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(traces, "MAX_CSV_BYTES", 1 << 16)
    stream = _Endless()
    with pytest.raises(StlError) as info:
        read_csv(stream, "<stdin>", SCHEMA, {"x"})  # type: ignore[arg-type]
    assert codes(info.value) == ["E0509"]
    assert stream.read_so_far <= (1 << 16) + 1


def test_read_csv_from_a_stream() -> None:
    trace = read_csv(io.BytesIO(b"\xef\xbb\xbfx,ok\r\n0.5,1\r\n"), "<stdin>", SCHEMA, {"x"})
    assert trace.path == "<stdin>" and trace.columns["x"].tolist() == [0.5]


def test_not_utf8_and_binary(tmp_path: Path) -> None:
    assert codes(errors(tmp_path, b"x,ok\n\xff,1\n")) == ["E0509"]
    buf = io.BytesIO()
    np.savez(buf, x=np.zeros(2))
    (d,) = errors(tmp_path, buf.getvalue()).diagnostics
    assert d.code == "E0509" and "numpy file" in d.message


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "t.csv"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_quote_left_open_is_located_not_joined_to_the_next_row(tmp_path: Path) -> None:
    (d,) = errors(tmp_path, 'x,ok\n0.5,1\n"0.5,1\n0.25,0\n').diagnostics
    assert (d.code, d.span.line) == ("E0509", 3)


@pytest.mark.parametrize("column, bad", [(0, "abc"), (0, "1e999"), (1, "2"), (0, "")])
def test_one_bad_value_in_a_long_column_is_found_and_located(tmp_path: Path, column: int,
                                                              bad: str) -> None:
    rows = [["0.5", "1"] for _ in range(1000)]
    rows[699][column] = bad
    (d,) = errors(tmp_path, "x,ok\n" + "".join(",".join(r) + "\n" for r in rows)).diagnostics
    assert d.code in ("E0504", "E0506") and (d.span.line, d.span.column) == (701, 1 + 4 * column)
    assert d.message.startswith("row 700: ")


def test_errors_are_reported_in_row_order_across_columns(tmp_path: Path) -> None:
    error = errors(tmp_path, "x,ok\n0,2\nabc,1\n0,yes\n")
    assert [(d.span.line, d.span.column) for d in error.diagnostics] == [(2, 3), (3, 1), (4, 3)]


@pytest.mark.parametrize("schema", [SCHEMA, TIMED], ids=["steps", "dt"])
def test_time_near_the_largest_double_warns_nothing(tmp_path: Path, schema: Schema) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        error = errors(tmp_path, "time,x,ok\n1.7976931348623157e308,0,1\n1.7e308,0,1\n", schema)
    assert codes(error) == ["E0510"]
