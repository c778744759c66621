"""`stlc lsp` end to end: a real LSP client (pytest-lsp) drives `stlc lsp` over stdio.

Every file lives in tmp_path: a spec, the schema beside it, and edits to that schema. The
diagnostics are compared with what `stlc check --format json` reports for the same file.
"""

from __future__ import annotations

import argparse
import asyncio
import io
import json
import re
import subprocess
import sys
from collections.abc import AsyncIterator, Sequence
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("pygls")
pytest_lsp = pytest.importorskip("pytest_lsp")

from lsprotocol import types as lsp  # noqa: E402
from pygls.uris import from_fs_path  # noqa: E402
from pytest_lsp import ClientServerConfig, LanguageClient, client_capabilities  # noqa: E402

import stlc.commands.check as check_command  # noqa: E402
import stlc.commands.lsp as lsp_command  # noqa: E402
from stlc.commands.common import IOStreams  # noqa: E402
from stlc.fmt import format_source  # noqa: E402

SCHEMA = """\
# a toy robot arm
name = "arm"
dt = 0.1

[[signals]]
name = "angle"
unit = "rad"
bounds = [-1.5, 1.5]
description = "joint angle from rest"

[[signals]]
name = "speed"
unit = "m/s"
description = "tip speed"
"""

CLEAN = """\
schema arm
const limit = 30 deg
let calm = speed < 0.5
spec safe = always (abs(angle) < limit and calm)
spec settles = eventually[0, 20] always calm
"""

BROKEN = """\
schema arm
const limit = 30 deg
let calm = speeed < 0.5
spec safe = always (abs(angle) < limit and calm)
spec fast = always (speed < 12 deg)
spec safe = eventually (angle > 0)
"""

TIMEOUT_S = 20
in_session = pytest.mark.asyncio(loop_scope="module")
"""The tests share one server (it takes seconds to start); each has its own files."""


@pytest_lsp.fixture(scope="module", config=ClientServerConfig(server_command=[
    sys.executable, "-m", "stlc.cli", "lsp", "--stdio"]))
async def client(lsp_client: LanguageClient) -> AsyncIterator[None]:
    registrations: list[lsp.Registration] = []
    lsp_client.registrations = registrations  # type: ignore[attr-defined]

    @lsp_client.feature(lsp.CLIENT_REGISTER_CAPABILITY)
    def register(ls: LanguageClient, params: lsp.RegistrationParams) -> None:
        registrations.extend(params.registrations)

    # every diagnostics notification, in order (pytest-lsp keeps only the last per document)
    published: list[lsp.PublishDiagnosticsParams] = []
    lsp_client.published = published  # type: ignore[attr-defined]
    features = lsp_client.protocol.fm.features
    keep = features[lsp.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS]

    def record(params: lsp.PublishDiagnosticsParams) -> None:
        keep(params)
        published.append(params)

    features[lsp.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS] = record
    params = lsp.InitializeParams(capabilities=client_capabilities("visual-studio-code"))
    await lsp_client.initialize_session(params)
    yield
    await lsp_client.shutdown_session()


def write(folder: Path, name: str, text: str) -> tuple[Path, str]:
    path = folder / name
    path.write_text(text, encoding="utf-8", newline="")
    uri = from_fs_path(str(path))
    assert uri is not None
    return path, uri


async def open_and_wait(client: LanguageClient, uri: str, text: str,
                        ) -> Sequence[lsp.Diagnostic]:
    waiting = next_diagnostics(client, uri)
    client.text_document_did_open(lsp.DidOpenTextDocumentParams(
        lsp.TextDocumentItem(uri=uri, language_id="stl", version=1, text=text)))
    return await waiting


def next_diagnostics(client: LanguageClient, uri: str) -> asyncio.Future[Sequence[lsp.Diagnostic]]:
    """The next diagnostics published for `uri` (started before the message that causes it)."""
    return asyncio.ensure_future(_next(client, uri))


async def _next(client: LanguageClient, uri: str) -> Sequence[lsp.Diagnostic]:
    return (await next_diagnostics_of(client, [uri]))[uri]


def next_diagnostics_of(client: LanguageClient, uris: Sequence[str],
                        ) -> asyncio.Future[dict[str, Sequence[lsp.Diagnostic]]]:
    """The first diagnostics published for each of `uris` from now on."""
    published: list[lsp.PublishDiagnosticsParams] = client.published  # type: ignore[attr-defined]
    start = len(published)

    async def wait() -> dict[str, Sequence[lsp.Diagnostic]]:
        while True:
            found: dict[str, Sequence[lsp.Diagnostic]] = {}
            for params in published[start:]:
                if params.uri in uris:
                    found.setdefault(params.uri, list(params.diagnostics))
            if set(found) == set(uris):
                return found
            await asyncio.sleep(0.01)

    return asyncio.ensure_future(asyncio.wait_for(wait(), TIMEOUT_S))


def check_json(path: Path) -> list[dict[str, Any]]:
    """What `stlc check --format json PATH` prints (its command run alone, so that another
    command's module cannot get in the way)."""
    parser = argparse.ArgumentParser()
    check_command.add_arguments(parser)
    out, err = io.StringIO(), io.StringIO()
    check_command.run(parser.parse_args(["--format", "json", str(path)]), IOStreams(out, err))
    found: list[dict[str, Any]] = json.loads(out.getvalue())
    return found


def at(line: int, character: int) -> lsp.Position:
    return lsp.Position(line=line, character=character)


# --------------------------------------------------------------------------------------------
# Diagnostics
# --------------------------------------------------------------------------------------------


@in_session
async def test_a_clean_file_has_no_diagnostics(client: LanguageClient, tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    path, uri = write(tmp_path, "arm.stl", CLEAN)
    assert await open_and_wait(client, uri, CLEAN) == []
    assert [d["code"] for d in check_json(path)] == []
    assert registered_schema_watcher(client)


def registered_schema_watcher(client: LanguageClient) -> bool:
    registrations: list[lsp.Registration] = client.registrations  # type: ignore[attr-defined]
    return any(r.method == lsp.WORKSPACE_DID_CHANGE_WATCHED_FILES for r in registrations)


@in_session
async def test_errors_are_what_stlc_check_reports(client: LanguageClient,
                                                  tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    path, uri = write(tmp_path, "arm.stl", BROKEN)
    got = await open_and_wait(client, uri, BROKEN)
    expected = check_json(path)
    assert len(expected) >= 3  # the unknown signal, the unit mismatch, the duplicate spec
    assert [(d.code, d.range.start.line + 1, d.range.start.character + 1,
             d.range.end.line + 1, d.range.end.character + 1) for d in got] == [
        (e["code"], e["span"]["line"], e["span"]["column"], e["span"]["end_line"],
         e["span"]["end_column"]) for e in expected]
    for d, e in zip(got, expected, strict=True):
        assert d.message.splitlines()[0] == e["message"]
        assert d.source == "stlc"
        assert d.severity == lsp.DiagnosticSeverity.Error
        if e["help"]:
            assert f"help: {e['help']}" in d.message
        if e["label"]:
            assert d.related_information is not None
            assert d.related_information[0].message == e["label"]


@in_session
async def test_columns_are_utf16_code_units(client: LanguageClient, tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    # 😀 is one character to stlc but two UTF-16 code units; é before it is one of each
    text = "schema arm\nspec s = always (angle < 1 and é😀 < 2)\n"
    path, uri = write(tmp_path, "wide.stl", text)
    (expected,) = check_json(path)
    (got,) = await open_and_wait(client, uri, text)
    line = text.splitlines()[1]
    start = line.index("é")
    assert expected["span"]["column"] == start + 1  # stlc: 1-based characters
    assert got.range.start == at(1, start)
    # a byte order mark is not counted by stlc, but is by the editor
    text = "\ufeffspec s = always (é < 1)\n"
    path, uri = write(tmp_path, "bom.stl", text)
    (expected,) = check_json(path)
    (got,) = await open_and_wait(client, uri, text)
    assert (expected["span"]["line"], expected["span"]["column"]) == (1, 18)
    assert got.range.start == at(0, 18)


@in_session
async def test_a_schema_change_updates_the_diagnostics(client: LanguageClient,
                                                       tmp_path: Path) -> None:
    schema_path, schema_uri = write(tmp_path, "arm.schema.toml", SCHEMA)
    text = CLEAN.replace("abs(angle)", "abs(elbow)")
    path, uri = write(tmp_path, "arm.stl", text)
    (before,) = await open_and_wait(client, uri, text)
    assert before.code == "E0101" and "`elbow`" in before.message

    schema_path.write_text(SCHEMA + '\n[[signals]]\nname = "elbow"\nunit = "rad"\n',
                           encoding="utf-8")
    waiting = next_diagnostics(client, uri)
    client.workspace_did_change_watched_files(lsp.DidChangeWatchedFilesParams(
        [lsp.FileEvent(uri=schema_uri, type=lsp.FileChangeType.Changed)]))
    assert await waiting == []

    schema_path.write_text(SCHEMA.replace('name = "arm"', 'name = "arm"\nbogus = 1'),
                           encoding="utf-8")
    waiting = next_diagnostics(client, uri)
    client.workspace_did_change_watched_files(lsp.DidChangeWatchedFilesParams(
        [lsp.FileEvent(uri=schema_uri, type=lsp.FileChangeType.Changed)]))
    got = await waiting
    assert [d.code for d in got] == [e["code"] for e in check_json(path)]
    assert got[0].code == "E0401"
    assert got[0].range.start.line == 0  # on the `schema arm` line
    assert got[0].related_information is not None
    assert got[0].related_information[0].location.uri == schema_uri

    # the schema open in the editor: its own problems on it, and saving it rechecks the spec
    schema_text = schema_path.read_text(encoding="utf-8")
    (own,) = await open_and_wait(client, schema_uri, schema_text)
    assert own.code == "E0401" and "`bogus`" in own.message
    schema_path.write_text(SCHEMA, encoding="utf-8")
    both = next_diagnostics_of(client, [uri, schema_uri])
    client.text_document_did_save(lsp.DidSaveTextDocumentParams(
        lsp.TextDocumentIdentifier(schema_uri)))
    found = await both
    assert found[schema_uri] == []
    assert [d.code for d in found[uri]] == ["E0101"]  # `elbow` is gone again


@in_session
async def test_typing_rechecks_and_garbage_is_survived(client: LanguageClient,
                                                       tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    _, uri = write(tmp_path, "arm.stl", CLEAN)
    assert await open_and_wait(client, uri, CLEAN) == []
    texts = ["spec s = always (", "\x00\x1b[31m}}}}", "let = = =", "schema", "(" * 5000,
             "spec s = " + " and ".join(["speed < 1"] * 3000), CLEAN + "spec bad = angle <"]
    for version, text in enumerate(texts, start=2):
        waiting = next_diagnostics(client, uri)
        client.text_document_did_change(lsp.DidChangeTextDocumentParams(
            lsp.VersionedTextDocumentIdentifier(uri=uri, version=version),
            [lsp.TextDocumentContentChangeWholeDocument(text=text)]))
        got = await waiting
        assert got, text[:40]
        for position in (at(0, 0), at(0, 3), at(5, 100), at(0, len(text))):
            await client.text_document_hover_async(lsp.HoverParams(
                lsp.TextDocumentIdentifier(uri), position))
            await client.text_document_completion_async(lsp.CompletionParams(
                lsp.TextDocumentIdentifier(uri), position))
            await client.text_document_definition_async(lsp.DefinitionParams(
                lsp.TextDocumentIdentifier(uri), position))
        assert await client.text_document_formatting_async(lsp.DocumentFormattingParams(
            lsp.TextDocumentIdentifier(uri), lsp.FormattingOptions(4, True))) is None
        await client.text_document_document_symbol_async(lsp.DocumentSymbolParams(
            lsp.TextDocumentIdentifier(uri)))
    too_large = "# " + "x" * (1 << 16) + "\n" + CLEAN
    waiting = next_diagnostics(client, uri)
    client.text_document_did_change(lsp.DidChangeTextDocumentParams(
        lsp.VersionedTextDocumentIdentifier(uri=uri, version=100),
        [lsp.TextDocumentContentChangeWholeDocument(text=too_large)]))
    assert [d.code for d in await waiting] == ["E0009"]
    assert not [m for m in client.log_messages if "internal error" in m.message]


# --------------------------------------------------------------------------------------------
# Hover, definition, completion, formatting, symbols
# --------------------------------------------------------------------------------------------


def position_of(text: str, needle: str, occurrence: int = 0) -> lsp.Position:
    index = -1
    for _ in range(occurrence + 1):
        index = text.index(needle, index + 1)
    line = text.count("\n", 0, index)
    return at(line, index - (text.rfind("\n", 0, index) + 1))


async def hover(client: LanguageClient, uri: str, position: lsp.Position) -> str:
    result = await client.text_document_hover_async(lsp.HoverParams(
        lsp.TextDocumentIdentifier(uri), position))
    assert result is not None
    assert isinstance(result.contents, lsp.MarkupContent)
    return result.contents.value


@in_session
async def test_hover(client: LanguageClient, tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    _, uri = write(tmp_path, "arm.stl", CLEAN)
    await open_and_wait(client, uri, CLEAN)
    signal = await hover(client, uri, position_of(CLEAN, "angle"))
    for part in ("signal angle: float", "joint angle from rest", "`rad`", "[-1.5, 1.5]",
                 "schema `arm`"):
        assert part in signal
    const = await hover(client, uri, position_of(CLEAN, "limit", 1))
    assert "const limit = 30 deg" in const and "`0.5235987755982988` (radians)" in const
    schema = await hover(client, uri, position_of(CLEAN, "arm"))
    assert "2 signals: `angle`, `speed`" in schema and "dt = 0.1 s" in schema
    let = await hover(client, uri, position_of(CLEAN, "calm", 1))
    assert "let calm = speed < 0.5" in let
    # a keyword is stlc.lsp_tokens.word_hover's (tests/test_lsp_tokens.py)
    assert "f holds at every step" in await hover(client, uri, position_of(CLEAN, "always"))
    # an unsaved new file names a shipped schema
    untitled, text = "untitled:Untitled-1", "schema cartpole\nspec s = always (abs(x) < 1)\n"
    assert await open_and_wait(client, untitled, text) == []
    assert "cart position" in await hover(client, untitled, position_of(text, "x"))


@in_session
async def test_definition(client: LanguageClient, tmp_path: Path) -> None:
    _, schema_uri = write(tmp_path, "arm.schema.toml", SCHEMA)
    _, uri = write(tmp_path, "arm.stl", CLEAN)
    await open_and_wait(client, uri, CLEAN)

    async def definition(position: lsp.Position) -> lsp.Location:
        found = await client.text_document_definition_async(lsp.DefinitionParams(
            lsp.TextDocumentIdentifier(uri), position))
        assert isinstance(found, lsp.Location)
        return found

    schema = await definition(position_of(CLEAN, "arm"))
    assert schema == lsp.Location(schema_uri, lsp.Range(at(0, 0), at(0, 0)))
    let = await definition(position_of(CLEAN, "calm", 1))
    assert let.uri == uri
    assert let.range == lsp.Range(position_of(CLEAN, "calm"), at(2, len("let calm")))
    const = await definition(position_of(CLEAN, "limit", 1))
    assert const.range.start == position_of(CLEAN, "limit")
    signal = await definition(position_of(CLEAN, "speed"))
    assert signal.uri == schema_uri
    line = SCHEMA.splitlines().index('name = "speed"')
    assert signal.range == lsp.Range(at(line, 8), at(line, 13))


@in_session
async def test_completion(client: LanguageClient, tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    _, uri = write(tmp_path, "arm.stl", CLEAN)
    await open_and_wait(client, uri, CLEAN)
    half_typed = CLEAN + "spec more = always (sp"
    client.text_document_did_change(lsp.DidChangeTextDocumentParams(
        lsp.VersionedTextDocumentIdentifier(uri=uri, version=2),
        [lsp.TextDocumentContentChangeWholeDocument(text=half_typed)]))
    result = await client.text_document_completion_async(lsp.CompletionParams(
        lsp.TextDocumentIdentifier(uri), at(5, len("spec more = always (sp"))))
    assert isinstance(result, lsp.CompletionList)
    kinds = {item.label: item.kind for item in result.items}
    K = lsp.CompletionItemKind
    assert {"angle": K.Variable, "speed": K.Variable, "limit": K.Constant, "calm": K.Function,
            "always": K.Keyword, "until": K.Keyword, "abs": K.Function,
            "deg": K.Unit}.items() <= kinds.items()
    # the half-typed text does not parse; hover still knows the names of the last that did
    assert "let calm = speed < 0.5" in await hover(client, uri, position_of(half_typed, "calm", 1))
    after_schema = await client.text_document_completion_async(lsp.CompletionParams(
        lsp.TextDocumentIdentifier(uri), at(0, len("schema a"))))
    assert isinstance(after_schema, lsp.CompletionList)
    assert {"arm", "cartpole"} <= {item.label for item in after_schema.items}


@in_session
async def test_formatting(client: LanguageClient, tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    messy = "schema arm\n\n\n\nspec   safe =\n  G (  abs(angle) < 0.5 && speed<1 )  # keep\n"
    messy = messy.replace("&&", "&")
    path, uri = write(tmp_path, "messy.stl", messy)
    await open_and_wait(client, uri, messy)
    edits = await client.text_document_formatting_async(lsp.DocumentFormattingParams(
        lsp.TextDocumentIdentifier(uri), lsp.FormattingOptions(4, True)))
    assert edits is not None
    (edit,) = edits
    assert edit.new_text == format_source(path.read_text(encoding="utf-8"))  # `stlc fmt`'s
    assert edit.range == lsp.Range(at(0, 0), at(6, 0))


@in_session
async def test_document_symbols(client: LanguageClient, tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    _, uri = write(tmp_path, "arm.stl", CLEAN)
    await open_and_wait(client, uri, CLEAN)
    symbols = await client.text_document_document_symbol_async(lsp.DocumentSymbolParams(
        lsp.TextDocumentIdentifier(uri)))
    assert symbols is not None
    named = [(s.name, s.kind) for s in symbols if isinstance(s, lsp.DocumentSymbol)]
    S = lsp.SymbolKind
    assert named == [("arm", S.Module), ("limit", S.Constant), ("calm", S.Variable),
                     ("safe", S.Function), ("settles", S.Function)]
    safe = next(s for s in symbols if s.name == "safe")
    assert isinstance(safe, lsp.DocumentSymbol)
    assert safe.selection_range.start == position_of(CLEAN, "safe")


def test_unreadable_messages_are_logged_not_fatal() -> None:
    """Raw bytes on the server's stdin: garbage, a change to a document never opened, a
    request whose params are of the wrong types; the server answers what it can, logs the
    rest (no pop-ups) and exits 0 after `shutdown` and `exit`."""

    def frame(message: object) -> bytes:
        body = message if isinstance(message, bytes) else json.dumps(message).encode()
        return b"Content-Length: %d\r\n\r\n" % len(body) + body

    nowhere = {"uri": "file:///nowhere/a.stl"}
    messages: list[object] = [
        b"this is not json",
        {"jsonrpc": "2.0", "id": 1, "method": "initialize",
         "params": {"capabilities": {}, "processId": None}},
        {"jsonrpc": "2.0", "method": "initialized", "params": {}},
        {"jsonrpc": "2.0", "method": "textDocument/didChange",
         "params": {"textDocument": {**nowhere, "version": 2},
                    "contentChanges": [{"text": "spec"}]}},
        {"jsonrpc": "2.0", "id": 2, "method": "textDocument/hover",
         "params": {"textDocument": nowhere, "position": {"line": 0, "character": 0}}},
        {"jsonrpc": "2.0", "id": 3, "method": "textDocument/hover",
         "params": {"textDocument": {"uri": 5}, "position": "here"}},
        {"jsonrpc": "2.0", "id": 4, "method": "shutdown"},
        {"jsonrpc": "2.0", "method": "exit"},
    ]
    done = subprocess.run([sys.executable, "-m", "stlc.cli", "lsp"],
                          input=b"".join(frame(m) for m in messages), capture_output=True,
                          timeout=120, check=False)
    assert done.returncode == 0
    replies = [json.loads(part.split(b"\r\n\r\n", 1)[1])
               for part in done.stdout.split(b"Content-Length: ")[1:]]
    answered = {r["id"]: r for r in replies if "id" in r}
    assert "capabilities" in answered[1]["result"]
    assert answered[2]["result"] is None and answered[4]["result"] is None
    assert not [r for r in replies if r.get("method") == "window/showMessage"]
    logged = [r["params"]["message"] for r in replies if r.get("method") == "window/logMessage"]
    assert len(logged) >= 2


# --------------------------------------------------------------------------------------------
# Without the extra
# --------------------------------------------------------------------------------------------


def test_without_pygls_the_pip_line_is_printed(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delitem(sys.modules, "stlc.lsp", raising=False)
    monkeypatch.setitem(sys.modules, "pygls", None)  # makes `import pygls` fail
    monkeypatch.setitem(sys.modules, "pygls.lsp", None)
    monkeypatch.setitem(sys.modules, "pygls.lsp.server", None)
    out, err = io.StringIO(), io.StringIO()
    assert lsp_command.run(argparse.Namespace(stdio=False), IOStreams(out, err)) == 2
    assert err.getvalue() == ("error: `stlc lsp` needs `pygls`, which is not installed: "
                              "pip install 'stlc[lsp]'\n")
    assert out.getvalue() == ""


# --------------------------------------------------------------------------------------------
# In-process: every request at every point of every prefix of a file, and of garbage
# --------------------------------------------------------------------------------------------


def every_answer(text: str, folder: Path, encoding: str | None = None) -> None:
    """Ask every request of `text` at many positions; each answer must be well-formed."""
    from stlc.lsp import (  # only with pygls
        _Lines,
        analyse,
        completion_at,
        definition_at,
        document_symbols,
        formatting_edits,
        hover_at,
        to_lsp_diagnostics,
    )

    path = str(folder / "doc.stl")
    uri = from_fs_path(path) or path
    analysis = analyse(text, path, (folder,))
    n_lines = len(re.split(r"\r\n|\r|\n", text))
    for d in to_lsp_diagnostics(analysis, uri, encoding):
        assert 0 <= d.range.start.line <= d.range.end.line < n_lines
    lines = text.split("\n")
    positions = [at(row, col) for row, line in enumerate(lines)
                 for col in (*range(0, len(line) + 2, 3), len(line))]
    for position in [*positions, at(len(lines) + 3, 0), at(0, 10**6)]:
        hover_at(analysis, None, position, encoding)
        definition_at(analysis, uri, position, encoding)
        completion_at(analysis, None, position, encoding, (folder,))
    formatting_edits(analysis, encoding)
    if analysis.file is not None:
        document_symbols(analysis, _Lines.of(analysis.source, encoding, analysis.bom))


def test_every_prefix_of_a_file_is_answered(tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    for text in (CLEAN, BROKEN):
        for cut in range(0, len(text) + 1, 4):
            every_answer(text[:cut], tmp_path)
    every_answer("\ufeff" + CLEAN.replace("\n", "\r\n") + "# 😀 é\r", tmp_path, "utf-8")


PIECES = ["schema", "arm", "spec", "let", "const", "signal", "=", "(", ")", "[", "]", ",", "<",
          ">", "+", "-", "*", "/", "&", "|", "!", "#", " ", "angle", "speed", "calm", "always",
          "until", "\n", "\r", "\t", "😀", "é", "\u2028", "\x00", "\ufeff", "30 deg", "0.5",
          "[0, 5]", "limit"]
"""What garbage is made of: the file's words, punctuation, line ends, wide characters."""


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.lists(st.sampled_from(PIECES), max_size=40).map("".join))
def test_garbage_is_answered(tmp_path: Path, text: str) -> None:
    if not (tmp_path / "arm.schema.toml").exists():
        write(tmp_path, "arm.schema.toml", SCHEMA)
    every_answer(text, tmp_path)
