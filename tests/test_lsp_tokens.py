"""Semantic tokens, word hover, inlay hints, signature help, folding and pull diagnostics of
`stlc lsp`: the pure functions of stlc/lsp_tokens.py and stlc/lsp_hints.py on every shipped
spec and on garbage, then each request over stdio through the real server."""

from __future__ import annotations

import math
import re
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

from stlc.lsp import Analysis, _unit_counter, analyse, to_lsp_diagnostics  # noqa: E402
from stlc.lsp_hints import folding_ranges, inlay_hints, signature_help  # noqa: E402
from stlc.lsp_tokens import (  # noqa: E402
    _DECLARING,
    FIXED,
    LEGEND,
    PUNCTUATION,
    TOKEN_MODIFIERS,
    TOKEN_TYPES,
    classified,
    lexemes,
    semantic_tokens,
    tokens_delta,
    word_hover,
)
from stlc.operators import DECLARATIONS, OPERATORS  # noqa: E402
from stlc.syntax import lark_parser  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted([*ROOT.glob("specs/*.stl"), *ROOT.glob("examples/**/*.stl")])

SCHEMA = """\
name = "arm"
dt = 0.02

[[signals]]
name = "angle"
unit = "rad"

[[signals]]
name = "stopped"
type = "bool"
"""

SPEC = """\
# a toy arm
# two comment lines fold
schema arm
const limit = 30 deg
let calm = not stopped
spec safe = always[0s, 2.5s] (abs(angle) < limit
                              and calm)
spec late = G[0.05s, 1s] min(angle, 1) < max(angle, -1, 2)
"""


def analysed(text: str, folder: Path, name: str = "doc.stl") -> Analysis:
    return analyse(text, str(folder / name), (folder,))


def decoded(data: Sequence[int], text: str, encoding: str | None = None,
            ) -> list[tuple[str, str, tuple[str, ...]]]:
    """The semantic token data read back: each token's text, type and modifiers."""
    assert len(data) % 5 == 0
    units = _unit_counter(encoding)
    lines = text.split("\n")
    out, line, start = [], 0, 0
    for i in range(0, len(data), 5):
        d_line, d_start, length, kind, bits = data[i:i + 5]
        assert d_line >= 0 and d_start >= 0 and length > 0
        line, start = line + d_line, (start if d_line == 0 else 0) + d_start
        row = lines[line]
        # the characters whose units run from `start` for `length` units
        column, used = 0, 0
        while used < start:
            used += units(row[column])
            column += 1
        end, used = column, 0
        while used < length:
            used += units(row[end])
            end += 1
        modifiers = tuple(m for j, m in enumerate(TOKEN_MODIFIERS) if bits >> j & 1)
        out.append((row[column:end], TOKEN_TYPES[kind], modifiers))
    return out


# --------------------------------------------------------------------------------------------
# Semantic tokens
# --------------------------------------------------------------------------------------------


def test_every_terminal_of_the_grammar_has_a_kind() -> None:
    terminals = {t.name for t in lark_parser().terminals if not t.name.startswith("__")}
    assert terminals == set(FIXED) | {"NAME", "SECONDS"} | PUNCTUATION
    assert set(_DECLARING) == {"_" + word.upper() for word in DECLARATIONS}
    assert LEGEND.token_types == list(TOKEN_TYPES)


def pygments_kinds() -> dict[Any, set[str]]:
    """What the Pygments lexer's classes may be as semantic tokens (a plain `Name` is what it
    names, which the lexer does not know)."""
    token = pytest.importorskip("pygments.token", reason="the cross-check needs pygments")
    Keyword, Operator, Number, Name = token.Keyword, token.Operator, token.Number, token.Name
    return {
        Keyword: {"keyword"}, Keyword.Declaration: {"keyword"}, Keyword.Constant: {"keyword"},
        Operator: {"operator"}, Operator.Word: {"operator"}, Number.Integer: {"number"},
        Number.Float: {"number"}, token.Comment.Single: {"comment"}, Keyword.Type: {"type"},
        Name.Namespace: {"namespace"}, Name.Function: {"function"}, Name.Constant: {"variable"},
        Name.Variable: {"property", "variable", "parameter"},
        Name.Builtin: {"function", "type"}, Name: {"property", "variable", "parameter", "function"},
    }


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_shipped_specs_round_trip_and_agree_with_the_pygments_lexer(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    analysis = analyse(text, str(path), (path.parent,))
    assert analysis.program is not None
    tokens = decoded(semantic_tokens(analysis, None), text)
    spans = classified(analysis)
    assert [t[0] for t in tokens] == [analysis.source[t.start:t.end] for t in spans]
    # token for token where the Pygments lexer colours, of a kind its class allows
    kinds = pygments_kinds()
    from stlc.highlight import StlLexer  # imports pygments
    by_start = {t.start: (value, kind) for t, (value, kind, _) in zip(spans, tokens, strict=True)}
    offset, coloured = 0, 0
    for kind, value in StlLexer().get_tokens(text):
        if kind in kinds and value.strip():
            assert by_start[offset][0] == value
            assert by_start[offset][1] in kinds[kind], (value, kind)
            coloured += 1
        offset += len(value)
    assert coloured == len(tokens)  # and nothing coloured that the lexer does not colour
    # every signal of the schema is a property with its type
    schema = analysis.schema
    if schema is not None:
        for value, kind, modifiers in tokens:
            if value in schema.names and kind == "property":
                assert modifiers in ((schema[value].type,), ("declaration", schema[value].type))


def test_names_are_what_they_name(tmp_path: Path) -> None:
    (tmp_path / "arm.schema.toml").write_text(SCHEMA, encoding="utf-8")
    text = SPEC + "param p in [0, 1]\nsignal lever: bool\nspec q = lever and p < 1 and undeclared\n"
    tokens = decoded(semantic_tokens(analysed(text, tmp_path), None), text)
    kinds = {(value, kind, modifiers) for value, kind, modifiers in tokens}
    assert {("arm", "namespace", ()), ("limit", "variable", ("declaration", "readonly")),
            ("limit", "variable", ("readonly",)), ("calm", "variable", ("declaration",)),
            ("calm", "variable", ()), ("stopped", "property", ("bool",)),
            ("angle", "property", ("float",)), ("safe", "function", ("declaration",)),
            ("p", "parameter", ("declaration",)), ("p", "parameter", ()),
            ("lever", "property", ("declaration", "bool")), ("lever", "property", ("bool",)),
            ("bool", "type", ("defaultLibrary",)), ("abs", "function", ("defaultLibrary",)),
            ("2.5", "number", ()), ("s", "type", ("unit",)), ("deg", "type", ("unit",)),
            ("always", "keyword", ()), ("G", "keyword", ()), ("not", "operator", ()),
            ("in", "keyword", ()), ("# a toy arm", "comment", ())} <= kinds
    assert "undeclared" not in {value for value, _, _ in tokens}  # an unknown name: no colour


@pytest.mark.parametrize("encoding", [None, "utf-8", "utf-32"])
def test_positions_are_in_the_negotiated_units(tmp_path: Path, encoding: str | None) -> None:
    text = "\ufeffsignal x: float  # 😀 é\nspec s = always (x < 1) θ and 😀 x > 0  # ü\n"
    analysis = analysed(text, tmp_path)
    tokens = decoded(semantic_tokens(analysis, encoding), text, encoding)
    assert [t[0] for t in tokens] == [
        "signal", "x", "float", "# 😀 é", "spec", "s", "=", "always", "x", "<", "1", "and", "x",
        ">", "0", "# ü"]


def apply(data: Sequence[int], edits: Sequence[lsp.SemanticTokensEdit]) -> list[int]:
    out = list(data)
    for edit in sorted(edits, key=lambda e: e.start, reverse=True):
        out[edit.start:edit.start + edit.delete_count] = edit.data or []
    return out


def test_a_delta_applied_to_the_previous_tokens_is_the_full_result(tmp_path: Path) -> None:
    (tmp_path / "arm.schema.toml").write_text(SCHEMA, encoding="utf-8")
    versions = [SPEC, SPEC.replace("let calm", "let calmer"), SPEC + "spec more = F angle > 0\n",
                "# only a comment\n", SPEC.replace("schema arm\n", ""), "", SPEC]
    previous: list[int] = []
    for text in versions:
        current = semantic_tokens(analysed(text, tmp_path), "utf-16")
        edits = tokens_delta(previous, current)
        assert apply(previous, edits) == current
        assert all(e.start % 5 == 0 for e in edits)
        previous = current
    assert tokens_delta(previous, previous) == []


@given(st.lists(st.integers(0, 3), max_size=30), st.lists(st.integers(0, 3), max_size=30))
def test_a_delta_of_any_two_token_lists_applies(a: list[int], b: list[int]) -> None:
    assert apply(a, tokens_delta(a, b)) == b


def test_unlexable_characters_are_skipped_and_lexing_goes_on() -> None:
    text = "spec s = x ; y θθ and $ z # c\nlet"
    assert [w.text for w in lexemes(text)] == ["spec", "s", "=", "x", "y", "and", "z", "# c",
                                               "let"]


# --------------------------------------------------------------------------------------------
# Hover on words
# --------------------------------------------------------------------------------------------


def position_of(text: str, needle: str, occurrence: int = 0) -> lsp.Position:
    index = -1
    for _ in range(occurrence + 1):
        index = text.index(needle, index + 1)
    return lsp.Position(text.count("\n", 0, index), index - (text.rfind("\n", 0, index) + 1))


def hover_text(analysis: Analysis, text: str, needle: str, occurrence: int = 0) -> str | None:
    found = word_hover(analysis, position_of(text, needle, occurrence), None)
    if found is None:
        return None
    assert isinstance(found.contents, lsp.MarkupContent)
    return found.contents.value


def test_hover_on_keywords_operators_functions_and_units(tmp_path: Path) -> None:
    (tmp_path / "arm.schema.toml").write_text(SCHEMA, encoding="utf-8")
    text = SPEC + "spec sym = angle > 0 & !(angle > 1) -> next stopped\n"
    analysis = analysed(text, tmp_path)
    always = hover_text(analysis, text, "always")
    assert always is not None and "f holds at every step" in always
    assert "min over t' in [t+a, t+b] of rho(f, t')" in always and "`+inf`" in always
    assert hover_text(analysis, text, "G[") == always.replace("`always` · `G`", "`always` · `G`")
    assert "conjunction" in (hover_text(analysis, text, "&") or "")
    assert "max(-rho(f, t), rho(g, t))" in (hover_text(analysis, text, "->") or "")
    assert "negation" in (hover_text(analysis, text, "!(") or "")
    deg = hover_text(analysis, text, "deg") or ""
    assert "degrees" in deg and "`30 deg` = `0.523599` rad" in deg
    seconds = hover_text(analysis, text, "2.5s") or ""
    assert "`2.5s` is 125 steps of `dt = 0.02s`" in seconds
    assert "not a whole" not in seconds and "steps of" not in (hover_text(analysis, text,
                                                                           "0.05s") or "")
    assert "absolute value" in (hover_text(analysis, text, "abs") or "")
    assert "named number" in (hover_text(analysis, text, "const") or "")
    # names are stlc.lsp.hover_at's, comments and punctuation nobody's
    for needle in ("limit", "angle", "# a toy", "(abs"):
        assert hover_text(analysis, text, needle) is None


def _table_rows(markdown: str) -> dict[str, list[str]]:
    """The discrete-time tables' rows (dense time has its own, which hover does not show)."""
    rows = {}
    for line in markdown.split("## Dense time")[0].splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| `") and len(cells) >= 2:
            rows[cells[0]] = cells[1:]
    return rows


def test_each_operators_robustness_is_the_one_docs_semantics_md_defines() -> None:
    rows = _table_rows((ROOT / "docs" / "semantics.md").read_text(encoding="utf-8"))
    for op in OPERATORS:
        (written,) = [cells for formula, cells in rows.items()
                      if re.search(rf"\b{op.keyword}\b", formula.split(",")[0])]
        assert written[0] == op.robustness, op.keyword
        if op.family == "temporal":
            assert written[1] == op.empty_window, op.keyword


# --------------------------------------------------------------------------------------------
# Inlay hints, signature help, folding
# --------------------------------------------------------------------------------------------

EVERYWHERE = lsp.Range(lsp.Position(0, 0), lsp.Position(10**6, 0))


def hints(analysis: Analysis, where: lsp.Range = EVERYWHERE) -> list[tuple[int, int, str]]:
    return [(h.position.line, h.position.character, str(h.label))
            for h in inlay_hints(analysis, where, None)]


def test_inlay_hints_convert_degrees_and_count_steps(tmp_path: Path) -> None:
    (tmp_path / "arm.schema.toml").write_text(SCHEMA, encoding="utf-8")
    analysis = analysed(SPEC, tmp_path)
    assert hints(analysis) == [
        (3, len("const limit = 30 deg"), "= 0.5236 rad"),
        (5, len("spec safe = always[0s, 2.5s"), "= 125 steps"),
        # `0.05s` is 2.5 steps, which the checker reports: no hint
        (7, len("spec late = G[0.05s, 1s"), "= 50 steps")]
    assert hints(analysis, lsp.Range(lsp.Position(4, 0), lsp.Position(5, 80))) == [
        (5, len("spec safe = always[0s, 2.5s"), "= 125 steps")]
    assert math.isclose(math.radians(12), 0.2094, abs_tol=5e-5)  # the example
    # no `dt`, or dense time: seconds stay seconds
    (tmp_path / "nodt.schema.toml").write_text(SCHEMA.replace("dt = 0.02\n", "")
                                               .replace('"arm"', '"nodt"'), encoding="utf-8")
    assert [h[2] for h in hints(analysed(SPEC.replace("schema arm", "schema nodt"),
                                         tmp_path))] == ["= 0.5236 rad"]
    assert [h[2] for h in hints(analysed("# stlc: dense\n" + SPEC, tmp_path))] == [
        "= 0.5236 rad"]


def test_signature_help_in_calls_of_built_in_functions(tmp_path: Path) -> None:
    text = "signal x: float\nspec s = min(abs(x), max(x, 1, 2, 3)) < 1 and abs([\n"
    analysis = analysed(text, tmp_path)

    def active(needle: str) -> tuple[str, int] | None:
        position = position_of(text, needle)
        position.character += len(needle)
        found = signature_help(analysis, position, None)
        if found is None:
            return None
        (signature,) = found.signatures
        assert found.active_parameter == signature.active_parameter
        return signature.label, int(found.active_parameter or 0)

    assert active("min(") == ("min(a, b, ...)", 0)
    assert active("abs(") == ("abs(e)", 0)
    assert active("abs(x), ") == ("min(a, b, ...)", 1)
    assert active("max(x, 1, 2, 3") == ("max(a, b, ...)", 2)
    assert active("abs([") == ("abs(e)", 0)  # a bracket inside the call: still the call's
    assert active("spec s") is None and active(" < 1") is None


def test_folding_ranges(tmp_path: Path) -> None:
    text = SPEC + "\n# one comment\nspec one = F angle > 0  # trailing\n# two\n# three\n"
    ranges = folding_ranges(analysed(text, tmp_path))
    assert [(r.start_line, r.end_line, r.kind) for r in ranges] == [
        (0, 1, lsp.FoldingRangeKind.Comment), (5, 6, None), (11, 12, lsp.FoldingRangeKind.Comment)]


# --------------------------------------------------------------------------------------------
# Anything at all is answered
# --------------------------------------------------------------------------------------------


def every_answer(text: str, folder: Path) -> None:
    analysis = analysed(text, folder)
    for encoding in (None, "utf-8"):
        decoded(semantic_tokens(analysis, encoding), analysis.source if not analysis.bom
                else "\ufeff" + analysis.source, encoding)
    inlay_hints(analysis, EVERYWHERE, None)
    folding_ranges(analysis)
    rows = analysis.source.split("\n") if analysis.source else [""]
    for line, row in enumerate(rows):
        for column in range(0, len(row) + 2, 4):
            word_hover(analysis, lsp.Position(line, column), None)
            signature_help(analysis, lsp.Position(line, column), None)


def test_every_prefix_is_answered(tmp_path: Path) -> None:
    (tmp_path / "arm.schema.toml").write_text(SCHEMA, encoding="utf-8")
    for cut in range(0, len(SPEC) + 1, 5):
        every_answer(SPEC[:cut], tmp_path)


PIECES = ["schema", "arm", "spec", "let", "const", "signal", "param", "in", "=", "(", ")", "[",
          "]", ",", ":", "<", "-", "&", "#", " ", "angle", "always", "G", "abs", "min(", "\n",
          "\r", "😀", "θ", "\ufeff", "30 deg", "2.5s", "0.5", "float"]


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.lists(st.sampled_from(PIECES), max_size=40).map("".join))
def test_garbage_is_answered(tmp_path: Path, text: str) -> None:
    every_answer(text, tmp_path)


# --------------------------------------------------------------------------------------------
# Through the real server, over stdio
# --------------------------------------------------------------------------------------------

in_session = pytest.mark.asyncio(loop_scope="module")
SERVER = ClientServerConfig(server_command=[sys.executable, "-m", "stlc.cli", "lsp"])


async def _session(client: LanguageClient, flavour: str) -> AsyncIterator[None]:
    published: list[lsp.PublishDiagnosticsParams] = []
    client.published = published  # type: ignore[attr-defined]
    features = client.protocol.fm.features
    keep = features[lsp.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS]

    def record(params: lsp.PublishDiagnosticsParams) -> None:
        keep(params)
        published.append(params)

    features[lsp.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS] = record

    @client.feature(lsp.CLIENT_REGISTER_CAPABILITY)
    def register(ls: LanguageClient, params: lsp.RegistrationParams) -> None:
        pass
    result = await client.initialize_session(lsp.InitializeParams(
        capabilities=client_capabilities(flavour)))
    client.server_caps = result.capabilities  # type: ignore[attr-defined]
    yield
    await client.shutdown_session()


@pytest_lsp.fixture(scope="module", config=SERVER)
async def pusher(lsp_client: LanguageClient) -> AsyncIterator[None]:
    """A client that takes pushed diagnostics (VS Code's capabilities, as pytest-lsp has them)."""
    async for _ in _session(lsp_client, "visual-studio-code"):
        yield


@pytest_lsp.fixture(scope="module", config=SERVER)
async def puller(lsp_client: LanguageClient) -> AsyncIterator[None]:
    """A client that pulls diagnostics (Neovim's capabilities)."""
    async for _ in _session(lsp_client, "neovim"):
        yield


def opened(client: LanguageClient, folder: Path, text: str, name: str = "doc.stl") -> str:
    (folder / "arm.schema.toml").write_text(SCHEMA, encoding="utf-8")
    path = folder / name
    path.write_text(text, encoding="utf-8")
    uri = from_fs_path(str(path))
    assert uri is not None
    client.text_document_did_open(lsp.DidOpenTextDocumentParams(
        lsp.TextDocumentItem(uri=uri, language_id="stl", version=1, text=text)))
    return uri


@in_session
async def test_the_capabilities_are_advertised(pusher: LanguageClient) -> None:
    caps: lsp.ServerCapabilities = pusher.server_caps  # type: ignore[attr-defined]
    tokens = caps.semantic_tokens_provider
    assert isinstance(tokens, lsp.SemanticTokensOptions)
    assert list(tokens.legend.token_types) == list(TOKEN_TYPES)
    assert list(tokens.legend.token_modifiers) == list(TOKEN_MODIFIERS)
    assert tokens.full == lsp.SemanticTokensFullDelta(delta=True)
    assert isinstance(caps.signature_help_provider, lsp.SignatureHelpOptions)
    assert list(caps.signature_help_provider.trigger_characters or ()) == ["(", ","]
    assert caps.type_hierarchy_provider is None  # pygls 3.0 files signature help there
    assert caps.inlay_hint_provider and caps.folding_range_provider
    assert isinstance(caps.diagnostic_provider, lsp.DiagnosticOptions)
    assert caps.diagnostic_provider.inter_file_dependencies


@in_session
async def test_tokens_full_then_a_delta_after_an_edit(pusher: LanguageClient,
                                                      tmp_path: Path) -> None:
    uri = opened(pusher, tmp_path, SPEC)
    ident = lsp.TextDocumentIdentifier(uri)
    full = await pusher.text_document_semantic_tokens_full_async(lsp.SemanticTokensParams(ident))
    assert isinstance(full, lsp.SemanticTokens) and full.result_id
    assert list(full.data) == semantic_tokens(analysed(SPEC, tmp_path), None)
    edited = SPEC.replace("let calm = not stopped", "let calm = not stopped or angle > 1 deg")
    pusher.text_document_did_change(lsp.DidChangeTextDocumentParams(
        lsp.VersionedTextDocumentIdentifier(uri=uri, version=2),
        [lsp.TextDocumentContentChangeWholeDocument(text=edited)]))
    delta = await pusher.text_document_semantic_tokens_full_delta_async(
        lsp.SemanticTokensDeltaParams(ident, full.result_id))
    assert isinstance(delta, lsp.SemanticTokensDelta) and delta.result_id != full.result_id
    assert apply(full.data, delta.edits) == semantic_tokens(analysed(edited, tmp_path), None)
    # an id the server does not know: the full tokens again
    again = await pusher.text_document_semantic_tokens_full_delta_async(
        lsp.SemanticTokensDeltaParams(ident, "no such id"))
    assert isinstance(again, lsp.SemanticTokens)
    assert list(again.data) == semantic_tokens(analysed(edited, tmp_path), None)


@in_session
async def test_hover_hints_signatures_and_folding(pusher: LanguageClient,
                                                  tmp_path: Path) -> None:
    uri = opened(pusher, tmp_path, SPEC)
    ident = lsp.TextDocumentIdentifier(uri)
    hover = await pusher.text_document_hover_async(lsp.HoverParams(
        ident, position_of(SPEC, "always")))
    assert hover is not None and isinstance(hover.contents, lsp.MarkupContent)
    assert "min over t' in [t+a, t+b] of rho(f, t')" in hover.contents.value
    signal = await pusher.text_document_hover_async(lsp.HoverParams(
        ident, position_of(SPEC, "angle")))  # a name: what it was
    assert signal is not None and isinstance(signal.contents, lsp.MarkupContent)
    assert "signal angle: float" in signal.contents.value
    found = await pusher.text_document_inlay_hint_async(lsp.InlayHintParams(ident, EVERYWHERE))
    assert [h.label for h in found or []] == ["= 0.5236 rad", "= 125 steps", "= 50 steps"]
    inside = position_of(SPEC, "angle, -1")
    help_ = await pusher.text_document_signature_help_async(lsp.SignatureHelpParams(
        ident, lsp.Position(inside.line, inside.character + len("angle, "))))
    assert help_ is not None and help_.signatures[0].label == "max(a, b, ...)"
    assert help_.active_parameter == 1
    folds = await pusher.text_document_folding_range_async(lsp.FoldingRangeParams(ident))
    assert [(f.start_line, f.end_line) for f in folds or []] == [(0, 1), (5, 6)]


@in_session
async def test_a_client_that_pulls_diagnostics_gets_them_once(puller: LanguageClient,
                                                              tmp_path: Path) -> None:
    broken = SPEC.replace("not stopped", "not stoped") + "spec safe = F angle > 0\n"
    uri = opened(puller, tmp_path, broken)
    report = await puller.text_document_diagnostic_async(lsp.DocumentDiagnosticParams(
        lsp.TextDocumentIdentifier(uri)))
    assert isinstance(report, lsp.RelatedFullDocumentDiagnosticReport)
    expected = to_lsp_diagnostics(analysed(broken, tmp_path), uri, None)
    assert [(d.code, d.range) for d in report.items] == [(d.code, d.range) for d in expected]
    assert {d.code for d in expected} == {"E0101", "E0102", "E0305"}
    # the check that answered the pull pushed nothing (a push would have come first)
    published: list[lsp.PublishDiagnosticsParams] = puller.published  # type: ignore[attr-defined]
    assert [p for p in published if p.uri == uri] == []
    schema = from_fs_path(str(tmp_path / "arm.schema.toml"))
    assert schema is not None
    puller.text_document_did_open(lsp.DidOpenTextDocumentParams(lsp.TextDocumentItem(
        uri=schema, language_id="toml", version=1, text=SCHEMA)))
    clean = await puller.text_document_diagnostic_async(lsp.DocumentDiagnosticParams(
        lsp.TextDocumentIdentifier(schema)))
    assert isinstance(clean, lsp.RelatedFullDocumentDiagnosticReport) and not clean.items
