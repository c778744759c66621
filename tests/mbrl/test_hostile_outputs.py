"""Races and kills around mbrl's outputs (issue 30, items 7 and 8).

- Several writers that find the same stale claim (a killed writer's `.NAME.lock`) take it over
  at once: exactly one may hold it at any time. Every file-system call of `mbrl.outputs` is
  slowed by a random jitter, so the writers interleave at every step of the takeover, and each
  holder publishes slowly (a slowed hold), counting how many are inside at once.
- A kill between the two steps of the no-hard-link publication must not leave a 0-byte file
  that the rerun refuses.

`STLC_REPEAT=100 pytest tests/mbrl/test_hostile_outputs.py` runs each race and kill 100 times
(the issue's bar: 100 passes in a row).
"""

from __future__ import annotations

import errno
import os
import random
import signal
import stat
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import pytest

import mbrl.data
import mbrl.outputs
from mbrl.outputs import claim, publish_stage
from stlc.files import OutputError, publish_text
from tests.mbrl.mbrl_cli import run_mbrl

REPEAT = range(int(os.environ.get("STLC_REPEAT", "1")))
ROOT = Path(__file__).resolve().parents[2]


def dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def jittered_os(monkeypatch: pytest.MonkeyPatch, seed: int) -> None:
    """`mbrl.outputs` sees an `os` whose every call first sleeps 0-3 ms (seeded)."""
    rng = random.Random(seed)
    lock = threading.Lock()

    def slowed(function):  # type: ignore[no-untyped-def]
        def call(*args, **kwargs):  # type: ignore[no-untyped-def]
            with lock:
                pause = rng.random() * 0.003
            time.sleep(pause)
            return function(*args, **kwargs)
        return call

    fake = types.SimpleNamespace(**{name: getattr(os, name) for name in dir(os)
                                    if not name.startswith("__")})
    for name in ("open", "unlink", "rename", "link", "lstat", "stat", "fstat", "close",
                 "write", "ftruncate", "replace"):
        setattr(fake, name, slowed(getattr(os, name)))
    monkeypatch.setattr(mbrl.outputs, "os", fake)


@pytest.mark.parametrize("trial", REPEAT)
def test_writers_that_find_one_stale_claim_take_it_one_at_a_time(
        trial: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    jittered_os(monkeypatch, trial)
    marker = tmp_path / "model.pt"
    (tmp_path / ".model.pt.lock").write_text(f"{dead_pid()}\n")  # a killed writer's claim
    writers = 6
    barrier = threading.Barrier(writers)
    inside, most, published = [0], [0], []
    count = threading.Lock()

    def slow_hold(k: int):  # type: ignore[no-untyped-def]
        def write(tmp: Path) -> None:
            with count:
                inside[0] += 1
                most[0] = max(most[0], inside[0])
            time.sleep(0.02)
            Path(tmp).write_text(f"w{k}")
            with count:
                inside[0] -= 1
        return write

    def writer(k: int) -> None:
        barrier.wait()
        try:
            publish_stage(marker, slow_hold(k), [(tmp_path / "model_losses.json",
                                                  slow_hold(k))])
            published.append(f"w{k}")
        except OutputError as exc:
            assert "is being written by another process" in str(exc) \
                or "already exists" in str(exc), exc

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(writers)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert most[0] == 1, f"{most[0]} writers held the claim at once"
    assert len(published) == 1, published
    assert marker.read_text() == (tmp_path / "model_losses.json").read_text() == published[0]
    assert not (tmp_path / ".model.pt.lock").exists()


HOLD = """
import sys, time
from pathlib import Path
from mbrl.outputs import claim
with claim(Path(sys.argv[1])):
    print("held", flush=True)
    time.sleep(60)
"""


@pytest.mark.parametrize("trial", REPEAT)
def test_a_killed_holders_claim_is_free_and_a_live_one_is_not(trial: int,
                                                              tmp_path: Path) -> None:
    marker = tmp_path / "results.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(marker)], env=env,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline() == "held\n"
        with pytest.raises(OutputError, match=rf"being written by another process \(pid "
                                              rf"{proc.pid}\)"):
            publish_stage(marker, lambda tmp: Path(tmp).write_text("x"))
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert (tmp_path / ".results.json.lock").exists()  # the killed writer's claim, left behind
    publish_stage(marker, lambda tmp: Path(tmp).write_text("x"))
    assert marker.read_text() == "x" and not (tmp_path / ".results.json.lock").exists()


def test_a_claim_that_is_a_symlink_is_refused(tmp_path: Path) -> None:
    target = tmp_path / "elsewhere"
    (tmp_path / ".m.lock").symlink_to(target)
    with pytest.raises(OutputError, match="cannot write"), claim(tmp_path / "m"):
        pass
    assert not target.exists()


# -- the no-hard-link fallback of stlc.files.publish, killed between its two steps -------------
KILLED_AT_THE_MOVE = """
import errno, os, signal, sys
from pathlib import Path

def no_links(*args, **kwargs):
    raise OSError(errno.EPERM, "Operation not permitted")

real_replace = os.replace

def killed(src, dst, *args, **kwargs):  # the reservation exists; the content is not moved yet
    if Path(dst).name == Path(sys.argv[1]).name:
        os.kill(os.getpid(), signal.SIGKILL)
    return real_replace(src, dst, *args, **kwargs)

os.link, os.replace = no_links, killed
if sys.argv[2] == "publish":
    from stlc import publish_text
    publish_text(sys.argv[1], "first")
else:
    from mbrl.cli import main
    main(["collect", "cartpole", "--out", sys.argv[1], "--n-traj", "2", "--quiet"])
"""


def no_hard_links(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: object, **kwargs: object) -> None:
        raise OSError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(os, "link", refuse)


def killed_at_the_move(target: Path, how: str) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-c", KILLED_AT_THE_MOVE, str(target), how],
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    st = target.stat()  # the reservation the issue found refused by the rerun
    assert st.st_size == 0 and stat.S_IMODE(st.st_mode) == 0
    assert [p.name for p in target.parent.glob(f".{target.name}.*.part")]  # the dead one's


@pytest.mark.parametrize("trial", REPEAT)
def test_a_kill_between_reservation_and_move_does_not_block_the_rerun(
        trial: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "results.json"
    killed_at_the_move(target, "publish")
    no_hard_links(monkeypatch)
    publish_text(target, "second")
    assert target.read_text() == "second"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]  # no litter


def test_a_killed_collect_without_hard_links_reruns(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "dataset.npz"
    killed_at_the_move(out, "collect")
    no_hard_links(monkeypatch)
    code, _, err = run_mbrl("collect", "cartpole", "--out", str(out), "--n-traj", "2",
                            "--quiet")
    assert code == 0, err
    assert mbrl.data.load_dataset(out).metadata["n_traj"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dataset.npz"]


def test_an_empty_file_that_is_no_dead_reservation_is_refused(tmp_path: Path,
                                                              monkeypatch: pytest.MonkeyPatch
                                                              ) -> None:
    no_hard_links(monkeypatch)
    target = tmp_path / "a.json"
    target.write_bytes(b"")  # the user's own empty file
    with pytest.raises(OutputError, match="already exists"):
        publish_text(target, "x")
    # beside a dead writer's temporary (killed before it reserved): still the user's
    (tmp_path / f".a.json.{dead_pid()}.0000.part").write_text("half")
    with pytest.raises(OutputError, match="already exists"):
        publish_text(target, "x")
    assert target.read_bytes() == b""
    # a reservation (empty, mode 000) while a writer still runs: that writer's, not ours
    reserved = tmp_path / "b.json"
    reserved.touch(mode=0)
    os.chmod(reserved, 0)
    (tmp_path / f".b.json.{dead_pid()}.0000.part").write_text("half")
    (tmp_path / f".b.json.{os.getppid()}.0000.part").write_text("still writing")
    with pytest.raises(OutputError, match="already exists"):
        publish_text(reserved, "x")
    assert reserved.exists()
    # with no writer running, it is a dead writer's reservation, and the rerun replaces it
    (tmp_path / f".b.json.{os.getppid()}.0000.part").unlink()
    publish_text(reserved, "x")
    assert reserved.read_text() == "x"
    # the same empty mode-000 file with no dead writer's temporary beside it is not taken
    alone = tmp_path / "c.json"
    alone.touch()
    os.chmod(alone, 0)
    with pytest.raises(OutputError, match="already exists"):
        publish_text(alone, "x")


def test_racing_writers_without_hard_links_one_wins(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    no_hard_links(monkeypatch)
    barrier = threading.Barrier(4)
    won: list[str] = []

    def writer(k: int) -> None:
        barrier.wait()
        try:
            publish_text(tmp_path / "a", f"w{k}")
            won.append(f"w{k}")
        except OutputError:
            pass

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(won) == 1 and (tmp_path / "a").read_text() == won[0]
