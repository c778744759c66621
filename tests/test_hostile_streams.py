"""The `stlc` CLI's streams and files under hostile conditions (issue 30, round three).

Standard output that is full (the OS refuses a write: simulated in-process) or closed (a child
started with its descriptor 1 closed, or a pipe whose reader is gone) ends with exit 2 or 0
and one line, never exit 101 or a traceback; a spec or schema path naming a FIFO no program
writes to is refused at once instead of waiting forever; `-o` into a folder that does not
exist is refused, not created; schema text reaching the terminal through `eval --explain` is
escaped. Every file and FIFO lives in `tmp_path`; no test touches a real device node.
"""

from __future__ import annotations

import errno
import io
import os
import subprocess
import sys
import threading
from pathlib import Path
from typing import BinaryIO, cast

import pytest

from stlc.cli import IOStreams, entry, main
from stlc.diagnostics import StlError
from stlc.schema import Schema

ROOT = Path(__file__).resolve().parents[1]
GOOD = "signal x: float\nspec s = always (x < 1)\n"
FORGED = "\x1b[2J\nerror[E9999]: forged"


@pytest.fixture
def files(tmp_path: Path) -> dict[str, str]:
    spec = tmp_path / "g.stl"
    spec.write_text(GOOD, encoding="utf-8")
    trace = tmp_path / "t.csv"
    trace.write_text("x\n0.1\n0.2\n", encoding="utf-8")
    return {"spec": str(spec), "trace": str(trace)}


def commands(f: dict[str, str]) -> list[list[str]]:
    """One run of every command that writes its results on stdout."""
    return [["check", f["spec"]], ["fmt", f["spec"]], ["explain", "E0101"],
            ["compile", f["spec"]], ["eval", f["spec"], "--trace", f["trace"]],
            ["eval", f["spec"], "--trace", f["trace"], "--explain"],
            ["monitor", f["spec"], "--trace", f["trace"]]]


class _FullDisk(io.RawIOBase):
    """A stdout whose every write the OS refuses, as on a full disk (ENOSPC)."""

    def writable(self) -> bool:
        return True

    def write(self, b: object) -> int:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_stdout_full_is_an_io_error_for_every_command(
        files: dict[str, str], monkeypatch: pytest.MonkeyPatch) -> None:
    full = io.TextIOWrapper(cast(BinaryIO, _FullDisk()), write_through=True)
    monkeypatch.setattr(sys, "stdout", full)
    for argv in commands(files):
        err = io.StringIO()
        status = main(argv, IOStreams(err=err))
        assert (status, err.getvalue()) == (
            2, "error: cannot write standard output: No space left on device\n"), argv


class _BufferedFull:
    """A buffered stdout: writes are kept, and the flush at the end fails (ENOSPC)."""

    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def fileno(self) -> int:
        raise io.UnsupportedOperation("fileno")


def test_stdout_failing_at_the_last_flush_is_reported_by_entry(
        files: dict[str, str], monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(sys, "argv", ["stlc", "check", files["spec"]])
    monkeypatch.setattr(sys, "stdout", _BufferedFull())
    with pytest.raises(SystemExit) as info:
        entry()
    assert info.value.code == 2
    assert capsys.readouterr().err == (
        "error: cannot write standard output: No space left on device\n")


def _child(argv: list[str], **kwargs: object) -> subprocess.CompletedProcess[bytes]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "stlc", *argv], env=env,  # type: ignore[call-overload, no-any-return]
                          stderr=subprocess.PIPE, timeout=120, check=False, **kwargs)


@pytest.mark.skipif(os.name != "posix", reason="closes a descriptor in the child")
def test_stdout_closed_is_an_io_error_for_every_command(files: dict[str, str]) -> None:
    for argv in commands(files)[:4]:  # one child each: the slow ones are covered in-process
        done = _child(argv, preexec_fn=lambda: os.close(1))
        assert (done.returncode, done.stderr) == (
            2, b"error: cannot write standard output: it is closed\n"), argv


def test_stdout_closed_in_process(files: dict[str, str],
                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "stdout", None)
    for argv in commands(files):
        err = io.StringIO()
        assert main(argv, IOStreams(err=err)) == 2, argv
        assert err.getvalue() == "error: cannot write standard output: it is closed\n"


@pytest.mark.skipif(os.name != "posix", reason="needs pipes with SIGPIPE semantics")
def test_a_reader_that_went_away_ends_quietly(tmp_path: Path) -> None:
    spec = tmp_path / "many.stl"
    spec.write_text("".join(f"signal x{i}: float\n" for i in range(300))
                    + "spec s = always (x0 < 1)\n", encoding="utf-8")
    read, write = os.pipe()
    os.close(read)  # nobody will ever read: every write is EPIPE
    try:
        done = _child(["fmt", str(spec)], stdout=write)
    finally:
        os.close(write)
    assert (done.returncode, done.stderr) == (0, b"")


# --------------------------------------------------------------------------------------------
# FIFOs without a writer
# --------------------------------------------------------------------------------------------


fifo_only = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")


@fifo_only
@pytest.mark.parametrize("argv", [["check"], ["fmt"], ["fmt", "--write"], ["fmt", "--check"],
                                  ["eval", "--trace", "t.csv"], ["compile"]])
def test_a_spec_fifo_without_a_writer_is_refused_at_once(tmp_path: Path,
                                                         argv: list[str]) -> None:
    (tmp_path / "t.csv").write_text("x\n0.1\n", encoding="utf-8")
    fifo = tmp_path / "a.stl"
    os.mkfifo(fifo)
    argv = [a.replace("t.csv", str(tmp_path / "t.csv")) for a in argv]
    err = io.StringIO()
    status = main([argv[0], str(fifo), *argv[1:]], IOStreams(io.StringIO(), err))
    assert status == 2
    assert err.getvalue() == (f"error: cannot read `{fifo}`: it is a FIFO (named pipe) that "
                              "no program is writing to\n")


@fifo_only
def test_a_schema_fifo_without_a_writer_is_refused_at_once(tmp_path: Path) -> None:
    schema = tmp_path / "mine.schema.toml"
    os.mkfifo(schema)
    err = io.StringIO()  # the command line names no FIFO as a schema; the API may
    assert main(["check", "--schema", str(schema), "x.stl"], IOStreams(err=err)) == 2
    assert err.getvalue() == f"error: no schema file `{schema}`\n"
    with pytest.raises(StlError) as info:
        Schema.load(schema)
    assert [d.code for d in info.value.diagnostics] == ["E0402"]
    assert "no program is writing to" in info.value.diagnostics[0].message


@fifo_only
def test_a_fifo_with_a_writer_is_read_to_its_end(tmp_path: Path) -> None:
    fcntl = pytest.importorskip("fcntl")
    termios = pytest.importorskip("termios")
    fifo = tmp_path / "a.stl"
    os.mkfifo(fifo)
    writer = os.open(fifo, os.O_RDWR)  # a writer end held open (Linux allows O_RDWR)
    os.write(writer, GOOD.encode())

    def close_once_read() -> None:  # the reader has the bytes: end the stream
        unread = bytearray(4)
        while True:
            fcntl.ioctl(writer, termios.FIONREAD, unread)
            if int.from_bytes(unread, sys.byteorder) == 0:
                os.close(writer)
                return
            threading.Event().wait(0.01)

    thread = threading.Thread(target=close_once_read)
    thread.start()
    out = io.StringIO()
    status = main(["check", str(fifo)], IOStreams(out, io.StringIO()))
    thread.join()
    assert status == 0 and out.getvalue() == f"{fifo}: ok (1 spec, 1 inline signal)\n"


# --------------------------------------------------------------------------------------------
# Outputs into a folder that does not exist
# --------------------------------------------------------------------------------------------


def test_compile_into_a_missing_folder_is_refused(tmp_path: Path, files: dict[str, str]) -> None:
    target = tmp_path / "nofolder" / "x.py"
    err = io.StringIO()
    assert main(["compile", files["spec"], "-o", str(target)], IOStreams(err=err)) == 2
    assert err.getvalue() == (f"error: cannot write `{target}`: there is no folder "
                              f"`{target.parent}` (create it first)\n")
    assert not target.parent.exists()


def test_plot_into_a_missing_folder_is_refused(tmp_path: Path, files: dict[str, str]) -> None:
    pytest.importorskip("matplotlib")
    target = tmp_path / "nofolder" / "x.png"
    err = io.StringIO()
    status = main(["plot", files["spec"], "--trace", files["trace"], "-o", str(target)],
                  IOStreams(err=err))
    assert status == 2 and "there is no folder" in err.getvalue()
    assert not target.parent.exists()


# --------------------------------------------------------------------------------------------
# Terminal injection through schema text
# --------------------------------------------------------------------------------------------


def test_eval_explain_escapes_schema_units(tmp_path: Path) -> None:
    unit = FORGED.replace("\x1b", "\\u001b").replace("\n", "\\n")
    (tmp_path / "mine.schema.toml").write_text(
        f'name = "mine"\n[[signals]]\nname = "x"\nunit = "{unit}"\n', encoding="utf-8")
    spec = tmp_path / "a.stl"
    spec.write_text("schema mine\nspec s = always (x < 1)\n", encoding="utf-8")
    trace = tmp_path / "t.csv"
    trace.write_text("x\n0.5\n0.25\n", encoding="utf-8")
    out, err = io.StringIO(), io.StringIO()
    status = main(["eval", str(spec), "--trace", str(trace), "--explain"], IOStreams(out, err))
    assert (status, err.getvalue()) == (0, "")
    text = out.getvalue()
    assert "\x1b" not in text
    assert not any(line.startswith("error[") for line in text.splitlines())
    assert "(x = 0.5 \\x1b[2J\\nerror[E9999]: forged)" in text
