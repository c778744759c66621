"""stlc.files.publish: atomic, no clobbering, regular files only, no litter (all in tmp_path)."""

from __future__ import annotations

import os
import socket
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from stlc.files import OutputError, publish, publish_text


def test_writes_whole_file_with_umask_mode(tmp_path: Path) -> None:
    old = os.umask(0o027)
    try:
        out = publish_text(tmp_path / "sub" / "a.txt", "hello\n")
    finally:
        os.umask(old)
    assert out.read_text() == "hello\n"
    assert stat.S_IMODE(out.stat().st_mode) == 0o640
    assert [p.name for p in out.parent.iterdir()] == ["a.txt"]


def test_refuses_existing_without_overwrite(tmp_path: Path) -> None:
    target = tmp_path / "a.txt"
    target.write_text("mine")
    with pytest.raises(OutputError, match="already exists; pass --force"):
        publish_text(target, "new", hint="pass --force")
    assert target.read_text() == "mine"
    publish_text(target, "new", overwrite=True)
    assert target.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_dangling_symlink_is_not_replaced(tmp_path: Path) -> None:
    link = tmp_path / "out.py"
    link.symlink_to(tmp_path / "nowhere")
    with pytest.raises(OutputError, match="symbolic link"):
        publish_text(link, "x")
    with pytest.raises(OutputError, match="symbolic link"):
        publish_text(link, "x", overwrite=True)
    assert link.is_symlink() and not (tmp_path / "nowhere").exists()


@pytest.mark.parametrize("kind", ["fifo", "dir", "socket"])
def test_special_files_refused_even_with_overwrite(tmp_path: Path, kind: str) -> None:
    target = tmp_path / "special"
    sock = None
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "dir":
        target.mkdir()
    else:
        sock = socket.socket(socket.AF_UNIX)
        sock.bind(str(target))
    try:
        mode = os.lstat(target).st_mode
        with pytest.raises(OutputError, match="only regular files"):
            publish_text(target, "x", overwrite=True)
        assert os.lstat(target).st_mode == mode
    finally:
        if sock is not None:
            sock.close()


def test_failed_write_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "a.bin"

    def boom(tmp: Path) -> None:
        tmp.write_bytes(b"half")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        publish(target, boom)
    assert list(tmp_path.iterdir()) == []


def test_concurrent_writers_exactly_one_wins(tmp_path: Path) -> None:
    target = tmp_path / "data.npz"
    barrier = threading.Barrier(8)
    outcomes: list[str] = []

    def writer(i: int) -> None:
        def write(tmp: Path) -> None:
            tmp.write_text(str(i))
            barrier.wait()  # every writer has its content ready before any publishes

        try:
            publish(target, write)
            outcomes.append(f"won {i}")
        except OutputError:
            outcomes.append("refused")

    threads = [threading.Thread(target=writer, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    winners = [o for o in outcomes if o.startswith("won")]
    assert len(winners) == 1 and outcomes.count("refused") == 7
    assert target.read_text() == winners[0].split()[1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.npz"]


def test_stale_part_of_a_dead_writer_is_removed(tmp_path: Path) -> None:
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    stale = tmp_path / f".a.txt.{dead.stdout.strip()}.0000.part"
    stale.write_text("half")
    live = tmp_path / f".a.txt.{os.getpid()}.1111.part"  # a writer that still runs: kept
    live.write_text("in progress")
    other = tmp_path / ".notes.txt"
    other.write_text("the user's")
    publish_text(tmp_path / "a.txt", "whole")
    assert not stale.exists() and live.exists() and other.read_text() == "the user's"
