"""Timestamped traces read for dense time (`dense=True`, what `stlc eval --interpolation`
reads): an irregular `time` column or `.npz` array, strictly increasing, returned beside the
signals; discrete reading stays exactly as it was."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stlc.diagnostics import StlError
from stlc.schema import Schema
from stlc.traces import read_trace

NO_DT = Schema.from_signals("plain", {"x": "float", "ok": "bool"})
WITH_DT = Schema.from_signals("timed", {"x": "float", "ok": "bool"}, dt=0.5)


def write(tmp_path: Path, text: str, name: str = "t.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def dense_error(path: Path, schema: Schema = NO_DT) -> StlError:
    with pytest.raises(StlError) as info:
        read_trace(path, schema, {"x"}, dense=True)
    return info.value


def test_an_irregular_time_column_is_read_as_it_is(tmp_path: Path) -> None:
    path = write(tmp_path, "time,x,ok\n-1.5,0.1,1\n-1.25,0.2,0\n3e2,0.3,true\n")
    trace = read_trace(path, NO_DT, {"x"}, dense=True)
    assert trace.time is not None and trace.time.dtype == np.float64
    assert trace.time.tolist() == [-1.5, -1.25, 300.0]
    assert list(trace.columns) == ["x", "ok"] and trace.steps == 3
    # the same file in discrete time: `time` counts steps without `dt`, so E0510 as before
    with pytest.raises(StlError) as info:
        read_trace(path, NO_DT, {"x"})
    assert [d.code for d in info.value.diagnostics] == ["E0510"]
    assert "--interpolation constant|linear" in info.value.diagnostics[0].help


def test_a_pandas_frame_after_dropna_keeps_its_index_gaps(tmp_path: Path) -> None:
    path = write(tmp_path, ",time,x\n0,0.0,1.0\n3,0.031,2.0\n4,0.047,3.0\n")
    trace = read_trace(path, NO_DT, {"x"}, dense=True)
    assert trace.time is not None and trace.time.tolist() == [0.0, 0.031, 0.047]
    assert list(trace.columns) == ["x"]


@pytest.mark.parametrize(("times", "row", "shown"), [
    ("0,1,1", 3, "1"), ("0,2,1", 3, "1"), ("5,4,6", 2, "4")])
def test_time_must_increase_strictly_at_the_row(tmp_path: Path, times: str, row: int,
                                               shown: str) -> None:
    rows = "".join(f"{t},0.5\n" for t in times.split(","))
    error = dense_error(write(tmp_path, "time,x\n" + rows))
    (d,) = error.diagnostics
    assert d.code == "E0510" and d.message.startswith(f"row {row}: `time` is {shown}, not after")
    assert d.span.line == row + 1 and d.span.column == 1


def test_non_finite_time_is_e0506(tmp_path: Path) -> None:
    error = dense_error(write(tmp_path, "time,x\n0,1\nnan,2\n"))
    assert [d.code for d in error.diagnostics] == ["E0506"]
    assert "column `time`" in error.diagnostics[0].message


def test_without_a_time_column_dt_gives_the_times(tmp_path: Path) -> None:
    path = write(tmp_path, "x\n1\n2\n3\n")
    trace = read_trace(path, WITH_DT, {"x"}, dense=True)
    assert trace.time is not None and trace.time.tolist() == [0.0, 0.5, 1.0]
    (d,) = dense_error(path).diagnostics
    assert d.code == "E0501" and "no `time` column" in d.message and d.span.line == 1


def test_discrete_reading_has_no_time(tmp_path: Path) -> None:
    trace = read_trace(write(tmp_path, "time,x\n0,1\n0.5,2\n"), WITH_DT, {"x"})
    assert trace.time is None and trace.steps == 2


def test_npz_takes_a_time_array(tmp_path: Path) -> None:
    path = tmp_path / "t.npz"
    np.savez(path, time=np.array([0.0, 0.1, 0.35]), x=np.array([1.0, 2.0, 3.0]))
    trace = read_trace(path, NO_DT, {"x"}, dense=True)
    assert trace.time is not None and trace.time.tolist() == [0.0, 0.1, 0.35]
    assert list(trace.columns) == ["x"]
    # discrete reading: `time` is no signal, as before
    with pytest.raises(StlError) as info:
        read_trace(path, NO_DT, {"x"})
    assert [d.code for d in info.value.diagnostics] == ["E0502"]


@pytest.mark.parametrize(("time", "code"), [
    ([0.0, 0.2, 0.2], "E0510"), ([0.0, np.inf, 3.0], "E0506"), ([0.0, 1.0], "E0503")])
def test_npz_time_is_checked(tmp_path: Path, time: list[float], code: str) -> None:
    path = tmp_path / "t.npz"
    np.savez(path, time=np.array(time), x=np.array([1.0, 2.0, 3.0]))
    assert [d.code for d in dense_error(path).diagnostics] == [code]


def test_npz_without_time_needs_dt(tmp_path: Path) -> None:
    path = tmp_path / "t.npz"
    np.savez(path, x=np.array([1.0, 2.0]))
    assert [d.code for d in dense_error(path).diagnostics] == ["E0501"]
    trace = read_trace(path, WITH_DT, {"x"}, dense=True)
    assert trace.time is not None and trace.time.tolist() == [0.0, 0.5]
