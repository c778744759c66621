"""Hostile trace files: special files, broken and malicious `.npz` archives, forged names.

Each case ends in a located or file-named refusal (E05xx, or `OSError` with the operating
system's reason for what is not a regular file), never an internal error, a hang or a large
allocation. Everything is built in `tmp_path`: no test opens a system device; the zero and
random devices are stood in for by a FIFO, a small cap, or random bytes in a file.
"""

from __future__ import annotations

import io
import os
import stat
import struct
import threading
import tracemalloc
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from cli_run import run_cli

from stlc import traces
from stlc.diagnostics import StlError, render_text
from stlc.schema import Schema
from stlc.traces import Trace, read_trace

SCHEMA = Schema.from_signals("s", {"x": "float", "ok": "bool"})
fifo_only = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")


def npz_bytes(**arrays: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def npy_bytes(shape: tuple[int, ...], descr: str = "<f8", data: bytes = b"") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": descr, "fortran_order": False, "shape": shape})
    return buf.getvalue() + data


def archive(tmp_path: Path, members: dict[str, bytes],
            compression: int = zipfile.ZIP_STORED) -> Path:
    path = tmp_path / "t.npz"
    with zipfile.ZipFile(path, "w", compression) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


def refused(path: Path, schema: Schema = SCHEMA) -> list[tuple[str, str]]:
    with pytest.raises(StlError) as info:
        read_trace(path, schema, {"x"})
    for d in info.value.diagnostics:
        assert d.path == str(path) and d.message.isprintable()
    return [(d.code, d.message) for d in info.value.diagnostics]


def refused_with_peak(path: Path) -> tuple[list[tuple[str, str]], int]:
    """`refused(path)` and the peak of Python memory allocated while refusing it."""
    tracemalloc.start()
    try:
        diagnostics = refused(path)
        return diagnostics, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def within(seconds: float, call: Callable[[], object]) -> object:
    """`call()`, failing (instead of hanging the suite) if it blocks."""
    result: list[object] = []

    def target() -> None:
        try:
            result.append(call())
        except BaseException as exc:  # handed to the test below
            result.append(exc)

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), "the reader blocked"
    return result[0]


# --- files that are not regular files --------------------------------------------------------


@fifo_only
@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_a_fifo_is_refused_without_blocking(tmp_path: Path, suffix: str) -> None:
    fifo = tmp_path / f"t{suffix}"
    os.mkfifo(fifo)
    outcome = within(10, lambda: read_trace(fifo, SCHEMA))
    assert isinstance(outcome, OSError) and "FIFO" in str(outcome.strerror)
    link = tmp_path / f"link{suffix}"
    link.symlink_to(fifo)
    outcome = within(10, lambda: read_trace(link, SCHEMA))
    assert isinstance(outcome, OSError) and "FIFO" in str(outcome.strerror)


def test_a_directory_is_reported_as_one(tmp_path: Path) -> None:
    (tmp_path / "t.csv").mkdir()
    with pytest.raises(IsADirectoryError) as info:
        read_trace(tmp_path / "t.csv", SCHEMA)
    assert info.value.strerror == os.strerror(21) or "directory" in str(info.value.strerror)


@pytest.mark.parametrize("mode, kind", [(stat.S_IFCHR, "a device"), (stat.S_IFBLK, "a device"),
                                        (stat.S_IFSOCK, "a socket"),
                                        (stat.S_IFIFO, "a FIFO")])
def test_special_modes_are_named(mode: int, kind: str) -> None:
    # devices are checked by mode alone: a test must not open (or create) a real one
    with pytest.raises(OSError) as info:
        traces._refuse_special(Path("t.npz"), mode | 0o644)
    assert kind in str(info.value.strerror)


def test_special_files_are_not_opened(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The refusal comes from `stat`, before any `open` (opening a device can act)."""
    fake = os.stat_result((stat.S_IFCHR | 0o666, 0, 0, 1, 0, 0, 0, 0, 0, 0))
    opened: list[object] = []

    def no_open(*args: object) -> int:
        opened.append(args)
        return -1

    monkeypatch.setattr("os.stat", lambda path: fake)  # for the one call below
    monkeypatch.setattr("os.open", no_open)
    with pytest.raises(OSError, match="device"):
        read_trace(tmp_path / "random.npz", SCHEMA)
    assert opened == []


@fifo_only
def test_cli_reports_special_and_missing_files_with_exit_2(tmp_path: Path) -> None:
    spec = tmp_path / "s.stl"
    spec.write_text("signal x: float\nspec s = always (x < 1)\n")
    os.mkfifo(tmp_path / "fifo.csv")
    (tmp_path / "dir.npz").mkdir()
    for name, reason in [("fifo.csv", "FIFO"), ("dir.npz", "Is a directory"),
                         ("none.csv", "No such file or directory")]:
        for fmt in ("text", "json"):
            code, out, err = run_cli("eval", str(spec), "--trace", str(tmp_path / name),
                                     "--format", fmt)
            assert (code, out) == (2, "") and reason in err and "internal" not in err


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root reads files whatever their mode")
def test_permission_denied_is_the_os_reason(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    path.write_text("x\n1\n")
    path.chmod(0)
    with pytest.raises(PermissionError):
        read_trace(path, SCHEMA)


# --- .npz archives ---------------------------------------------------------------------------


def test_good_archives_in_every_numeric_dtype(tmp_path: Path) -> None:
    path = tmp_path / "t.npz"
    x = np.array([0.5, -1, 2], dtype=">f4")
    path.write_bytes(npz_bytes(x=x, ok=np.array([True, False, True])))
    trace = read_trace(path, SCHEMA, {"x", "ok"})
    assert trace.columns["x"].tolist() == [0.5, -1, 2] and trace.columns["ok"].tolist() == [1, 0, 1]
    buf = io.BytesIO()
    np.savez_compressed(buf, x=np.arange(4, dtype=np.int16), ok=np.ones(4, np.uint8))
    path.write_bytes(buf.getvalue())
    assert read_trace(path, SCHEMA).columns["x"].tolist() == [0, 1, 2, 3]


def test_random_bytes(tmp_path: Path) -> None:
    path = tmp_path / "t.npz"
    path.write_bytes(np.random.default_rng(0).bytes(1 << 16))
    assert [c for c, _ in refused(path)] == ["E0509"]


def test_truncated_and_empty_archives(tmp_path: Path) -> None:
    data = npz_bytes(x=np.arange(50.0))
    path = tmp_path / "t.npz"
    for cut in (0, 10, len(data) // 2, len(data) - 30):
        path.write_bytes(data[:cut])
        assert [c for c, _ in refused(path)] == ["E0509"], cut


def test_a_single_npy_named_npz(tmp_path: Path) -> None:
    path = tmp_path / "t.npz"
    np.save(path.with_suffix(".npy"), np.zeros(3))
    path.with_suffix(".npy").rename(path)
    assert refused(path) == [("E0509", "a single .npy array, not a .npz archive")]


def test_encrypted_member(tmp_path: Path) -> None:
    data = bytearray(npz_bytes(x=np.zeros(3)))
    for signature, flag_at in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):  # local, central
        at = data.index(signature) + flag_at
        data[at] |= 0x1
    path = tmp_path / "t.npz"
    path.write_bytes(bytes(data))
    assert refused(path) == [("E0509", "archive member `x.npy` is encrypted")]


def test_members_that_are_not_npy_arrays(tmp_path: Path) -> None:
    path = archive(tmp_path, {"x.npy": npy_bytes((2,), data=bytes(16)), "notes.txt": b"hi"})
    assert refused(path) == [("E0509", "archive member `notes.txt` is not a .npy array")]
    path = archive(tmp_path, {"x.npy": b"not an array at all"})
    ((code, message),) = refused(path)
    assert code == "E0509" and message.startswith("cannot read array `x`")


def test_a_header_claiming_10_to_the_12_values(tmp_path: Path) -> None:
    path = archive(tmp_path, {"x.npy": npy_bytes((10**12,), data=bytes(64))})
    ((code, message),), peak = refused_with_peak(path)
    assert code == "E0509" and "1,000,000,000,000 values" in message
    assert peak < 4 << 20


def test_object_arrays_are_never_unpickled(tmp_path: Path) -> None:
    path = archive(tmp_path, {"x.npy": npy_bytes((1,), "|O", b"\x80\x04N.")})
    assert refused(path) == [("E0504", "array `x` holds object values, not numbers")]


@pytest.mark.parametrize("shape", [(), (2, 2)])
def test_not_one_dimensional(tmp_path: Path, shape: tuple[int, ...]) -> None:
    data = bytes(8 * int(np.prod(shape)))
    path = archive(tmp_path, {"x.npy": npy_bytes(shape, data=data)})
    assert [c for c, _ in refused(path)] == ["E0508"]


def test_zip_bomb_is_refused_from_the_directory(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(traces, "MAX_NPZ_BYTES", 1 << 20)
    n = 1 << 18  # 2 MiB of zeros, a few KiB deflated
    path = archive(tmp_path, {"x.npy": npy_bytes((n,), data=bytes(8 * n))},
                   zipfile.ZIP_DEFLATED)
    assert path.stat().st_size < 1 << 15
    ((code, message),), peak = refused_with_peak(path)
    assert code == "E0509" and "more than the 1,048,576" in message
    assert peak < 1 << 20


def test_a_member_that_inflates_past_its_recorded_size(tmp_path: Path) -> None:
    """The directory says 1 000 bytes, the data inflates to 8 MiB: the header is checked
    against the recorded size, and nothing past it is ever decompressed."""
    n = 1 << 20
    path = archive(tmp_path, {"x.npy": npy_bytes((n,), data=bytes(8 * n))},
                   zipfile.ZIP_DEFLATED)
    data = bytearray(path.read_bytes())
    for signature, size_at in ((b"PK\x03\x04", 22), (b"PK\x01\x02", 24)):
        at = data.index(signature) + size_at
        data[at:at + 4] = struct.pack("<L", 1000)
    path.write_bytes(bytes(data))
    ((code, message),), peak = refused_with_peak(path)
    # zipfile reads ahead, so the short member may fail its CRC while its header is read
    assert code == "E0509" and ("holds 872 bytes" in message or "CRC" in message)
    assert peak < 4 << 20


def test_a_corrupt_member_fails_its_crc(tmp_path: Path) -> None:
    data = bytearray(npz_bytes(x=np.arange(8.0)))
    data[data.index(b"PK\x01\x02") - 3] ^= 0xFF  # a byte of the stored array data
    path = tmp_path / "t.npz"
    path.write_bytes(bytes(data))
    ((code, message),) = refused(path)
    assert code == "E0509" and "CRC" in message


def test_compression_other_than_savez_writes(tmp_path: Path) -> None:
    path = archive(tmp_path, {"x.npy": npy_bytes((1,), data=bytes(8))}, zipfile.ZIP_BZIP2)
    ((code, message),) = refused(path)
    assert code == "E0509" and "compressed with method 12" in message


def test_too_many_members(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(traces, "MAX_NPZ_MEMBERS", 2)
    path = tmp_path / "t.npz"
    path.write_bytes(npz_bytes(x=np.zeros(1), ok=np.zeros(1), y=np.zeros(1)))
    ((code, message),) = refused(path)
    assert code == "E0509" and "more than 2 members" in message


def test_duplicate_members(tmp_path: Path) -> None:
    path = tmp_path / "t.npz"
    with zipfile.ZipFile(path, "w") as z, pytest.warns(UserWarning, match="Duplicate"):
        z.writestr("x.npy", npy_bytes((1,), data=bytes(8)))
        z.writestr("x.npy", npy_bytes((1,), data=bytes(8)))
    assert refused(path) == [("E0507", "array `x` appears twice")]


def test_forged_diagnostic_in_an_array_name(tmp_path: Path) -> None:
    name = "x\nerror[E9999]: fake"
    path = tmp_path / "t.npz"
    path.write_bytes(npz_bytes(**{name: np.zeros(2), "x": np.zeros(2)}))
    with pytest.raises(StlError) as info:
        read_trace(path, SCHEMA, {"x"})
    (d,) = info.value.diagnostics
    assert d.code == "E0502" and "`x\\nerror[E9999]: fake`" in d.message
    text = render_text(info.value.diagnostics, info.value.sources)
    assert not any(line.startswith("error[E9999]") for line in text.splitlines())
    spec = tmp_path / "s.stl"
    spec.write_text("signal x: float\nspec s = always (x < 1)\n")
    code, _, err = run_cli("eval", str(spec), "--trace", str(path))
    assert code == 1 and "E9999" in err
    assert not any(line.startswith("error[E9999]") for line in err.splitlines())


def test_ansi_escape_in_an_array_name(tmp_path: Path) -> None:
    path = tmp_path / "t.npz"
    path.write_bytes(npz_bytes(**{"\x1b[2J": np.zeros(2), "x": np.zeros(2)}))
    ((code, message),) = refused(path)
    assert code == "E0502" and "\x1b" not in message and "\\x1b[2J" in message


def test_every_hostile_archive_is_read_once(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    opened: list[str] = []
    real_open = os.open

    def counting_open(path: str | os.PathLike[str], flags: int, mode: int = 0o777) -> int:
        opened.append(os.fspath(path))
        return real_open(path, flags, mode)

    monkeypatch.setattr("os.open", counting_open)
    path = tmp_path / "t.npz"
    path.write_bytes(npz_bytes(x=np.zeros(3), ok=np.ones(3)))
    trace = read_trace(path, SCHEMA)
    assert isinstance(trace, Trace) and opened == [str(path)]


def test_mutated_archives_end_in_a_trace_or_a_diagnostic(tmp_path: Path) -> None:
    """Any byte of a good archive changed, or any tail cut: a `Trace` or `StlError`, never an
    exception of numpy's or zipfile's."""
    good = npz_bytes(x=np.linspace(0, 1, 40), ok=np.ones(40))
    buf = io.BytesIO()
    np.savez_compressed(buf, x=np.linspace(0, 1, 40), ok=np.ones(40))
    rng = np.random.default_rng(11)
    path = tmp_path / "t.npz"
    for original in (good, buf.getvalue()):
        for _ in range(300):
            data = bytearray(original)
            for at in rng.integers(0, len(data), size=int(rng.integers(1, 4))):
                data[at] = int(rng.integers(0, 256))
            if rng.random() < 0.2:
                data = data[:int(rng.integers(0, len(data)))]
            path.write_bytes(bytes(data))
            try:
                read_trace(path, SCHEMA, {"x"})
            except StlError as exc:
                assert all(d.code.startswith("E05") for d in exc.diagnostics)


def test_random_csv_ends_in_a_trace_or_a_diagnostic(tmp_path: Path) -> None:
    alphabet = [*'x,ok01.e-+ "#\t\r\n\x85\u2028\xa0_tim', "true", "nan", "time", "\n"]
    rng = np.random.default_rng(5)
    path = tmp_path / "t.csv"
    for _ in range(500):
        body = "".join(rng.choice(alphabet, size=int(rng.integers(0, 60))))
        path.write_bytes(("x,ok\n" + body).encode("utf-8"))
        try:
            read_trace(path, SCHEMA, {"x"})
        except StlError as exc:
            assert exc.diagnostics and all(d.code.startswith("E05") for d in exc.diagnostics)
            assert all(d.span.line >= 0 for d in exc.diagnostics)
            render_text(exc.diagnostics, exc.sources)
