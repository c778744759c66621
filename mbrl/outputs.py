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
  claim on the marker (`.NAME.lock` beside it, holding the writer's pid): of two concurrent
  writers exactly one publishes, the other gets `OutputError` and changes nothing. A claim left
  by a killed writer is taken over once its process no longer runs.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from stlc import OutputError, process_alive, publish, refuse_special

Writer = Callable[[Path], object]


def publish_stage(marker: Path, write_marker: Writer,
                  siblings: Sequence[tuple[Path, Writer]] = (), *, overwrite: bool = False,
                  hint: str = "pass --overwrite to replace it") -> Path:
    """Publish `siblings` (each replacing a leftover), then `marker`; see the module docstring."""
    marker = Path(marker)
    for path in (marker, *(p for p, _ in siblings)):
        refuse_special(Path(path))
    with claim(marker):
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
    for _ in range(2):  # the second try follows the removal of a dead writer's claim
        try:
            fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            if _held(lock):
                raise OutputError(f"`{marker}` is being written by another process "
                                  f"(pid {_pid(lock) or '?'}); wait for it or choose "
                                  "another output") from None
            with contextlib.suppress(FileNotFoundError):
                os.unlink(lock)
            continue
        except OSError as exc:
            raise OutputError(f"cannot write `{marker}`: {exc.strerror}") from None
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()}\n")
        break
    else:
        raise OutputError(f"`{marker}` is being written by another process; try again")
    try:
        yield
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(lock)


def _held(lock: Path) -> bool:
    """Whether a live process holds `lock` (one just created and still empty counts)."""
    pid = _pid(lock)
    if pid is not None:
        return process_alive(pid)
    try:
        return time.time() - lock.stat().st_mtime < _EMPTY_CLAIM_SECONDS
    except FileNotFoundError:
        return False


_EMPTY_CLAIM_SECONDS = 60.0
"""a claim without a pid is a writer between creating it and writing its pid, unless older"""


def _pid(lock: Path) -> int | None:
    try:
        text = lock.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None


__all__ = ["claim", "publish_stage"]
