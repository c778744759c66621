"""Publishing output files: whole or not at all, never over something the user did not offer.

What goes in: a target path and a function that writes the content to a path it is given.
What comes out: the target, holding exactly what that function wrote, or an `OutputError`
that says why nothing was written. The guarantees, for every file stlc and mbrl write:

- **Atomic.** The content goes to a hidden temporary file beside the target
  (`.NAME.PID.RANDOM.part`), is flushed to disk, then appears under its name in one step, so
  a reader or a kill sees the old state or the new, never half a file.
- **No clobbering.** Without `overwrite`, the file is published with a hard link, which the
  operating system refuses when the name exists: of two writers racing for one name exactly
  one wins and the other gets `OutputError`; nothing that exists is replaced, a dangling
  symbolic link included. (On a file system without hard links an `O_EXCL` reservation is
  used instead: an empty mode-000 file, which a kill before the move may leave and the next
  publish recognises as a dead writer's and replaces; never a file the user made.)
- **Regular files only.** A target that exists and is not a regular file (a device, a FIFO,
  a socket, a folder, a symbolic link) is refused even with `overwrite`: `--force` must never
  turn `/dev/null` into a file.
- **Mode.** The file gets `0666` less the umask, as `open()` would give it.
- **No litter.** A temporary file left by a writer that was killed is removed by the next
  publish into that folder once its process no longer runs.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import stat
from collections.abc import Callable
from pathlib import Path

_PART = ".part"


class OutputError(Exception):
    """An output could not be published; the message names the file and the reason.

    Examples:
        >>> import pathlib, tempfile, stlc
        >>> folder = pathlib.Path(tempfile.mkdtemp())
        >>> _ = stlc.publish_text(folder / "k.py", "x = 1\\n")
        >>> try:
        ...     stlc.publish_text(folder / "k.py", "x = 2\\n")
        ... except stlc.OutputError as error:
        ...     print(str(error).replace(str(folder), "DIR"))
        `DIR/k.py` already exists; pass --overwrite to replace it
        >>> import shutil; shutil.rmtree(folder)
    """


def publish(path: str | Path, write: Callable[[Path], object], *,
            overwrite: bool = False, hint: str = "pass --overwrite to replace it") -> Path:
    """Call `write(tmp)` on a fresh hidden file beside `path`, then publish it as `path`.

    `hint` is appended when `path` exists and `overwrite` is false (each CLI names its own
    flag). Errors of `write` itself propagate unchanged after the temporary file is removed.

    Examples:
        >>> import pathlib, tempfile, stlc
        >>> folder = pathlib.Path(tempfile.mkdtemp())
        >>> path = stlc.publish(folder / "data.bin", lambda tmp: tmp.write_bytes(b"\\x00\\x01"))
        >>> path.read_bytes(), [p.name for p in folder.iterdir()]
        (b'\\x00\\x01', ['data.bin'])
        >>> import shutil; shutil.rmtree(folder)
    """
    path = Path(path)
    refuse_special(path)
    if not overwrite:
        clear_dead_reservation(path)
    if not overwrite and os.path.lexists(path):
        raise OutputError(f"`{path}` already exists; {hint}")
    folder = path.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create folder `{folder}`: {_reason(exc)}") from None
    remove_stale_parts(folder, path.name)
    tmp = folder / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}{_PART}"
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # mode less the umask
    except OSError as exc:
        raise OutputError(f"cannot write `{path}`: {_reason(exc)}") from None
    os.close(fd)
    try:
        write(tmp)
        _fsync(tmp)
        if overwrite:
            refuse_special(path)  # it may have appeared while we wrote
            os.replace(tmp, path)
        else:
            _link_new(tmp, path, hint)
    except OSError as exc:
        raise OutputError(f"cannot write `{path}`: {_reason(exc)}") from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
    return path


def publish_text(path: str | Path, text: str, *, overwrite: bool = False,
                 hint: str = "pass --overwrite to replace it") -> Path:
    """`publish` for text, written as UTF-8 with `\\n` line endings.

    Examples:
        >>> import pathlib, tempfile, stlc
        >>> folder = pathlib.Path(tempfile.mkdtemp())
        >>> stlc.publish_text(folder / "a.txt", "one\\n").read_text()
        'one\\n'
        >>> stlc.publish_text(folder / "a.txt", "two\\n", overwrite=True).read_text()
        'two\\n'
        >>> import shutil; shutil.rmtree(folder)
    """
    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)

    return publish(path, write, overwrite=overwrite, hint=hint)


def refuse_special(path: Path) -> None:
    """Raise `OutputError` when `path` exists and is not a regular file (links not followed).

    Examples:
        >>> import pathlib, tempfile, stlc
        >>> folder = pathlib.Path(tempfile.mkdtemp())
        >>> stlc.refuse_special(folder / "new.txt")      # nothing there yet: fine
        >>> try:
        ...     stlc.refuse_special(folder)
        ... except stlc.OutputError as error:
        ...     print("refused")
        refused
        >>> folder.rmdir()
    """
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise OutputError(f"cannot write `{path}`: {_reason(exc)}") from None
    if stat.S_ISREG(st.st_mode):
        return
    kind = ("a folder" if stat.S_ISDIR(st.st_mode) else
            "a symbolic link" if stat.S_ISLNK(st.st_mode) else
            "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else
            "a FIFO" if stat.S_ISFIFO(st.st_mode) else
            "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
    raise OutputError(f"`{path}` is {kind}; only regular files are written or replaced")


def remove_stale_parts(folder: Path, name: str) -> None:
    """Delete `.NAME.PID.*.part` files in `folder` whose writing process has ended."""
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    prefix = f".{name}."
    for entry in entries:
        if not (entry.name.startswith(prefix) and entry.name.endswith(_PART)):
            continue
        pid_text = entry.name[len(prefix):].split(".", 1)[0]
        if not pid_text.isdigit() or process_alive(int(pid_text)):
            continue
        with contextlib.suppress(OSError):
            if entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)


def _link_new(tmp: Path, path: Path, hint: str) -> None:
    try:
        os.link(tmp, path, follow_symlinks=False)
        return
    except FileExistsError:
        raise OutputError(f"`{path}` already exists; {hint}") from None
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EXDEV,
                             errno.EMLINK):
            raise
    # No hard links here: reserve the name exclusively, then move the content onto it. The
    # reservation is an empty file of mode 000, set as it is created (so no kill leaves one
    # unmarked, and no file a user makes looks like one): a kill before the move leaves it, and
    # the rerun recognises it as a dead writer's (`clear_dead_reservation`).
    try:
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0))
    except FileExistsError:
        raise OutputError(f"`{path}` already exists; {hint}") from None
    os.replace(tmp, path)


def clear_dead_reservation(path: str | Path) -> None:
    """Remove `path` when it is a killed writer's reservation (`_link_new`'s fallback): an
    empty file of mode 000 beside a temporary `.NAME.PID.*.part` of a writer that no longer
    runs, and none of one that runs. `publish` calls it; so does any command that checks
    whether its output exists before it starts the work.

    Why it never removes what it must not:
    - A writer that runs keeps a temporary of its own beside the name from before it reserves
      the name until the move that ends its reservation (its content), so while one runs,
      nothing is removed; with none running, an empty mode-000 file beside a dead writer's
      temporary is that writer's reservation (a user's empty file has the mode `open()` gave
      it, and is refused as any existing file).
    - Of several reruns, the one whose rename moves the reservation off the name removes it;
      it checks that what it moved is the file it judged (device and inode) and gives back
      anything else (a fresh reservation made after another rerun removed the dead one).
    - A writer that publishes without `overwrite` never replaces an existing name, so the
      reservation stays what it was between the check and the rename.

    Examples:
        >>> import pathlib, shutil, tempfile
        >>> from stlc import clear_dead_reservation
        >>> folder = pathlib.Path(tempfile.mkdtemp())
        >>> (folder / "out.csv").write_text("kept")
        4
        >>> clear_dead_reservation(folder / "out.csv")   # a file with content: never removed
        >>> (folder / "out.csv").read_text()
        'kept'
        >>> shutil.rmtree(folder)
    """
    path = Path(path)
    try:
        st = os.lstat(path)
    except OSError:
        return
    if not stat.S_ISREG(st.st_mode) or st.st_size != 0 or stat.S_IMODE(st.st_mode) != 0:
        return
    prefix = f".{path.name}."
    try:
        pids = [e.name[len(prefix):].split(".", 1)[0] for e in os.scandir(path.parent)
                if e.name.startswith(prefix) and e.name.endswith(_PART)]
    except OSError:
        return
    if not pids or any(not p.isdigit() or process_alive(int(p)) for p in pids):
        return
    mine = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}{_PART}"
    try:
        os.rename(path, mine)
    except OSError:  # another rerun moved it first
        return
    try:
        moved = os.lstat(mine)
        if (moved.st_dev, moved.st_ino) != (st.st_dev, st.st_ino) \
                and not os.path.lexists(path):
            os.rename(mine, path)  # not the one we judged: give it back
    except OSError:
        pass
    finally:
        with contextlib.suppress(OSError):
            os.unlink(mine)


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def process_alive(pid: int) -> bool:
    """Whether process `pid` still runs on this machine (ours, or another user's): a writer
    whose temporary file or claim may not be taken over yet.

    Examples:
        >>> import os, stlc
        >>> stlc.process_alive(os.getpid())
        True
    """
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: it runs, as another user
        return True
    return True


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)
