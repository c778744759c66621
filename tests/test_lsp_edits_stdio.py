"""Quick fixes, rename, references, highlights, workspace symbols and the error-page links
through the real server (`stlc lsp` over stdio, driven by pytest-lsp), as a Neovim 0.11 client
declares itself: it pulls diagnostics (`textDocument/diagnostic`), and edits come back as
`changes` (it does not offer `documentChanges`; the unit tests, tests/test_lsp_edits.py,
cover those).

The helpers (files in tmp_path, positions) are tests/test_lsp.py's.
"""

from __future__ import annotations

import sys
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

pytest.importorskip("pygls")
pytest_lsp = pytest.importorskip("pytest_lsp")

from lsprotocol import types as lsp  # noqa: E402
from pygls.exceptions import JsonRpcException  # noqa: E402
from pytest_lsp import ClientServerConfig, LanguageClient, client_capabilities  # noqa: E402

from tests.test_lsp import SCHEMA, in_session, position_of, write  # noqa: E402

BROKEN = """\
schema arm
const limit = 30 deg
let calm = speeed < 0.5
spec safe = always (abs(angle) < limit and calm)
"""
CLEAN = """\
schema arm
const limit = 30 deg
let calm = speed < 0.5
spec safe = always (abs(angle) < limit and calm)
spec settles = eventually[0, 20] always calm
"""


@pytest_lsp.fixture(scope="module", config=ClientServerConfig(server_command=[
    sys.executable, "-m", "stlc.cli", "lsp", "--stdio"]))
async def client(lsp_client: LanguageClient) -> AsyncIterator[None]:
    result = await lsp_client.initialize_session(lsp.InitializeParams(
        capabilities=client_capabilities("neovim@v0.11.0")))
    lsp_client.server_said = result  # type: ignore[attr-defined]
    yield
    await lsp_client.shutdown_session()


async def pulled(client: LanguageClient, uri: str) -> list[lsp.Diagnostic]:
    report = await client.text_document_diagnostic_async(lsp.DocumentDiagnosticParams(
        lsp.TextDocumentIdentifier(uri)))
    assert isinstance(report, lsp.RelatedFullDocumentDiagnosticReport)
    return list(report.items)


async def open_and_wait(client: LanguageClient, uri: str, text: str) -> list[lsp.Diagnostic]:
    """Open `uri` holding `text`, and pull its diagnostics as Neovim does."""
    client.text_document_did_open(lsp.DidOpenTextDocumentParams(
        lsp.TextDocumentItem(uri=uri, language_id="stl", version=1, text=text)))
    return await pulled(client, uri)


def applied(text: str, edits: list[lsp.TextEdit]) -> str:
    """`text` (ASCII, `\\n` line ends) with `edits` made."""
    rows = text.split("\n")

    def offset(p: lsp.Position) -> int:
        return sum(len(r) + 1 for r in rows[:p.line]) + p.character

    for e in sorted(edits, key=lambda e: (e.range.start.line, e.range.start.character),
                    reverse=True):
        text = text[:offset(e.range.start)] + e.new_text + text[offset(e.range.end):]
    return text


@in_session
async def test_the_capabilities_are_advertised(client: LanguageClient) -> None:
    caps = client.server_said.capabilities  # type: ignore[attr-defined]
    assert isinstance(caps.code_action_provider, lsp.CodeActionOptions)
    assert set(caps.code_action_provider.code_action_kinds or ()) == {"quickfix",
                                                                      "source.format"}
    assert caps.rename_provider == lsp.RenameOptions(prepare_provider=True)
    assert caps.references_provider and caps.document_highlight_provider
    assert caps.workspace_symbol_provider


@in_session
async def test_a_quick_fix_repairs_the_file(client: LanguageClient, tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    _, uri = write(tmp_path, "arm.stl", BROKEN)
    [diagnostic] = await open_and_wait(client, uri, BROKEN)
    assert diagnostic.code == "E0101"
    assert diagnostic.code_description is not None
    assert diagnostic.code_description.href.startswith("file://")
    assert diagnostic.code_description.href.endswith("/E0101.md")
    actions = await client.text_document_code_action_async(lsp.CodeActionParams(
        lsp.TextDocumentIdentifier(uri), diagnostic.range,
        lsp.CodeActionContext([diagnostic], only=[lsp.CodeActionKind.QuickFix])))
    assert actions is not None
    [action] = actions
    assert isinstance(action, lsp.CodeAction)
    assert action.title == "replace `speeed` with `speed`" and action.is_preferred
    assert list(action.diagnostics or ()) == [diagnostic]
    assert action.edit is not None and action.edit.changes is not None
    fixed = applied(BROKEN, action.edit.changes[uri])
    client.text_document_did_change(lsp.DidChangeTextDocumentParams(
        lsp.VersionedTextDocumentIdentifier(version=2, uri=uri),
        [lsp.TextDocumentContentChangeWholeDocument(fixed)]))
    assert await pulled(client, uri) == []


@in_session
async def test_format_document_is_offered(client: LanguageClient, tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    messy = CLEAN.replace("let calm = speed < 0.5", "let   calm=speed<0.5")
    _, uri = write(tmp_path, "arm.stl", messy)
    assert await open_and_wait(client, uri, messy) == []
    actions = await client.text_document_code_action_async(lsp.CodeActionParams(
        lsp.TextDocumentIdentifier(uri), lsp.Range(lsp.Position(0, 0), lsp.Position(0, 0)),
        lsp.CodeActionContext([], only=[lsp.CodeActionKind.Source])))
    assert actions is not None
    [action] = actions
    assert isinstance(action, lsp.CodeAction) and action.kind == "source.format"
    assert action.edit is not None and action.edit.changes is not None
    assert "let calm = speed < 0.5" in action.edit.changes[uri][0].new_text


@in_session
async def test_rename(client: LanguageClient, tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    _, uri = write(tmp_path, "arm.stl", CLEAN)
    await open_and_wait(client, uri, CLEAN)
    where = position_of(CLEAN, "calm", 2)
    ready = await client.text_document_prepare_rename_async(lsp.PrepareRenameParams(
        lsp.TextDocumentIdentifier(uri), where))
    assert ready == lsp.Range(lsp.Position(4, 40), lsp.Position(4, 44))
    edit = await client.text_document_rename_async(lsp.RenameParams(
        lsp.TextDocumentIdentifier(uri), where, "slow"))
    assert edit is not None and edit.changes is not None
    assert applied(CLEAN, edit.changes[uri]) == CLEAN.replace("calm", "slow")


@pytest.mark.parametrize(("needle", "why"), [
    ("always", "`always` is a keyword"), ("deg", "`deg` is a unit"),
    ("angle", "`angle` is a signal of schema `arm`")])
@in_session
async def test_rename_is_refused_with_a_reason(client: LanguageClient, tmp_path: Path,
                                               needle: str, why: str) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    _, uri = write(tmp_path, "arm.stl", CLEAN)
    await open_and_wait(client, uri, CLEAN)
    where = position_of(CLEAN, needle)
    with pytest.raises(JsonRpcException) as refused:
        await client.text_document_prepare_rename_async(lsp.PrepareRenameParams(
            lsp.TextDocumentIdentifier(uri), where))
    assert refused.value.code == lsp.LSPErrorCodes.RequestFailed
    assert refused.value.message.startswith(why)
    with pytest.raises(JsonRpcException) as again:
        await client.text_document_rename_async(lsp.RenameParams(
            lsp.TextDocumentIdentifier(uri), where, "other"))
    assert again.value.message == refused.value.message


@in_session
async def test_references_reach_the_schema_file(client: LanguageClient, tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    _, uri = write(tmp_path, "arm.stl", CLEAN)
    await open_and_wait(client, uri, CLEAN)
    found = await client.text_document_references_async(lsp.ReferenceParams(
        text_document=lsp.TextDocumentIdentifier(uri), position=position_of(CLEAN, "speed"),
        context=lsp.ReferenceContext(include_declaration=True)))
    assert found is not None
    assert [Path(loc.uri).name for loc in found] == ["arm.schema.toml", "arm.stl"]
    line = SCHEMA.split("\n")[found[0].range.start.line]
    assert line[found[0].range.start.character:found[0].range.end.character] == "speed"
    calm = await client.text_document_references_async(lsp.ReferenceParams(
        text_document=lsp.TextDocumentIdentifier(uri), position=position_of(CLEAN, "calm"),
        context=lsp.ReferenceContext(include_declaration=False)))
    assert calm is not None and [loc.range.start.line for loc in calm] == [3, 4]


@in_session
async def test_document_highlight(client: LanguageClient, tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    _, uri = write(tmp_path, "arm.stl", CLEAN)
    await open_and_wait(client, uri, CLEAN)
    found = await client.text_document_document_highlight_async(lsp.DocumentHighlightParams(
        lsp.TextDocumentIdentifier(uri), position_of(CLEAN, "limit")))
    assert found is not None
    assert [(h.range.start.line, h.kind) for h in found] == [
        (1, lsp.DocumentHighlightKind.Write), (3, lsp.DocumentHighlightKind.Read)]
    nothing = await client.text_document_document_highlight_async(lsp.DocumentHighlightParams(
        lsp.TextDocumentIdentifier(uri), position_of(CLEAN, "always")))
    assert nothing is not None and len(nothing) == 0


@in_session
async def test_workspace_symbols(client: LanguageClient, tmp_path: Path) -> None:
    write(tmp_path, "arm.schema.toml", SCHEMA)
    _, uri = write(tmp_path, "arm.stl", CLEAN)
    await open_and_wait(client, uri, CLEAN)
    found = await client.workspace_symbol_async(lsp.WorkspaceSymbolParams(query="settl"))
    assert found is not None
    # (read back as SymbolInformation or WorkspaceSymbol: the two shapes coincide here)
    assert ("settles", uri) in [(s.name, s.location.uri) for s in found]
