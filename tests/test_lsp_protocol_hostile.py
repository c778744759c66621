"""`stlc lsp` under hostile input (issue 30, items 1 and 2; issue 29, item 5): raw JSON-RPC over
pipes, as tests/test_lsp.py's `test_unreadable_messages_are_logged_not_fatal` sends it.

Framing errors (a `Content-Length` of 10 GB, headers without one, bodies cut short or too
long, bodies that are not JSON) are each reported once (E0710-E0714 on stderr and in the
client's log) and the server reads on from the next header: every request after them is
answered, `shutdown` and `exit` included, under a 256 MB address-space limit set in the child
(`resource.setrlimit`). Requests with bad params get -32602, unknown methods -32601, an
exception in a handler -32603. Workspace files that are FIFOs, links to `/dev/zero` or huge
sparse files live in tmp_path; no test opens a real device (a link to one is only stat'ed).
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("pygls")

from pygls.uris import from_fs_path

from stlc.lsp_transport import MAX_JSON_COMMAS, MAX_MESSAGE_BYTES, Framer, FramingError

resource = pytest.importorskip("resource")

LIMIT_BYTES = 256 << 20
"""The address space the server runs in for these tests."""
ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden_lsp"

INIT = {"jsonrpc": "2.0", "id": "init", "method": "initialize",
        "params": {"capabilities": {}, "processId": None}}
INITIALIZED = {"jsonrpc": "2.0", "method": "initialized", "params": {}}
SHUTDOWN = {"jsonrpc": "2.0", "id": "shutdown", "method": "shutdown"}
EXIT = {"jsonrpc": "2.0", "method": "exit"}


def frame(message: object) -> bytes:
    body = message if isinstance(message, bytes) else json.dumps(message).encode()
    return b"Content-Length: %d\r\n\r\n" % len(body) + body


def hover(msg_id: object, params: object) -> dict[str, object]:
    return {"jsonrpc": "2.0", "id": msg_id, "method": "textDocument/hover", "params": params}


def at(uri: str, line: int = 0, character: int = 0) -> dict[str, object]:
    return {"textDocument": {"uri": uri}, "position": {"line": line, "character": character}}


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT_BYTES, LIMIT_BYTES))


def serve(data: bytes, *, limit: bool = True,
          timeout: float = 120) -> tuple[int, list[dict[str, Any]], str]:
    """Run `stlc lsp` on `data` (raw bytes); its status, replies (in order) and stderr."""
    done = subprocess.run([sys.executable, "-m", "stlc.cli", "lsp"], input=data,
                          capture_output=True, timeout=timeout, check=False,
                          preexec_fn=_limit_memory if limit else None)
    return done.returncode, replies_of(done.stdout), done.stderr.decode("utf-8", "replace")


def replies_of(stdout: bytes) -> list[dict[str, Any]]:
    replies, rest = [], stdout
    while rest:
        head, _, rest = rest.partition(b"\r\n\r\n")
        length = int(head.split(b"Content-Length: ")[1].split(b"\r\n")[0])
        replies.append(json.loads(rest[:length]))
        rest = rest[length:]
    return replies


class Client:
    """`stlc lsp` in a child (256 MB), talked to one message at a time: for what the server
    does after a request, such as publishing diagnostics."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "stlc.cli", "lsp"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=_limit_memory)
        self.replies: list[dict[str, Any]] = []
        self.arrived = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()
        self.request(INIT)
        self.send(frame(INITIALIZED))

    def _read(self) -> None:
        out = self.proc.stdout
        assert out is not None
        while True:
            head = b""
            while not head.endswith(b"\r\n\r\n"):
                byte = out.read(1)
                if not byte:
                    return
                head += byte
            length = int(head.split(b"Content-Length: ")[1].split(b"\r\n")[0])
            with self.arrived:
                self.replies.append(json.loads(out.read(length)))
                self.arrived.notify_all()

    def send(self, *raw: bytes) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(b"".join(raw))
        self.proc.stdin.flush()

    def wait_for(self, found: Any, timeout: float = 60) -> list[dict[str, Any]]:
        with self.arrived:
            assert self.arrived.wait_for(lambda: found(self.replies), timeout), self.replies
            return list(self.replies)

    def request(self, message: dict[str, Any]) -> dict[str, Any]:
        self.send(frame(message))
        self.wait_for(lambda replies: message["id"] in answers(replies))
        return answers(self.replies)[message["id"]]

    def close(self) -> tuple[int, str]:
        """shutdown, then exit with standard input still open: the server must end itself
        (and cleanly: a thread blocked reading stdin once made the interpreter abort)."""
        assert "result" in self.request(SHUTDOWN)
        self.send(frame(EXIT))
        assert self.proc.stdin is not None and self.proc.stderr is not None
        status = self.proc.wait(60)
        self.proc.stdin.close()
        err = self.proc.stderr.read().decode("utf-8", "replace")
        assert "Fatal Python error" not in err
        return status, err


def answers(replies: Sequence[dict[str, Any]]) -> dict[object, dict[str, Any]]:
    return {r["id"]: r for r in replies if "id" in r and "method" not in r}


def session(*middle: bytes) -> bytes:
    """initialize, the given raw bytes, then shutdown and exit."""
    return b"".join([frame(INIT), frame(INITIALIZED), *middle, frame(SHUTDOWN), frame(EXIT)])


# --------------------------------------------------------------------------------------------
# The framer, in-process
# --------------------------------------------------------------------------------------------


def feed_all(data: bytes, step: int | None = None) -> list[bytes | FramingError]:
    framer = Framer()
    out: list[bytes | FramingError] = []
    for i in range(0, len(data), step or max(1, len(data))):
        out += framer.feed(data[i: i + (step or len(data))])
    end = framer.end()
    return out + ([end] if end is not None else [])


GOOD = json.dumps(SHUTDOWN).encode()


@pytest.mark.parametrize("step", [None, 1, 7])
def test_framer_resynchronises_after_each_kind_of_error(step: int | None) -> None:
    data = b"".join([
        b"Content-Length: 10000000000\r\n\r\n{}",           # over the limit: skipped
        frame(GOOD),
        b"X-Nonsense\r\n\r\n" + GOOD,                       # a line that is not a header
        frame(GOOD),
        b"Content-Type: text/plain\r\n\r\n" + GOOD,        # no Content-Length
        frame(GOOD),
        b"Content-Length: 5\r\n\r\n" + GOOD,               # too short: the rest is garbage
        frame(GOOD),
        b"Content-Length: 900\r\n\r\n" + GOOD,             # too long: cut by the next header
        frame(GOOD),
        b"\r\n\r\n",                                       # blank lines between messages
        frame(GOOD),
    ])
    found = feed_all(data, step)
    bodies = [f for f in found if isinstance(f, bytes)]
    codes = [f.code for f in found if isinstance(f, FramingError)]
    assert bodies.count(GOOD) == 6
    assert codes == ["E0711", "E0710", "E0710", "E0710", "E0713"]
    assert GOOD[:5] in bodies  # the short body is handed on (and answered -32700)


def test_framer_never_holds_more_than_a_header_or_a_body() -> None:
    framer = Framer()
    held = 0
    framer.feed(b"Content-Length: 10000000000\r\n\r\n")
    for _ in range(200):  # 13 MB of body for a message that was refused
        framer.feed(b"x" * 65536)
        held = max(held, len(framer.buffer))
    assert held <= 65536 + 64
    framer = Framer()
    framer.feed(b"garbage without a header " * 1000)
    assert len(framer.buffer) <= 64


def test_framer_reports_the_end_of_input_inside_a_message() -> None:
    cut = feed_all(b"Content-Length: 50\r\n\r\n{\"jsonrpc\"")
    assert [f.code for f in cut if isinstance(f, FramingError)] == ["E0713"]
    header = feed_all(b"Content-Length: 5")
    assert [f.code for f in header if isinstance(f, FramingError)] == ["E0710"]
    assert feed_all(b"") == [] and feed_all(b"\r\n") == []


def test_framer_accepts_bare_line_feeds_and_any_header_case() -> None:
    found = feed_all(b"content-length: %d\n\n" % len(GOOD) + GOOD
                     + b"CONTENT-LENGTH:%d\r\nContent-Type: x\r\n\r\n" % len(GOOD) + GOOD)
    assert found == [GOOD, GOOD]


def test_the_limit_is_documented_where_the_codes_are() -> None:
    errors = (ROOT / "docs" / "errors.md").read_text(encoding="utf-8")
    assert f"{MAX_MESSAGE_BYTES:,}" in errors
    for code in ("E0710", "E0711", "E0712", "E0713", "E0714"):
        assert f"(errors/{code}.md)" in errors


# --------------------------------------------------------------------------------------------
# The server: every framing error survived within 256 MB, every request answered
# --------------------------------------------------------------------------------------------


def test_every_framing_error_is_survived_within_256_mb() -> None:
    """Before the fix a 10 GB `Content-Length` was a MemoryError (exit 101) and a body cut
    short glued the next header to it, so nothing, `shutdown` included, was answered again."""
    uri = "file:///nowhere/a.stl"
    oversized = b" " * (MAX_MESSAGE_BYTES + 1)  # an honest message, over the limit
    status, replies, err = serve(session(
        b"Content-Length: 10000000000\r\n\r\n", frame(hover(1, at(uri))),
        b"Content-Length: %d\r\n\r\n" % len(oversized) + oversized, frame(hover(2, at(uri))),
        b"Content-Length: nine\r\n\r\n{}", frame(hover(3, at(uri))),
        b"Content-Type: application/json\r\n\r\n{}", frame(hover(4, at(uri))),
        b"Content-Length: 12\r\n\r\n" + json.dumps(hover(5, at(uri))).encode(),
        frame(hover(6, at(uri))),
        b"Content-Length: 4000\r\n\r\n" + json.dumps(hover(7, at(uri))).encode(),
        frame(hover(8, at(uri))),
        frame(b"\xff\xfe not utf-8"), frame(b"[" * 100_000), frame(b"[1, 2]"),
        frame(b'{"id": 9, "method": "textDocument/hover"}'), frame(hover(10, at(uri))),
        b"this is not a header at all", frame(hover(11, at(uri))),
        frame(b"[" + b"{}," * MAX_JSON_COMMAS + b"{}]"), frame(hover(12, at(uri))),
    ))
    assert status == 0, err
    answered = answers(replies)
    for msg_id in (1, 2, 3, 4, 6, 8, 10, 11, 12, "init", "shutdown"):
        assert "result" in answered[msg_id], (msg_id, err)
    assert answered[7]["error"]["code"] == -32600  # cut short, but its id could be read
    assert answered[9]["error"]["code"] == -32600  # no "jsonrpc": "2.0"
    null_id = [r["error"]["code"] for r in replies if r.get("id", 0) is None]
    assert null_id.count(-32700) == 3 and null_id.count(-32600) == 2, err  # [1, 2], too many values
    for code in ("E0710", "E0711", "E0712", "E0713"):
        assert f"error[{code}]" in err
    assert "Traceback" not in err and "MemoryError" not in err


def test_requests_with_bad_params_get_invalid_params() -> None:
    """Before the fix these got no answer at all: the client waited forever."""
    uri = "file:///nowhere/a.stl"
    status, replies, err = serve(b"".join(map(frame, [
        INIT, INITIALIZED,
        hover(1, at(uri, 0, -5)),
        hover(2, "oops"),
        hover(3, {}),
        hover(4, {"textDocument": {"uri": 5}, "position": "here"}),
        hover(5, [1, 2]),
        {"jsonrpc": "2.0", "id": 6, "method": "textDocument/hover"},
        {"jsonrpc": "2.0", "id": 7, "method": "textDocument/completion",
         "params": {"textDocument": {"uri": uri}, "position": {"line": "one"}}},
        {"jsonrpc": "2.0", "id": 8, "method": "no/such/method", "params": {}},
        {"jsonrpc": "2.0", "id": 9, "method": "no/such/method"},
        {"jsonrpc": "2.0", "id": {"an": "object"}, "method": "shutdown"},
        {"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": "oops"},
        hover(10, at(uri)),
        SHUTDOWN, hover(11, at(uri)), EXIT,
    ])))
    assert status == 0
    answered = answers(replies)
    refused = answered[11]["error"]  # after shutdown
    assert refused["code"] == -32600 and "shutdown" in refused["message"]
    for msg_id in range(1, 8):
        error = answered[msg_id]["error"]
        assert error["code"] == -32602 and "invalid params" in error["message"], msg_id
    assert "-5" in answered[1]["error"]["message"]
    assert answered[8]["error"]["code"] == answered[9]["error"]["code"] == -32601
    assert answered[10]["result"] is None
    assert [r["error"]["code"] for r in replies if r.get("id", 0) is None] == [-32600]
    assert err.count("error[E0714]") == 8  # seven requests and the notification


def test_an_exception_in_a_handler_is_an_internal_error(monkeypatch: pytest.MonkeyPatch,
                                                        tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str],
                                                        ) -> None:
    """In-process (the handler is broken on purpose): -32603 with the exception's message, and
    the traceback in the client's log; the server goes on."""
    import stlc.lsp as server

    async def broken(*args: object) -> None:
        raise ZeroDivisionError("a bug in a handler")

    monkeypatch.setattr(server.StlLanguageServer, "current", broken)
    path = tmp_path / "a.stl"
    path.write_text("signal x: float\nspec s = x < 1\n", encoding="utf-8")
    uri = from_fs_path(str(path))
    out = _Unclosed()
    server.serve(io.BytesIO(session(
        frame({"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {"textDocument": {
            "uri": uri, "languageId": "stl", "version": 1, "text": path.read_text()}}}),
        frame(hover(1, at(str(uri)))), frame(hover(2, "oops")))), out)
    replies = replies_of(out.getvalue())
    answered = answers(replies)
    assert answered[1]["error"]["code"] == -32603
    assert "ZeroDivisionError: a bug in a handler" in answered[1]["error"]["message"]
    assert answered[2]["error"]["code"] == -32602 and "result" in answered["shutdown"]
    logged = [r["params"]["message"] for r in replies if r.get("method") == "window/logMessage"]
    assert any("Traceback" in m and "broken" in m for m in logged)
    assert "error[E0714]" in capsys.readouterr().err


def test_requests_before_initialize_are_refused() -> None:
    """LSP's -32002 (pygls answered -32603, a RuntimeError, and logged a traceback)."""
    from stlc.lsp import serve as serve_in_process

    out = _Unclosed()
    open_doc = {"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {"textDocument": {
        "uri": "file:///a.stl", "languageId": "stl", "version": 1, "text": "spec s = true"}}}
    serve_in_process(io.BytesIO(b"".join(map(frame, [
        hover(1, at("file:///a.stl")), open_doc, INIT, INITIALIZED, hover(2, at("file:///a.stl")),
        SHUTDOWN, EXIT]))), out)
    replies = replies_of(out.getvalue())
    answered = answers(replies)
    refused = answered[1]["error"]
    assert refused["code"] == -32002 and "initialize" in refused["message"]
    assert answered[2]["result"] is None and "result" in answered["shutdown"]
    assert not [r for r in replies if r.get("method") == "window/logMessage"]


def test_a_body_that_stops_coming_is_reported_not_waited_on_silently(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """A `Content-Length` larger than what the client sent, then silence: stderr says what the
    server waits for; the next message (here, the rest) is then served."""
    import stlc.lsp_transport as transport
    from stlc.lsp import serve as serve_in_process

    monkeypatch.setattr(transport, "STALL_S", 0.05)
    read_end, write_end = os.pipe()
    body = json.dumps(hover(1, at("file:///a.stl"))).encode()
    whole = session(frame(body))
    cut = whole.index(body) + 10

    def client() -> None:
        os.write(write_end, whole[:cut])
        threading.Event().wait(0.5)
        os.write(write_end, whole[cut:])
        os.close(write_end)

    writer = threading.Thread(target=client, daemon=True)
    writer.start()
    out = _Unclosed()
    with os.fdopen(read_end, "rb") as stdin:
        serve_in_process(stdin, out)
    writer.join(10)
    assert answers(replies_of(out.getvalue()))[1]["result"] is None
    assert f"waiting for {len(body) - 10:,} more bytes" in capsys.readouterr().err


def test_a_message_that_does_not_fit_in_memory_is_refused(monkeypatch: pytest.MonkeyPatch,
                                                         capsys: pytest.CaptureFixture[str],
                                                         ) -> None:
    """A body under both limits that still exhausts memory as JSON: -32600, E0712, and the
    server goes on (MemoryError is injected: how much fits depends on the machine)."""
    import stlc.lsp_transport as transport
    from stlc.lsp import serve as serve_in_process

    real = json.loads

    def loads(body: Any, **kwargs: Any) -> Any:
        if b"exhausting" in body:
            raise MemoryError
        return real(body, **kwargs)

    monkeypatch.setattr(transport.json, "loads", loads)
    out = _Unclosed()
    serve_in_process(io.BytesIO(session(frame(b'["exhausting"]'),
                                        frame(hover(1, at("file:///a.stl"))))), out)
    replies = replies_of(out.getvalue())
    assert [r["error"]["code"] for r in replies if r.get("id", 0) is None] == [-32600]
    assert answers(replies)[1]["result"] is None
    assert "error[E0712]: the message (14 bytes) does not fit in memory" in capsys.readouterr().err


class _Unclosed(io.BytesIO):
    """Standard output that `exit` may close and the test still reads."""

    def close(self) -> None:
        pass


# --------------------------------------------------------------------------------------------
# Workspace files: FIFOs, links to devices, huge files
# --------------------------------------------------------------------------------------------


def _open_and_save(uri: str, text: str) -> bytes:
    doc = {"uri": uri, "languageId": "toml", "version": 1, "text": text}
    return frame({"jsonrpc": "2.0", "method": "textDocument/didOpen",
                  "params": {"textDocument": doc}}) + frame(
        {"jsonrpc": "2.0", "method": "textDocument/didSave",
         "params": {"textDocument": {"uri": uri}}})


def _published(replies: Sequence[dict[str, Any]], uri: str) -> list[dict[str, Any]] | None:
    """The diagnostics last published for `uri`; None before any."""
    found = [r["params"]["diagnostics"] for r in replies
             if r.get("method") == "textDocument/publishDiagnostics" and r["params"]["uri"] == uri]
    return found[-1] if found else None


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_workspace_files_that_are_devices_fifos_or_huge_are_bounded(tmp_path: Path) -> None:
    """The issue's case: a schema linked to /dev/zero, then didSave (12.5 GB before); a FIFO
    without a writer (a hang); a sparse 4 GiB file. As schema documents: E0402 unopened, or
    E0401 after 1 MiB; as what a spec's `schema NAME` names: not a schema file (E0403)."""
    zero = tmp_path / "zero.schema.toml"
    zero.symlink_to("/dev/zero")
    fifo = tmp_path / "fifo.schema.toml"
    os.mkfifo(fifo)
    huge = tmp_path / "huge.schema.toml"
    with open(huge, "wb") as f:  # sparse: 4 GiB of zeros that take no disk
        f.truncate(4 << 30)
    client = Client()
    for path, code in ((zero, "E0402"), (fifo, "E0402"), (huge, "E0401")):
        uri = str(from_fs_path(str(path)))
        client.send(_open_and_save(uri, ""))
        replies = client.wait_for(lambda r, uri=uri: _published(r, uri))  # type: ignore[misc]
        found = _published(replies, uri)
        assert found and found[0]["code"] == code, (path.name, found)
        assert "not a regular file" in found[0]["message"] or code == "E0401"
        assert client.request(hover(path.name, at(uri)))["result"] is None
    for name in ("fifo", "zero"):
        spec = tmp_path / f"{name}.stl"
        text = f"schema {name}\nspec s = always (x < 1)\n"
        spec.write_text(text, encoding="utf-8")
        uri = str(from_fs_path(str(spec)))
        doc = {"uri": uri, "languageId": "stl", "version": 1, "text": text}
        client.send(frame({"jsonrpc": "2.0", "method": "textDocument/didOpen",
                           "params": {"textDocument": doc}}))
        replies = client.wait_for(lambda r, uri=uri: _published(r, uri))  # type: ignore[misc]
        assert "E0403" in [d["code"] for d in _published(replies, uri) or ()]
        assert "result" in client.request(hover(f"{name}-hover", at(uri, 0, 8)))
        assert "result" in client.request({"jsonrpc": "2.0", "id": f"{name}-definition",
                                           "method": "textDocument/definition",
                                           "params": at(uri, 1, 17)})
    status, err = client.close()
    assert status == 0 and "Traceback" not in err


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_read_text_refuses_what_is_not_a_regular_file(tmp_path: Path) -> None:
    from stlc.lsp import _read_text
    from stlc.schema import MAX_SCHEMA_BYTES

    fifo = tmp_path / "f.schema.toml"
    os.mkfifo(fifo)
    link = tmp_path / "z.schema.toml"
    link.symlink_to("/dev/zero")
    big = tmp_path / "big.schema.toml"
    big.write_bytes(b"#" * (MAX_SCHEMA_BYTES + 10))
    found: dict[str, str] = {}
    reader = threading.Thread(target=lambda: found.update(
        fifo=_read_text(str(fifo)), link=_read_text(str(link)), big=_read_text(str(big)),
        folder=_read_text(str(tmp_path)), missing=_read_text(str(tmp_path / "no"))),
        daemon=True)
    reader.start()
    reader.join(20)
    assert not reader.is_alive(), "reading a FIFO blocked"
    assert found["fifo"] == found["link"] == found["folder"] == found["missing"] == ""
    assert len(found["big"]) == MAX_SCHEMA_BYTES


# --------------------------------------------------------------------------------------------
# Golden stderr: each code's report, byte for byte (tests/golden_lsp/<CODE>-<slug>.in/.out)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", sorted(GOLDEN.glob("*.in")), ids=lambda p: p.stem)
def test_golden_stderr(case: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`tests/golden_lsp/<CODE>-<slug>.in` holds the raw bytes between initialize and
    shutdown; `.out` the server's exact stderr. Regenerate with STLC_UPDATE_GOLDEN=1.
    In-process (`stlc.lsp.serve` on in-memory streams), as the server runs them."""
    from stlc.lsp import serve as serve_in_process

    out = _Unclosed()
    capsys.readouterr()
    serve_in_process(io.BytesIO(session(case.read_bytes())), out)
    err = capsys.readouterr().err
    assert "result" in answers(replies_of(out.getvalue()))["shutdown"]
    expected = case.with_suffix(".out")
    if os.environ.get("STLC_UPDATE_GOLDEN") == "1":
        expected.write_text(err, encoding="utf-8")
    assert err == expected.read_text(encoding="utf-8")
    assert f"error[{case.name[:5]}]" in err
