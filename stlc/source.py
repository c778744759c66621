"""Source text: a spec file's bytes read under a size cap, decoded, line endings normalised.

What goes in: a path, an open binary stream (standard input), or bytes or text already read.
What comes out: the text the parser reads, which every position in a diagnostic indexes: UTF-8
decoded (an optional BOM dropped), `\\r\\n` and a lone `\\r` turned into `\\n`, at most
`MAX_SOURCE_BYTES`; or a `StlError` (E0008 not UTF-8, E0009 too large). A file that cannot be
read at all raises the OS's `OSError`. `span_at` makes a `Span` from an offset in such text.

Nothing here knows the grammar: `stlc.parser` reads what this module gives it. It also reads
the file's inline configuration (`dense_pragma`): a comment `# stlc: dense` among the comments
that open the file, as `# mypy: ...` lines configure mypy.
"""

from __future__ import annotations

import errno
import io
import os
import re
import stat
from pathlib import Path
from typing import Any, BinaryIO, cast

from stlc.ast import Span
from stlc.diagnostics import Diagnostic, Source, StlError, normalize_newlines

MAX_SOURCE_BYTES = 1 << 16
"""Largest `.stl` file accepted (64 KiB): specs are small (the shipped ones are under 4 KiB),
and this bounds the time to parse and check one file. The pure-Python LALR parser and the
checker spend up to ~35 us of CPU per byte on the worst inputs found (nested parentheses, long
`and` chains): 2.4 s at this limit, 8 s at the former 256 KiB. `benchmarks/parse_worst_case.py`
measures it; docs/language.md has the figures."""

_PRAGMA = re.compile(r"#\s*stlc:\s*dense\b")
_HEADER = re.compile(r"(?:[ \t]*(?:#[^\n]*)?\n)*")

Text = str | bytes | bytearray | memoryview
"""What the entry points read: text, or the UTF-8 bytes of a file in any bytes-like form."""


def read_source(path: str | Path) -> bytes:
    """A spec file's bytes, refusing (with diagnostic E0009) files over `MAX_SOURCE_BYTES`.

    Reads at most one byte past the limit, so `/dev/zero` or a huge file cannot hang or
    exhaust memory. Raises `OSError` when the file cannot be read.
    """
    with open_source(path) as f:
        return read_stream(f, str(path))


def open_source(path: str | Path) -> BinaryIO:
    """`path` opened for binary reading, never waiting for a FIFO's writer.

    A FIFO is opened without blocking and read only when a writer holds it open (then it is
    read to its end, as `<(command)` is); with no writer it raises `OSError` at once, where a
    plain `open` would wait for one forever. Other files open as `open(path, "rb")` does."""
    nonblock = getattr(os, "O_NONBLOCK", 0)
    fd = os.open(path, os.O_RDONLY | nonblock | getattr(os, "O_BINARY", 0))
    try:
        if nonblock and stat.S_ISFIFO(os.fstat(fd).st_mode):
            first = _first_bytes(fd)
            os.set_blocking(fd, True)
            return cast(BinaryIO, io.BufferedReader(_FifoReader(fd, first)))
        if nonblock:
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def _first_bytes(fd: int) -> bytes:
    """What a FIFO opened without blocking holds now: b"" when a writer holds it open but has
    written nothing yet; `OSError` when no writer has it open (a read returns end of file)."""
    try:
        first = os.read(fd, 1 << 16)
    except BlockingIOError:
        return b""  # a writer is there, and will write
    if not first:
        raise OSError(errno.EPIPE, "it is a FIFO (named pipe) that no program is writing to")
    return first


class _FifoReader(io.RawIOBase):
    """A FIFO's reads, after the first bytes (`head`, read to learn whether it had a writer)."""

    def __init__(self, fd: int, head: bytes) -> None:
        super().__init__()
        self.fd, self.head = fd, head

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        view = memoryview(buffer).cast("B")
        if self.head:
            n = min(len(view), len(self.head))
            view[:n], self.head = self.head[:n], self.head[n:]
            return n
        data = os.read(self.fd, len(view))
        view[:len(data)] = data
        return len(data)

    def fileno(self) -> int:
        return self.fd

    def close(self) -> None:
        if not self.closed:
            os.close(self.fd)
        super().close()


def read_stream(stream: BinaryIO, name: str) -> bytes:
    """`read_source` for an open binary stream (standard input), reported as `name`."""
    data = stream.read(MAX_SOURCE_BYTES + 1)
    if len(data) <= MAX_SOURCE_BYTES:
        return data
    try:
        size = os.fstat(stream.fileno()).st_size
    except (OSError, AttributeError, ValueError):  # a pipe, or an in-memory stream
        size = 0
    shown = f"{size:,} bytes" if size > MAX_SOURCE_BYTES else f"over {MAX_SOURCE_BYTES:,} bytes"
    raise StlError([Diagnostic(
        "E0009", f"file is too large ({shown})", path=name,
        help=f"a spec file may be at most {MAX_SOURCE_BYTES:,} bytes; split it into several "
             "files",
    )])


def decode(data: bytes | bytearray | memoryview, path: str) -> str:
    """Decode a source file's bytes (UTF-8, an optional BOM dropped) into the text the parser
    reads, with its line endings normalised (`\\r\\n` and a lone `\\r` become `\\n`), or
    raise a diagnostic."""
    data = bytes(data)
    if len(data) > MAX_SOURCE_BYTES:
        raise StlError([_too_large(len(data), path)])
    try:
        return normalize_newlines(data.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        good = normalize_newlines(data[: exc.start].decode("utf-8-sig"))
        span = span_at(good, len(good))
        raise StlError([Diagnostic(
            "E0008", f"file is not valid UTF-8 (byte 0x{data[exc.start]:02x} at offset "
            f"{exc.start})", span, label="not UTF-8", path=path,
            help="save the file as UTF-8",
        )], [Source(path, good)]) from None


def _too_large(size: int, path: str) -> Diagnostic:
    return Diagnostic(
        "E0009", f"file is too large ({size:,} bytes)", path=path,
        help=f"a spec file may be at most {MAX_SOURCE_BYTES:,} bytes; split it into several "
             "files",
    )


def source_text(text: Text, path: str = "<input>") -> str:
    """The text the parser reads from `text`: bytes decoded (`decode`), the size capped
    (E0009) and line endings normalised. Positions in diagnostics index this text.

    Anything but text or a bytes-like object raises `TypeError`."""
    if isinstance(text, bytes | bytearray | memoryview):
        return decode(text, path)
    if not isinstance(text, str):
        raise TypeError(f"stlc parses text (str) or UTF-8 bytes (bytes, bytearray, "
                        f"memoryview), not {type(text).__name__}")
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_SOURCE_BYTES:
        raise StlError([_too_large(size, path)])
    return normalize_newlines(text)


def span_at(text: str, pos: int, length: int = 1) -> Span:
    """A span of `length` characters at offset `pos`, clamped into the text (at its end, an
    empty span: the renderer still draws one caret there)."""
    pos = max(0, min(pos, len(text)))
    length = min(length, len(text) - pos)
    line = text.count("\n", 0, pos) + 1
    column = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return Span(pos, pos + length, line, column, line, column + length)


def dense_pragma(text: str) -> bool:
    """Whether the comments and blank lines that open `text` hold `# stlc: dense`: the file is
    written for timestamped traces (dense time), so `stlc check`, the language server and
    `stlc eval` check it for dense time without `--dense` (docs/traces.md).

    >>> dense_pragma("# stlc: dense: bounds in seconds, no dt\\nsignal x: float\\n")
    True
    >>> dense_pragma("signal x: float  # stlc: dense\\n")
    False
    """
    header = _HEADER.match(text if text.endswith("\n") else text + "\n")
    assert header is not None  # the pattern matches the empty string
    return _PRAGMA.search(text, 0, header.end()) is not None
