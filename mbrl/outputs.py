"""Publishing a stage's files so that its marker is true: written last, and only when complete.

What goes in: the stage's marker (the file whose presence says "this stage is done":
`model.pt` for `mbrl train`, `results.json` for `mbrl evaluate`), how to write it, and the
files that belong to it (the loss curve, the trajectories, the figures).
What comes out: the siblings, then the marker, each published atomically with
`stlc.files.publish`; or an `OutputError` with nothing of the marker changed.

- The marker is written **last**. A kill at any point leaves either the old state or the new
  one, with no marker beside half-new siblings: a sibling without its marker is a leftover of
  an unfinished run, and the next run replaces it (it never refuses because of one).
- With `overwrite`, the old marker is removed **before** the first sibling is replaced, so an
  old marker never vouches for new siblings; an interrupted `--overwrite` leaves no marker.
- Without `overwrite`, an existing marker is refused, and the whole publication runs under a
  claim on the marker (`.NAME.lock` beside it, locked with `flock` and holding the writer's
  pid): of two concurrent writers exactly one publishes, the other gets `OutputError` and
  changes nothing. A claim left by a killed writer is free as soon as it died (the kernel
  releases its lock); of several writers that find it, exactly one takes it (`_take`).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from stlc import OutputError, clear_dead_reservation, publish, refuse_special

Writer = Callable[[Path], object]


def publish_stage(marker: Path, write_marker: Writer,
                  siblings: Sequence[tuple[Path, Writer]] = (), *, overwrite: bool = False,
                  hint: str = "pass --overwrite to replace it") -> Path:
    """Publish `siblings` (each replacing a leftover), then `marker`; see the module docstring."""
    marker = Path(marker)
    for path in (marker, *(p for p, _ in siblings)):
        refuse_special(Path(path))
    with claim(marker):
        clear_dead_reservation(marker)
        if os.path.lexists(marker):
            if not overwrite:
                raise OutputError(f"`{marker}` already exists; {hint}")
            os.unlink(marker)  # an old marker must not vouch for the new siblings
        for path, write in siblings:
            publish(path, write, overwrite=True)
        publish(marker, write_marker, overwrite=overwrite, hint=hint)
    return marker


@contextlib.contextmanager
def claim(marker: Path) -> Iterator[None]:
    """Hold `.NAME.lock` beside `marker` for the duration (`OutputError` if another live
    process holds it)."""
    lock = marker.with_name(f".{marker.name}.lock")
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create folder `{lock.parent}`: {exc.strerror}") from None
    fd = _take(lock, marker)
    try:
        yield
    finally:
        # unlinked while still locked: see `_take` for why this order makes the claim exclusive
        with contextlib.suppress(FileNotFoundError):
            os.unlink(lock)
        os.close(fd)


def _take(lock: Path, marker: Path) -> int:
    """The claim `lock`, locked (`flock`) and holding our pid: its open descriptor.

    Why two writers can never both hold it, a killed writer's claim included:

    - The claim is the kernel's exclusive `flock` on the file that the name `lock` points to,
      not the file's existence: the kernel drops it when its holder dies, however it dies, so a
      claim whose writer was killed is free, with no pid to trust (pids get reused) and no
      delete-and-recreate step for a second writer to interleave with. The pid in the file only
      names the holder in the message.
    - A lock only counts when, after it is taken, the name still points to the locked file
      (same device and inode); otherwise the file was unlinked in between and we retry.
    - The name is unlinked only by a holder, while it holds the lock (release: unlink, then
      close). So while writer A holds the file the name points to, the name keeps pointing to
      it: B can lock only that file (refused: A holds it) or, having opened it before A
      unlinked it, an unlinked one, which the inode check rejects. An unlinked file that B
      keeps open keeps its inode number, so a new file under the name never looks like it.
    """
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    for _ in range(_TRIES):
        try:
            fd = os.open(lock, flags, 0o666)
        except OSError as exc:
            raise OutputError(f"cannot write `{marker}`: {exc.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(f"`{marker}` is being written by another process "
                              f"(pid {_pid(lock) or '?'}); wait for it or choose "
                              "another output") from None
        except OSError as exc:
            os.close(fd)
            raise OutputError(f"cannot lock `{lock}`: {exc.strerror}") from None
        if _same_file(fd, lock):
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode("ascii"))
            return fd
        os.close(fd)  # a holder released (unlinked) it between our open and our lock: again
    raise OutputError(f"`{marker}` is being written by another process; try again")


_TRIES = 50
"""each retry follows a release by another writer; 50 in a row is contention, not bad luck"""


def _same_file(fd: int, lock: Path) -> bool:
    try:
        named = os.lstat(lock)
    except FileNotFoundError:
        return False
    held = os.fstat(fd)
    return (held.st_dev, held.st_ino) == (named.st_dev, named.st_ino)


def _pid(lock: Path) -> int | None:
    try:
        text = lock.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None


__all__ = ["claim", "publish_stage"]
