"""How fast `stlc lsp` answers an edit of a 64 KiB spec: the figure docs/editing.md gives.

What goes in: nothing (the spec is generated: consts, lets and specs over the shipped
`cartpole` schema, just under the 64 KiB limit, and clean); `--edits N`, `--size BYTES`.
What comes out: one line per measure on stdout, the median (and worst) over the edits:

- `publish`: wall time from sending `textDocument/didChange` (the whole text, one number
  changed in the middle of the file, as a client with full sync sends it) to receiving the
  `publishDiagnostics` of that version;
- `hover`: wall time from a `didChange` to the answer of a `hover` sent right after it (the
  server must analyse the new text first);
- `server CPU`: the server process's CPU time (user + system, from /proc) per edit with its
  publish, which does not grow with the machine's load as wall time does.

The server is the real one (`python -m stlc.cli lsp`, this checkout) over pipes. The load
average is printed first: on the shared 2-core machine wall times grow with it, CPU time
much less.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/lsp_recheck.py --edits 20
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any


def spec_text(size: int = 65536) -> str:
    """A clean spec of just under `size` bytes over the shipped cartpole schema."""
    parts = ["# a large spec: many consts, lets and specs over the cartpole schema\n"
             "schema cartpole\n\n"]
    used, i = len(parts[0]), 0
    while True:
        block = (f"const lim{i} = {i % 7 + 1} deg\n"
                 f"let near{i} = abs(x - 0.{i % 10}) < 0.5 and abs(theta) < lim{i}\n"
                 f"spec s{i} = always[0, {i % 50 + 1}] (near{i} implies "
                 f"eventually[0s, 0.5s] abs(theta_dot) < 1.{i % 9})\n\n")
        if used + len(block) > size:
            return "".join(parts)
        parts.append(block)
        used += len(block)
        i += 1


class Server:
    """The server in a child process, read by a thread."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "stlc.cli", "lsp"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.messages: list[tuple[float, dict[str, Any]]] = []
        self.arrived = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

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
            message = json.loads(out.read(length))
            with self.arrived:
                self.messages.append((time.perf_counter(), message))
                self.arrived.notify_all()

    def send(self, message: dict[str, Any]) -> float:
        body = json.dumps(message).encode()
        assert self.proc.stdin is not None
        sent = time.perf_counter()
        self.proc.stdin.write(b"Content-Length: %d\r\n\r\n" % len(body) + body)
        self.proc.stdin.flush()
        return sent

    def wait(self, found: Any, timeout: float = 120) -> float:
        """When the first message `found(message)` holds for arrived."""
        with self.arrived:
            assert self.arrived.wait_for(
                lambda: any(found(m) for _, m in self.messages), timeout), "no answer"
            return next(t for t, m in self.messages if found(m))

    def cpu_seconds(self) -> float:
        fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _published(uri: str, version: int) -> Any:
    return lambda m: (m.get("method") == "textDocument/publishDiagnostics"
                      and m["params"]["uri"] == uri and m["params"].get("version") == version)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--edits", type=int, default=20, help="edits measured (after 3 to warm up)")
    ap.add_argument("--size", type=int, default=65536, help="bytes of spec")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "big.stl"
        text = spec_text(args.size)
        path.write_text(text, encoding="utf-8")
        measure(path, text, args.edits)


def measure(path: Path, text: str, edits: int) -> None:
    uri = path.as_uri()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; "
          f"spec {len(text.encode()):,} bytes, {text.count(chr(10))} lines")
    server = Server()
    server.send({"jsonrpc": "2.0", "id": 0, "method": "initialize",
                 "params": {"capabilities": {}, "processId": None}})
    server.wait(lambda m: m.get("id") == 0)
    server.send({"jsonrpc": "2.0", "method": "initialized", "params": {}})
    server.send({"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {
        "textDocument": {"uri": uri, "languageId": "stl", "version": 1, "text": text}}})
    server.wait(_published(uri, 1))
    middle = text.index("spec s", len(text) // 2)
    publish, hover, cpu = [], [], []
    for n in range(edits + 3):
        version = 2 + 2 * n
        edited = text[:middle] + text[middle:].replace("< 1.", f"< {n % 9 + 1}.", 1)
        before = server.cpu_seconds()
        sent = server.send({"jsonrpc": "2.0", "method": "textDocument/didChange", "params": {
            "textDocument": {"uri": uri, "version": version},
            "contentChanges": [{"text": edited}]}})
        done = server.wait(_published(uri, version))
        time.sleep(0.05)  # the publish is the last thing the edit costs
        spent = server.cpu_seconds() - before
        sent_again = server.send({"jsonrpc": "2.0", "method": "textDocument/didChange",
                                  "params": {"textDocument": {"uri": uri, "version": version + 1},
                                             "contentChanges": [{"text": text}]}})
        server.send({"jsonrpc": "2.0", "id": version, "method": "textDocument/hover", "params": {
            "textDocument": {"uri": uri}, "position": {"line": 3, "character": 6}}})
        answered = server.wait(lambda m, v=version: m.get("id") == v)
        server.wait(_published(uri, version + 1))
        if n >= 3:
            publish.append(done - sent)
            hover.append(answered - sent_again)
            cpu.append(spent)
    server.send({"jsonrpc": "2.0", "id": "end", "method": "shutdown"})
    server.wait(lambda m: m.get("id") == "end")
    server.send({"jsonrpc": "2.0", "method": "exit"})
    server.proc.wait(30)
    for name, values in (("publish", publish), ("hover", hover), ("server CPU", cpu)):
        print(f"{name:>10}: median {statistics.median(values) * 1000:6.0f} ms, "
              f"worst {max(values) * 1000:6.0f} ms over {len(values)} edits")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
