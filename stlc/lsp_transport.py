"""The language server's wire (`stlc lsp`): LSP framing and JSON-RPC checks that survive any input.

What goes in: the client's bytes on standard input, in the LSP base protocol: headers
(`Content-Length: N`, optionally `Content-Type`), a blank line, then N bytes of JSON-RPC.
What comes out: each well-formed message handed to pygls's protocol (`StlProtocol`, a
`LanguageServerProtocol` that checks a message before pygls reads it); an answer to every
request, an error where it cannot be served; and each framing error reported, once, on
standard error and in the client's log (`window/logMessage`) with its code, after which
reading goes on at the next header. Nothing here stops the server but `exit` or the end of
its input.

- `Framer` cuts a byte stream into message bodies, holding at most `MAX_HEADER_BYTES` of
  headers or one body of at most `MAX_MESSAGE_BYTES` (plus one chunk read): a header that
  announces more is refused before anything is reserved (E0711) and its body skipped;
  headers without a valid `Content-Length` are E0710; a body cut short by the next message's
  header, or by the end of the input, is E0713. After each, it resynchronises: a valid JSON
  body never holds a raw `Content-Length: N` line (a JSON string cannot hold a raw line end,
  and outside strings the words are not JSON), so the next such line starts the next message.
- `StlProtocol.handle_body` answers what pygls would drop or fail on: a body that is not
  JSON (-32700, id null) or not a JSON-RPC message (-32600), both E0712; params of the wrong
  shape (-32602, E0714); a request after `shutdown` (-32600) or before `initialize` (-32002,
  as LSP says). Unknown methods stay pygls's -32601, and an exception in a handler its
  -32603 with the exception's message.
- `run_stdio` runs a server on two byte streams: a daemon thread reads chunks of at most
  `CHUNK_BYTES` (never the length a header announces), the event loop frames and dispatches.

The codes and limits are in docs/errors.md ("The language server"); docs/editing.md
("Robustness") says what an editor sees.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import re
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, BinaryIO

from cattrs import transform_error
from lsprotocol import types as lsp
from pygls.exceptions import (
    JsonRpcException,
    JsonRpcInvalidParams,
    JsonRpcInvalidRequest,
    JsonRpcParseError,
    JsonRpcServerNotInitialized,
)
from pygls.io_ import StdoutWriter
from pygls.lsp.server import LanguageServer
from pygls.protocol import LanguageServerProtocol

from stlc.diagnostics import printable
from stlc.schema import MAX_SCHEMA_BYTES

__all__ = ["CHUNK_BYTES", "MAX_HEADER_BYTES", "MAX_JSON_COMMAS", "MAX_MESSAGE_BYTES", "Framer",
           "FramingError", "StlProtocol", "run_stdio"]

MAX_MESSAGE_BYTES = (16 << 20) + MAX_SCHEMA_BYTES
"""Largest message body accepted (17 MiB): 16 MiB more than the largest file the server
reads (a 1 MiB schema; a `.stl` document is at most 64 KiB), room for a document sent whole
with every character escaped. A header announcing more is E0711 and its body is skipped."""
MAX_HEADER_BYTES = 8192
"""Longest header block (the lines before the blank line); past it, E0710."""
MAX_JSON_COMMAS = 1 << 18
"""Most commas a body may hold (about that many JSON values): a body of the largest size made
of `{},{},...` would take some 400 MB as Python objects. Past it, E0712 (-32600), and so is a
body that does not fit in memory as JSON all the same. A spec document is at most 64 KiB (so
at most 65,536 commas); no message the server uses comes near."""
CHUNK_BYTES = 1 << 16
"""Most bytes one read of standard input asks for."""
STALL_S = 5.0
"""How long a body may wait for its missing bytes before a warning says so on stderr."""

_TOKEN = rb"[!#$%&'*+.^_`|~0-9A-Za-z-]+"
_HEADER_LINE = re.compile(rb"(" + _TOKEN + rb")[ \t]*:[ \t]*(.*?)[ \t]*")
_HEADERS_END = re.compile(rb"\r?\n\r?\n")
_NEXT_HEADER = re.compile(rb"(?i)content-length[ \t]*:[ \t]*[0-9]+[ \t]*\r?\n")
"""A `Content-Length` line: never inside valid JSON, so where the next message starts."""
_KEEP = 64
"""Bytes kept at the end of skipped input: the start of a header line cut by a read."""
_LEADING_SPACE = b" \t\r\n"
_BLANK = re.compile(rb"[ \t\r\n]+")


@dataclass(frozen=True, slots=True)
class FramingError:
    """A part of the input that is not a message: its code (E0710, E0711, E0713) and why."""

    code: str
    message: str
    body: bytes | None = None
    """A body cut short (E0713), for its request's id; None otherwise."""


class Framer:
    """LSP framing over a byte stream: `feed` takes bytes as they come and returns the
    message bodies and framing errors found, in order; `end` reports what the input left
    unfinished. Memory held: the header block, or one body, plus the chunk last fed."""

    def __init__(self, limit: int = MAX_MESSAGE_BYTES) -> None:
        self.limit = limit
        self.buffer = bytearray()
        self.length: int | None = None
        """The body length the current header announced; None while reading headers."""
        self.skipping = False
        """Dropping input up to the next `Content-Length` line (after a framing error)."""
        self.scanned = 0
        """How far into the body the search for a next header has looked."""

    def feed(self, data: bytes) -> list[bytes | FramingError]:
        self.buffer += data
        out: list[bytes | FramingError] = []
        while True:
            if self.skipping and not self._resynchronise():
                return out
            found = self._body() if self.length is not None else self._headers()
            if found is None:
                return out
            out.append(found)

    def end(self) -> FramingError | None:
        """At the end of the input: the message it cut, if any."""
        if self.length is not None:
            return FramingError("E0713", f"the input ended {len(self.buffer):,} bytes into a "
                                f"message announced as {self.length:,} bytes")
        rest = bytes(self.buffer).strip(_LEADING_SPACE)
        if rest and not self.skipping:
            return FramingError("E0710", f"the input ended inside a header: {_shown(rest)}")
        return None

    # the two states -----------------------------------------------------------------------
    def _headers(self) -> bytes | FramingError | None:
        blank = _BLANK.match(self.buffer)
        if blank is not None and blank.end():
            del self.buffer[:blank.end()]  # blank lines between messages are harmless
        if not self.buffer:
            return None
        end = _HEADERS_END.search(self.buffer, 0, MAX_HEADER_BYTES + 4)
        if end is None:
            if len(self.buffer) <= MAX_HEADER_BYTES:
                return None  # the rest of the headers is still to come
            return self._refuse("E0710", f"no blank line ends the headers within "
                                f"{MAX_HEADER_BYTES:,} bytes: {_shown(self.buffer[:60])}")
        length = _content_length(bytes(self.buffer[:end.start()]))
        if isinstance(length, str):
            return self._refuse("E0710", length)
        if length > self.limit:
            del self.buffer[:end.end()]
            self.skipping = True
            return FramingError("E0711", f"a message announces {length:,} bytes, over the "
                                f"limit of {self.limit:,}; it is skipped")
        del self.buffer[:end.end()]
        self.length, self.scanned = length, 0
        return self._body()

    def _body(self) -> bytes | FramingError | None:
        assert self.length is not None
        length = self.length
        window = min(len(self.buffer), length)
        cut = _NEXT_HEADER.search(self.buffer, max(0, self.scanned - _KEEP), window + _KEEP)
        if cut is not None and cut.start() < length:
            body = bytes(self.buffer[:cut.start()])
            del self.buffer[:cut.start()]
            self.length = None
            return FramingError("E0713", f"a message announced as {length:,} bytes ends "
                                f"after {len(body):,}, where the next header begins",
                                body)
        self.scanned = window
        if len(self.buffer) < length:
            return None
        body = bytes(self.buffer[:length])
        del self.buffer[:length]
        self.length = None
        return body

    def _refuse(self, code: str, message: str) -> FramingError:
        self.skipping = True
        self.buffer[:1] = b""  # the search for the next header starts past this one
        return FramingError(code, message + "; skipped to the next `Content-Length` header")

    def _resynchronise(self) -> bool:
        """Drop input up to the next `Content-Length` line; False while none is in sight."""
        found = _NEXT_HEADER.search(self.buffer)
        if found is None:
            del self.buffer[:max(0, len(self.buffer) - _KEEP)]
            return False
        del self.buffer[:found.start()]
        self.skipping = False
        return True


def _content_length(block: bytes) -> int | str:
    """The body length a header block announces, or why it announces none."""
    lengths: set[int] = set()
    for line in re.split(rb"\r?\n", block):
        m = _HEADER_LINE.fullmatch(line)
        if m is None:
            return f"not a header line: {_shown(line)}"
        if m[1].lower() == b"content-length":
            if re.fullmatch(rb"[0-9]{1,15}", m[2]) is None:
                return f"`Content-Length` is not a byte count: {_shown(m[2])}"
            lengths.add(int(m[2]))
    if len(lengths) != 1:
        return ("the headers have no `Content-Length`" if not lengths else
                "the headers give different `Content-Length`s")
    return lengths.pop()


def _shown(data: bytes | bytearray) -> str:
    text = bytes(data[:60]).decode("utf-8", "replace")
    return "`" + printable(text) + "`" + (" ..." if len(data) > 60 else "")


# --------------------------------------------------------------------------------------------
# JSON-RPC: every request answered
# --------------------------------------------------------------------------------------------


class StlProtocol(LanguageServerProtocol):
    """pygls's protocol, fed one checked body at a time (`handle_body`) instead of pygls's own
    reader: what it cannot serve is answered with an error, not dropped."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.report: Callable[[str, str], None] = lambda code, message: None
        """Where framing and message errors go (`run_stdio` sets it): the code and text."""
        self.initialize_seen = False

    def handle_body(self, body: bytes) -> None:
        if body.count(b",") > MAX_JSON_COMMAS:
            self.refuse(None, JsonRpcInvalidRequest(
                f"the message holds more than {MAX_JSON_COMMAS:,} JSON values"), "E0712")
            return
        try:
            data = json.loads(body)
        except (ValueError, RecursionError) as exc:  # UnicodeDecodeError is a ValueError
            reason = str(exc).split(":")[0] if isinstance(exc, ValueError) else "nested too deeply"
            self.refuse(None, JsonRpcParseError(f"the message is not JSON ({reason})"), "E0712")
            return
        except MemoryError:  # what is left of the half-read message is freed by now
            self.refuse(None, JsonRpcInvalidRequest(
                f"the message ({len(body):,} bytes) does not fit in memory as JSON"), "E0712")
            return
        problem = _envelope_problem(data)
        msg_id = _request_id(data)
        if problem is not None:
            self.refuse(msg_id, JsonRpcInvalidRequest(problem), "E0712")
            return
        method = data.get("method")
        if method is not None and "id" in data and self._shutdown and method != lsp.EXIT:
            self.refuse(msg_id, JsonRpcInvalidRequest(
                f"`{method}` after `shutdown`: only `exit` is accepted now"), None)
            return
        if method == lsp.INITIALIZE:
            self.initialize_seen = True
        elif method is not None and method != lsp.EXIT and not self.initialize_seen:
            if "id" in data:  # LSP: -32002 until `initialize`; notifications are dropped
                self.refuse(msg_id, JsonRpcServerNotInitialized(
                    f"`{method}` before `initialize`"), None)
            return
        if method is not None and self.get_message_type(method) is None:
            data.setdefault("params", None)  # pygls's generic message needs the key
        try:
            message = self.structure_message(data)
        except JsonRpcException as exc:
            self.refuse(msg_id, JsonRpcInvalidParams(_params_problem(method, exc, data)),
                        "E0714")
            return
        self.handle_message(message)

    def refuse(self, msg_id: int | str | None, error: JsonRpcException,
               code: str | None) -> None:
        """Answer a request (id null when its id is unknown) with `error`; report it."""
        if code is not None:
            self.report(code, error.message)
        if msg_id is not None:
            self._send_response(msg_id, error=error.to_response_error())
        elif not isinstance(error, JsonRpcInvalidParams):  # a notification's is only reported
            self._send_data({"jsonrpc": "2.0", "id": None,  # pygls would leave `id` out
                             "error": {"code": error.code, "message": error.message}})


def _envelope_problem(data: Any) -> str | None:
    """Why `data` is not a JSON-RPC 2.0 message, or None."""
    if not isinstance(data, dict):
        kind = {list: "an array", str: "a string", bool: "a boolean", type(None): "null"}
        return f"the message is {kind.get(type(data), 'a number')}, not a JSON object"
    if data.get("jsonrpc") != "2.0":
        return 'the message lacks `"jsonrpc": "2.0"`'
    if "method" in data and not isinstance(data["method"], str):
        return "`method` is not a string"
    if "id" in data and _request_id(data) is None and "method" in data:
        return "`id` is not a string or an integer"
    if "method" not in data and not ("id" in data and ("result" in data or "error" in data)):
        return "the message is neither a request, a notification nor a response"
    return None


def _request_id(data: Any) -> int | str | None:
    msg_id = data.get("id") if isinstance(data, dict) else None
    if isinstance(msg_id, bool) or not isinstance(msg_id, int | str):
        return None
    return msg_id


def _params_problem(method: str | None, exc: JsonRpcException, data: dict[str, Any]) -> str:
    """What is wrong with a message's params, in the client's field names."""
    cause = exc.__cause__
    try:
        found = transform_error(cause) if cause is not None else []
    except Exception:  # not a cattrs error: pygls's own message
        found = [str(cause or exc)]
    shown = []
    for problem in found:
        text = re.sub(r"_([a-z])", lambda m: m[1].upper(), problem.replace("$.", ""))
        if text.startswith("invalid value @ "):  # a validator refused it: show the value
            text += f" ({_value_at(data, text.removeprefix('invalid value @ '))})"
        shown.append(text)
    what = f"`{method}`" if method else "a response"
    return f"invalid params for {what}: " + ("; ".join(shown[:5]) or exc.message)


def _value_at(data: Any, path: str) -> str:
    for key in path.split("."):
        data = data.get(key) if isinstance(data, dict) else None
    text = json.dumps(data)
    return printable(text if len(text) <= 80 else text[:80] + " ...")


# --------------------------------------------------------------------------------------------
# Running over standard input and output
# --------------------------------------------------------------------------------------------


def run_stdio(server: LanguageServer, stdin: BinaryIO, stdout: BinaryIO) -> None:
    """Serve `server` (whose protocol is a `StlProtocol`) until `exit` or the end of `stdin`."""
    protocol = server.protocol
    assert isinstance(protocol, StlProtocol)
    pygls_log = logging.getLogger("pygls")
    if not pygls_log.handlers:  # stderr is for our reports, not pygls's tracebacks
        pygls_log.addHandler(logging.NullHandler())
    server._stop_event = threading.Event()  # pygls's shutdown() sets it
    protocol.set_writer(StdoutWriter(stdout))

    def report(code: str, message: str) -> None:
        sys.stderr.write(f"error[{code}]: {message}\n")
        sys.stderr.flush()
        with contextlib.suppress(Exception):  # the client cannot hear us: stderr has it
            protocol.notify(lsp.WINDOW_LOG_MESSAGE, lsp.LogMessageParams(
                lsp.MessageType.Error, f"stlc: error[{code}]: {message}"))

    protocol.report = report
    try:
        asyncio.run(_serve(protocol, stdin, server._stop_event, report))
    except BrokenPipeError:
        sys.stderr.write("stlc lsp: the client closed the connection\n")
    except (KeyboardInterrupt, SystemExit):
        pass
    finally:
        server.shutdown()  # type: ignore[no-untyped-call]


async def _serve(protocol: StlProtocol, stdin: BinaryIO, stop: threading.Event,
                 report: Callable[[str, str], None]) -> None:
    loop = asyncio.get_running_loop()
    chunks: asyncio.Queue[bytes] = asyncio.Queue(maxsize=4)
    read = _chunk_reader(stdin)

    def reader() -> None:
        while True:
            try:
                data = read(CHUNK_BYTES)
            except MemoryError:  # the rest of the server is using it: try again soon
                threading.Event().wait(0.01)
                continue
            except (OSError, ValueError):
                data = b""
            try:
                asyncio.run_coroutine_threadsafe(chunks.put(data), loop).result()
            except RuntimeError:  # the loop has ended
                return
            if not data:
                return

    threading.Thread(target=reader, name="stlc-lsp-stdin", daemon=True).start()
    framer = Framer()
    while not stop.is_set():
        try:
            data = await asyncio.wait_for(chunks.get(), STALL_S)
        except TimeoutError:
            if framer.length is not None and framer.buffer:
                sys.stderr.write(f"stlc lsp: waiting for {framer.length - len(framer.buffer):,}"
                                 f" more bytes of a message announced as {framer.length:,}\n")
            continue
        if not data:
            unfinished = framer.end()
            if unfinished is not None:
                report(unfinished.code, unfinished.message)
            return
        for found in framer.feed(data):
            if isinstance(found, FramingError):
                report(found.code, found.message)
                if found.body is not None:
                    _answer_cut(protocol, found.body)
                continue
            if protocol._shutdown:  # `exit` may follow: answer what is still running first
                await _settle(protocol)
            try:
                protocol.handle_body(found)
            except MemoryError:  # in pygls, reading params: the message is dropped, freed
                report("E0712", f"the message ({len(found):,} bytes) does not fit in memory")
            await asyncio.sleep(0)  # let the handlers started run before the next message


async def _settle(protocol: StlProtocol, timeout: float = 1.0) -> None:
    """Wait (a little) for the requests being handled to be answered."""
    futures: list[Any] = list(protocol._request_futures.values())
    running: list[asyncio.Future[Any]] = [f for f in futures if isinstance(f, asyncio.Future)]
    if running:
        await asyncio.wait(running, timeout=timeout)


def _chunk_reader(stdin: BinaryIO) -> Callable[[int], bytes]:
    """What reads at most n bytes, as soon as any are there. A real file is read with
    `os.read` on its descriptor: a thread blocked in a buffered reader holds its lock, and
    the interpreter, ending after `exit`, would abort on that lock."""
    try:
        fd = stdin.fileno()
    except (OSError, AttributeError, ValueError):  # an in-memory stream
        return getattr(stdin, "read1", stdin.read)
    return lambda n: os.read(fd, n)


def _answer_cut(protocol: StlProtocol, body: bytes) -> None:
    """A request whose body was cut short still gets an answer when its id can be read."""
    try:
        data = json.loads(body)
    except (ValueError, RecursionError):
        return
    msg_id = _request_id(data)
    if msg_id is not None and isinstance(data, dict) and "method" in data:
        protocol.refuse(msg_id, JsonRpcInvalidRequest(
            "the message is shorter than its `Content-Length`"), None)
