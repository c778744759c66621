"""`stlc monitor` under hostile conditions (issue 30, round three).

`--follow` and log rotation, by fault injection at the poll (the rotation happens while the
monitor waits at the end of the file, within one poll, deterministically): a copytruncate
that rewrites the file larger than the offset read so far, one that rewrites it to the same
length, `mv f f.1` then a new `f`, and `rm f` all end with exit 2 and a line saying what
happened, and what was printed before stays what the old file said (docs/cli.md). Windows far
longer than the monitor holds (`MAX_MONITOR_WINDOW` steps) are refused with a located E0701
before anything is allocated, under a 1 GiB address-space limit, by the CLI and the API alike.
Every file lives in `tmp_path`.
"""

from __future__ import annotations

import io
import os
import resource
import subprocess
import sys
import time
import types
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import stlc
import stlc.commands.monitor as monitor_command
from stlc.cli import IOStreams, main
from stlc.monitor import MAX_MONITOR_WINDOW, Monitor

ROOT = Path(__file__).resolve().parents[1]
SPEC = "signal x: float\nspec s = x < 1\n"


def _follow(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, first: str,
            rotate: Callable[[Path], object]) -> tuple[int, str, str]:
    """Follow a file holding `first`; at the first poll at its end, `rotate(path)`."""
    spec = tmp_path / "s.stl"
    spec.write_text(SPEC, encoding="utf-8")
    trace = tmp_path / "log.csv"
    trace.write_text(first, encoding="utf-8")
    done: list[bool] = []

    def sleep(seconds: float) -> None:
        if not done:
            done.append(True)
            rotate(trace)
        time.sleep(min(seconds, 0.01))

    fake = types.SimpleNamespace(monotonic=time.monotonic, sleep=sleep)
    monkeypatch.setattr(monitor_command, "time", fake)
    out, err = io.StringIO(), io.StringIO()
    status = main(["monitor", str(spec), "--trace", str(trace), "--follow", "--idle-timeout",
                   "0.3"], IOStreams(out, err, io.BytesIO()))
    assert done, "the monitor never waited at the end of the file"
    return status, out.getvalue(), err.getvalue()


def _message(trace: Path, what: str) -> str:
    return f"error: cannot read `{trace}`: {what}\n"


REWRITTEN = ("it was rewritten while it was followed (the bytes already read changed, as when "
             "a log is truncated and written again; start again to monitor the new content)")


def test_copytruncate_rewriting_larger_within_one_poll(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    def copytruncate(path: Path) -> None:
        with path.open("r+", encoding="utf-8") as f:  # truncate in place, then write more
            f.truncate(0)
            f.write("x\n0.25,\n0.305\n0.5\n0.75\n")
    status, out, err = _follow(tmp_path, monkeypatch, "x\n0.5\n", copytruncate)
    assert (status, out) == (2, "step,s\n0,0.5\n")
    assert err == _message(tmp_path / "log.csv", REWRITTEN)


def test_copytruncate_rewriting_the_same_length(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    def same_length(path: Path) -> None:
        with path.open("r+", encoding="utf-8") as f:
            f.truncate(0)
            f.write("x\n0.7\n")
    status, out, err = _follow(tmp_path, monkeypatch, "x\n0.5\n", same_length)
    assert (status, out) == (2, "step,s\n0,0.5\n")
    assert err == _message(tmp_path / "log.csv", REWRITTEN)


def test_rotation_by_rename_then_a_new_file(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    def rename(path: Path) -> None:
        path.rename(path.with_name("log.csv.1"))
        path.write_text("x\n0.9\n", encoding="utf-8")
    status, out, err = _follow(tmp_path, monkeypatch, "x\n0.5\n", rename)
    assert (status, out) == (2, "step,s\n0,0.5\n")
    assert err == _message(tmp_path / "log.csv", "it was rotated while it was followed (the "
                           "path names another file; start again to monitor the new content)")


def test_rotation_by_rename_with_rows_left_in_the_old_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def rename(path: Path) -> None:  # the writer's last rows went to the old file
        with path.open("a", encoding="utf-8") as f:
            f.write("0.25\n")
        path.rename(path.with_name("log.csv.1"))
    status, out, err = _follow(tmp_path, monkeypatch, "x\n0.5\n", rename)
    assert (status, out) == (2, "step,s\n0,0.5\n1,0.75\n")  # read to its end first
    assert err == _message(tmp_path / "log.csv", "it was rotated while it was followed (the "
                           "path was removed or renamed; start again to monitor the new "
                           "content)")


def test_plain_truncation_keeps_its_message(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    status, out, err = _follow(tmp_path, monkeypatch, "x\n0.5\n0.25\n",
                               lambda path: path.write_text("x\n", encoding="utf-8"))
    assert (status, out) == (2, "step,s\n0,0.5\n1,0.75\n")
    assert err == _message(tmp_path / "log.csv", "it was truncated while it was followed "
                           "(start again to monitor the new content)")


def test_appending_is_still_followed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def append(path: Path) -> None:
        with path.open("a", encoding="utf-8") as f:
            f.write("0.25\n" * 3000)  # more than one read, more than the kept tail
    status, out, err = _follow(tmp_path, monkeypatch, "x\n0.5\n", append)
    assert (status, err) == (0, "")
    assert out.splitlines()[1:] == ["0,0.5"] + [f"{k},0.75" for k in range(1, 3001)]


# --------------------------------------------------------------------------------------------
# Memory: a window far longer than the trace
# --------------------------------------------------------------------------------------------


HUGE = ["always[0, 1e12] (x < 1)", "eventually[0, 2e8] (x < 1)", "historically[0, 1e12] (x < 1)",
        "(x < 1) until[0, 1e12] (x > 2)", "once[3000000, 3000001] (x < 1)",
        "(x < 1) since[2000000, 2000002] (x > 2)", "always[0, 600000] always[0, 600000] (x < 1)"]


@pytest.mark.skipif(sys.platform != "linux", reason="RLIMIT_AS is enforced on Linux")
@pytest.mark.parametrize("formula", HUGE)
def test_a_huge_window_is_refused_before_it_is_allocated(tmp_path: Path, formula: str) -> None:
    spec = tmp_path / "s.stl"
    spec.write_text(f"signal x: float\nspec s = {formula}\n", encoding="utf-8")
    limit = 1 << 30  # 1 GiB of address space: numpy, the checker and a few rows fit

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    done = subprocess.run(
        [sys.executable, "-m", "stlc", "monitor", str(spec)], input=b"x\n0.5\n0.25\n2\n",
        capture_output=True, timeout=120, check=False, preexec_fn=cap,
        env={**os.environ, "PYTHONPATH": str(ROOT), "NO_COLOR": "1"})
    err = done.stderr.decode()
    assert (done.returncode, done.stdout) == (1, b""), err
    assert err.startswith("error[E0701]: spec `s` cannot be monitored: a window spans ")
    assert f" --> {spec}:2:" in err and err.endswith(f"{spec}: 1 error\n")


@pytest.mark.parametrize("formula", HUGE)
def test_the_api_refuses_the_same_windows(formula: str) -> None:
    spec = stlc.check(stlc.parse(f"signal x: float\nspec s = {formula}")).spec("s")
    with pytest.raises(stlc.StlError) as info:
        Monitor(spec)
    assert [d.code for d in info.value.diagnostics] == ["E0701"]
    assert stlc.compile(spec)(np.array([[0.5], [2.0]])) is not None  # eval clips it


@pytest.mark.parametrize("formula", [f"always[0, {MAX_MONITOR_WINDOW - 1}] (x < 1)",
                                     f"once[{MAX_MONITOR_WINDOW}, {MAX_MONITOR_WINDOW}] (x < 1)",
                                     "always[1e12, 1e12] (x < 1)", "always (x < 1)"])
def test_windows_up_to_the_limit_are_monitored(formula: str) -> None:
    spec = stlc.check(stlc.parse(f"signal x: float\nspec s = {formula}")).spec("s")
    monitor = Monitor(spec)
    pushed = monitor.push(np.array([[0.5], [0.25]]))
    np.testing.assert_array_equal(np.concatenate([pushed, monitor.close()]),
                                  stlc.compile(spec).signal(np.array([[0.5], [0.25]])))


# --------------------------------------------------------------------------------------------
# Golden outputs of the monitor's own codes
# --------------------------------------------------------------------------------------------

GOLDEN = ROOT / "tests" / "golden_monitor"


@pytest.mark.parametrize("case", sorted(GOLDEN.glob("*.stl")), ids=lambda p: p.stem)
def test_golden_monitor_errors(case: Path, at_root: None,
                               monkeypatch: pytest.MonkeyPatch) -> None:
    """`tests/golden_monitor/<CODE>-<slug>.out` is the exact stderr of `stlc monitor` on the
    `.stl` beside it and an empty trace, from the repository root with `NO_COLOR=1`
    (regenerate with `STLC_UPDATE_GOLDEN=1`, then review the diff)."""
    monkeypatch.delenv("FORCE_COLOR", raising=False)
    monkeypatch.setenv("NO_COLOR", "1")
    relative = case.relative_to(ROOT).as_posix()
    out, err = io.StringIO(), io.StringIO()
    status = main(["monitor", relative], IOStreams(out, err, io.BytesIO()))
    expected = case.with_suffix(".out")
    if os.environ.get("STLC_UPDATE_GOLDEN") == "1":
        expected.write_text(err.getvalue(), encoding="utf-8")
    assert (status, out.getvalue()) == (1, "")
    assert err.getvalue() == expected.read_text(encoding="utf-8")
    assert err.getvalue().startswith(f"error[{case.name[:5]}]")


def test_a_window_at_the_limit_holds_what_docs_say() -> None:
    """docs/errors/E0701.md: a window of `MAX_MONITOR_WINDOW` steps holds 16 MiB a stream
    (two blocks of float64 values), an `until` twice that."""
    import tracemalloc

    for formula, mib in ((f"always[0, {MAX_MONITOR_WINDOW - 1}] (x < 1)", 16),
                         (f"(x < 1) until[0, {MAX_MONITOR_WINDOW - 1}] (x > 2)", 32)):
        spec = stlc.check(stlc.parse(f"signal x: float\nspec s = {formula}")).spec("s")
        tracemalloc.start()
        try:
            monitor = Monitor(spec, batch=1)
            monitor.push(np.zeros((1, 3, 1)))
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert mib * 2**20 <= peak < (mib + 2) * 2**20 * 1.5, (formula, peak / 2**20)
