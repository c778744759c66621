"""`stlc.lsp_edits` in process: quick fixes, rename, references, highlights, workspace
symbols and the links to the error pages, from an analysis (no server).

The quick fixes are tests as data: each bad text, with the text its first fix makes, which
must then check clean (so a fix is both what the help says and a real repair).
"""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("pygls")

from lsprotocol import types as lsp

from stlc.diagnostics import Fix, render_json, render_text
from stlc.lsp import Analysis, _Lines, analyse, formatting_edits
from stlc.lsp_edits import (
    SOURCE_FORMAT,
    EditStyle,
    Refusal,
    code_actions,
    code_description,
    highlights,
    occurrences,
    parse_file,
    prepare_rename,
    references,
    rename,
    spec_files,
    workspace_symbols,
)

SCHEMA = """\
name = "arm"
dt = 0.1

[[signals]]
name = "angle"
unit = "rad"

[[signals]]
name = "speed"
unit = "m/s"
"""

ARM = "schema arm\n"
X = "signal x: float\nsignal y: float\n"

FIXES = [
    # (code, bad text, the text after its first fix)
    ("E0101", ARM + "spec a = always (speeed < 1)\n", ARM + "spec a = always (speed < 1)\n"),
    ("E0403", "schema amr\nspec a = always (speed < 1)\n", ARM + "spec a = always (speed < 1)\n"),
    ("E0206", "signal x: flaot\nspec a = always (x < 1)\n",
     "signal x: float\nspec a = always (x < 1)\n"),
    ("E0404", ARM + "signal speeed: float\nspec a = always (speed < 1)\n",
     ARM + "signal speed: float\nspec a = always (speed < 1)\n"),
    ("E0405", ARM + "signal speed: bool\nspec a = always (speed < 1)\n",
     ARM + "signal speed: float\nspec a = always (speed < 1)\n"),
    ("E0301", X + "spec a = always[5, 2] (x < 1)\n", X + "spec a = always[2, 5] (x < 1)\n"),
    ("E0302", X + "spec a = always[-1, 2] (x < 1)\n", X + "spec a = always[0, 2] (x < 1)\n"),
    ("E0303", X + "spec a = always[0, 2.5] (x < 1)\n", X + "spec a = always[0, 2] (x < 1)\n"),
    ("E0305", ARM + "spec a = always[0s, 0.25s] (speed < 1)\n",
     ARM + "spec a = always[0s, 0.2s] (speed < 1)\n"),
    ("E0204", ARM + "spec a = always (speed < 12 deg)\n", ARM + "spec a = always (speed < 12)\n"),
    ("E0205", X + "const c = x < 1\nspec a = always c\n", X + "let c = x < 1\nspec a = always c\n"),
    ("E0606", X + "param p in [10, 0]\nspec a = always (x < p)\n",
     X + "param p in [0, 10]\nspec a = always (x < p)\n"),
    ("E0207", X + "spec a = always (abs(x, y) < 1)\n", X + "spec a = always (abs(x - y) < 1)\n"),
    ("E0207", X + "spec a = always (2 * max(x + 1) < 1)\n",
     X + "spec a = always (2 * (x + 1) < 1)\n"),
    ("E0207", X + "spec a = always (min(y) < 1)\n", X + "spec a = always (y < 1)\n"),
    ("E0002", X + "spec a = x > 0 && y > 0\n", X + "spec a = x > 0 and y > 0\n"),
    ("E0002", X + "spec a = x > 0 || y > 0\n", X + "spec a = x > 0 or y > 0\n"),
    ("E0002", X + "spec a = x > 0&&y > 0\n", X + "spec a = x > 0 and y > 0\n"),
    ("E0002", X + "spec a = x > 0 => y > 0\n", X + "spec a = x > 0 -> y > 0\n"),
    ("E0002", X + "spec a = x =< 1\n", X + "spec a = x <= 1\n"),
    ("E0002", X + "spec a = x ≤ 1\n", X + "spec a = x <= 1\n"),
    ("E0002", X + "spec a = x > 0 ∧y > 0\n", X + "spec a = x > 0 and y > 0\n"),
    ("E0002", X + "spec a = □(x > 0)\n", X + "spec a = always(x > 0)\n"),
    ("E0001", X + "spec a = x > 0 AND y > 0\n", X + "spec a = x > 0 and y > 0\n"),
    ("E0001", ARM + "spec a = always (angle < 12 degrees)\n",
     ARM + "spec a = always (angle < 12 deg)\n"),
    ("E0001", X + "spec a = x > 0;\n", X + "spec a = x > 0\n"),
    ("E0001", X + "spec a = x\u200b > 0\n", X + "spec a = x > 0\n"),
    ("E0003", X + "spec a = x > 0)\n", X + "spec a = x > 0\n"),
    ("E0005", X + "spec a = always[0, 5) (x > 0)\n", X + "spec a = always[0, 5] (x > 0)\n"),
    ("E0005", X + "spec a = always(0, 5] (x > 0)\n", X + "spec a = always[0, 5] (x > 0)\n"),
    ("E0006", X + "spec a = always (0 < x < 2)\n", X + "spec a = always (0 < x and x < 2)\n"),
    ("E0006", X + "spec a = not 0 < x <= 2 * y\n", X + "spec a = not (0 < x and x <= 2 * y)\n"),
    ("E0006", X + "spec a = 0 < x < y < 2  # c\n",
     X + "spec a = 0 < x and x < y and y < 2  # c\n"),
    ("E0010", X + "let always = x > 0\nspec a = x > 1\n",
     X + "let always_ = x > 0\nspec a = x > 1\n"),
    ("E0011", X + "a = x > 0\n", X + "spec a = x > 0\n"),
    ("E0011", X + "spec a := x > 0\n", X + "spec a = x > 0\n"),
    ("E0012", ARM + "spec a = always[1s, 2] (speed < 1)\n",
     ARM + "spec a = always[1s, 2s] (speed < 1)\n"),
    ("E0012", ARM + "param p in [1s, 5]\nspec a = always[0, p] (speed < 1)\n",
     ARM + "param p in [1s, 5s]\nspec a = always[0, p] (speed < 1)\n"),
]


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    (tmp_path / "arm.schema.toml").write_text(SCHEMA, encoding="utf-8")
    return tmp_path


def checked(folder: Path, text: str, name: str = "doc.stl") -> Analysis:
    return analyse(text, str(folder / name), (folder,))


def lines(analysis: Analysis, encoding: str | None = None) -> _Lines:
    return _Lines.of(analysis.source, encoding, analysis.bom)


def applied(text: str, edits: list[lsp.TextEdit]) -> str:
    """`text` (one-line-per-`\\n`, UTF-16 columns) with `edits` made, last first."""
    rows = text.split("\n")
    offsets = [sum(len(r) + 1 for r in rows[:i]) for i in range(len(rows))]

    def offset(p: lsp.Position) -> int:
        row = rows[p.line]
        used, column = 0, 0
        while column < len(row) and used < p.character:
            used += len(row[column].encode("utf-16-le")) // 2
            column += 1
        return offsets[p.line] + column

    for e in sorted(edits, key=lambda e: (e.range.start.line, e.range.start.character),
                    reverse=True):
        text = text[:offset(e.range.start)] + e.new_text + text[offset(e.range.end):]
    return text


def everywhere(analysis: Analysis) -> lsp.Range:
    return lsp.Range(lsp.Position(0, 0), lines(analysis).end())


@pytest.mark.parametrize(("code", "bad", "fixed"), FIXES,
                         ids=[f"{c}-{i}" for i, (c, _, _) in enumerate(FIXES)])
def test_the_first_fix_repairs_the_file(folder: Path, code: str, bad: str, fixed: str) -> None:
    analysis = checked(folder, bad)
    with_fixes = [d for d in analysis.diagnostics if d.fixes]
    assert [d.code for d in with_fixes] == [code]
    actions = code_actions(analysis, lines(analysis), "file:///doc.stl", everywhere(analysis),
                           lsp.CodeActionContext([]), EditStyle())
    quick = [a for a in actions if a.kind == lsp.CodeActionKind.QuickFix]
    assert len(quick) == len(with_fixes[0].fixes)
    assert quick[0].edit is not None and quick[0].edit.changes is not None
    assert applied(bad, quick[0].edit.changes["file:///doc.stl"]) == fixed
    assert checked(folder, fixed).diagnostics == ()


def test_fixes_change_no_output(folder: Path) -> None:
    """A fix is for tools only: the text and JSON a diagnostic renders are what they were."""
    from stlc.diagnostics import Source

    analysis = checked(folder, FIXES[0][1])
    [d] = analysis.diagnostics
    bare = type(d)(d.code, d.message, d.span, d.label, d.help, d.notes, d.severity, d.path)
    assert d.fixes and bare == d
    sources = [Source(analysis.path, analysis.source)]
    assert render_text([d], sources) == render_text([bare], sources)
    assert render_json([d]) == render_json([bare])
    assert d.at("elsewhere").fixes == d.fixes


def test_quick_fix_titles_and_alternatives(folder: Path) -> None:
    analysis = checked(folder, X + "spec a = x > 0 && y > 0\nspec b = always[0, 2.5] (x < 1)\n")
    actions = code_actions(analysis, lines(analysis), "u", everywhere(analysis),
                           lsp.CodeActionContext([]), EditStyle())
    assert [a.title for a in actions] == ["replace `&&` with `and`", "replace `&&` with `&`"]
    assert all(a.is_preferred is None for a in actions)  # two ways: neither is preferred
    fine = checked(folder, X + "spec b = always[0, 2.5] (x < 1)\n")
    titles = [a.title for a in code_actions(fine, lines(fine), "u", everywhere(fine),
                                            lsp.CodeActionContext([]), EditStyle())]
    assert titles == ["replace `2.5` with `2`", "replace `2.5` with `3`"]
    removal = checked(folder, X + "spec a = x > 0;\n")
    [action] = code_actions(removal, lines(removal), "u", everywhere(removal),
                            lsp.CodeActionContext([]), EditStyle())
    assert action.title == "remove `;`" and action.is_preferred


def test_quick_fixes_follow_the_range_and_the_context(folder: Path) -> None:
    text = ARM + "let calm = speeed < 0.5\nspec safe = always (angel < 1 and calm)\n"
    analysis = checked(folder, text)
    positions = lines(analysis)
    first_line = lsp.Range(lsp.Position(1, 12), lsp.Position(1, 12))  # in `speeed`
    [only_first] = code_actions(analysis, positions, "u", first_line,
                                lsp.CodeActionContext([]), EditStyle())
    assert only_first.title == "replace `speeed` with `speed`"
    assert only_first.diagnostics is None
    # the client names a diagnostic elsewhere: its fix is offered, and linked to it
    where = positions.range(analysis.diagnostics[1].span)
    theirs = lsp.Diagnostic(where, "unknown name `angel`", code="E0101", source="stlc")
    actions = code_actions(analysis, positions, "u", first_line,
                           lsp.CodeActionContext([theirs]), EditStyle())
    assert [a.title for a in actions] == ["replace `speeed` with `speed`",
                                          "replace `angel` with `angle`"]
    assert actions[1].diagnostics == [theirs]
    nothing = code_actions(analysis, positions, "u", first_line,
                           lsp.CodeActionContext([], only=[lsp.CodeActionKind.Refactor]),
                           EditStyle())
    assert nothing == []


def test_edits_are_versioned_document_changes_when_the_client_takes_them(folder: Path) -> None:
    analysis = checked(folder, ARM + "spec a = always (speeed < 1)\n")
    [action] = code_actions(analysis, lines(analysis), "u", everywhere(analysis),
                            lsp.CodeActionContext([]), EditStyle(True, 7))
    assert action.edit is not None and action.edit.changes is None
    [change] = action.edit.document_changes or []
    assert isinstance(change, lsp.TextDocumentEdit)
    assert change.text_document == lsp.OptionalVersionedTextDocumentIdentifier("u", 7)


def test_format_document_is_a_source_action(folder: Path) -> None:
    analysis = checked(folder, X + "spec   a=always(x<1)\n")
    edits = formatting_edits(analysis, None)
    actions = code_actions(analysis, lines(analysis), "u", everywhere(analysis),
                           lsp.CodeActionContext([], only=[lsp.CodeActionKind.Source]),
                           EditStyle(), lambda: edits)
    [action] = actions
    assert action.kind == SOURCE_FORMAT and action.edit is not None
    assert action.edit.changes is not None
    assert applied(analysis.text, action.edit.changes["u"]) == X + "spec a = always x < 1\n"
    quick_only = code_actions(analysis, lines(analysis), "u", everywhere(analysis),
                              lsp.CodeActionContext([], only=[lsp.CodeActionKind.QuickFix]),
                              EditStyle(), lambda: edits)
    assert quick_only == []
    assert code_actions(analysis, lines(analysis), "u", everywhere(analysis),
                        lsp.CodeActionContext([]), EditStyle(), lambda: []) == []


# --------------------------------------------------------------------------------------------
# Rename, references, highlights
# --------------------------------------------------------------------------------------------

DOC = """\
schema arm
const limit = 30 deg
param tau in [5, 10]
param t0 in [0, 2]
let calm = speed < 0.5
spec safe = always (abs(angle) < limit and calm)
spec fast = eventually[t0, tau] calm and eventually[0, tau] calm  # calm, in a comment
"""


def position_of(text: str, needle: str, occurrence: int = 0, into: int = 1) -> lsp.Position:
    index = -1
    for _ in range(occurrence + 1):
        index = text.index(needle, index + 1)
    line = text.count("\n", 0, index)
    return lsp.Position(line, index - (text.rfind("\n", 0, index) + 1) + into)


def renamed(folder: Path, text: str, needle: str, new: str, occurrence: int = 0) -> str:
    analysis = checked(folder, text)
    edit = rename(analysis, lines(analysis), "u", position_of(text, needle, occurrence), new,
                  EditStyle())
    assert isinstance(edit, lsp.WorkspaceEdit) and edit.changes is not None
    return applied(text, edit.changes["u"])


@pytest.mark.parametrize(("needle", "new", "occurrence"), [
    ("limit", "bound", 1), ("calm", "slow", 2), ("tau", "horizon", 2), ("safe", "upright", 0)])
def test_rename_changes_every_occurrence(folder: Path, needle: str, new: str,
                                         occurrence: int) -> None:
    text = renamed(folder, DOC, needle, new, occurrence)
    old_count = len(occurrences(checked(folder, DOC))[needle])
    assert len(occurrences(checked(folder, text))[new]) == old_count
    assert needle not in occurrences(checked(folder, text))
    assert checked(folder, text).diagnostics == ()
    assert "# calm, in a comment" in text  # comments are not names


def test_rename_of_an_inline_signal_and_an_undeclared_name(folder: Path) -> None:
    text = "signal x: float\nspec a = always (x < 1 and eventually x > 2)\n"
    assert renamed(folder, text, "x", "height", 1) == \
        "signal height: float\nspec a = always (height < 1 and eventually height > 2)\n"
    broken = "signal x: float\nspec a = always (z < 1) and z > 0\n"
    assert renamed(folder, broken, "z", "w", 0) == \
        "signal x: float\nspec a = always (w < 1) and w > 0\n"


@pytest.mark.parametrize(("needle", "why"), [
    ("always", "`always` is a keyword"), ("abs", "`abs` is a built-in function"),
    ("deg", "`deg` is a unit"), ("30", "`30` is a number"), ("<", "`<` is an operator"),
    ("and", "`and` is a keyword"), ("arm", "`arm` names the schema file `arm.schema.toml`"),
    ("angle", "`angle` is a signal of schema `arm` (arm.schema.toml)"),
    ("[0", "`[` is an operator or a symbol"), ("param", "`param` is a keyword"),
    ("in [", "`in` is a keyword")])
def test_prepare_rename_refuses_what_is_not_a_name(folder: Path, needle: str, why: str) -> None:
    analysis = checked(folder, DOC)
    answer = prepare_rename(analysis, lines(analysis), position_of(DOC, needle, into=0))
    assert isinstance(answer, Refusal) and answer.message.startswith(why), answer
    if needle == "angle":
        refused = rename(analysis, lines(analysis), "u", position_of(DOC, needle), "theta",
                         EditStyle())
        assert refused == answer


def test_prepare_rename_gives_the_name_under_the_cursor(folder: Path) -> None:
    analysis = checked(folder, DOC)
    for into in (0, 2, 5):  # at the start, inside, at the end of `limit`
        answer = prepare_rename(analysis, lines(analysis), position_of(DOC, "limit", 1, into))
        assert answer == lsp.Range(lsp.Position(5, 33), lsp.Position(5, 38))
    comment = prepare_rename(analysis, lines(analysis), position_of(DOC, "calm,"))
    assert isinstance(comment, Refusal)
    unparsed = checked(folder, DOC + "spec broken = (\n")
    assert isinstance(prepare_rename(unparsed, lines(unparsed), position_of(DOC, "calm")),
                      Refusal)


@pytest.mark.parametrize(("new", "why"), [
    ("calm", "`calm` is already a name"), ("speed", "`speed` is already a signal of schema"),
    ("2x", "`2x` is not a name"), ("always", "`always` is a reserved word"),
    ("G", "`G` is a reserved word"), ("max", "`max` is a built-in function"),
    ("rad", "`rad` is a built-in unit"), ("in", "`in` is a reserved word"), ("", "`` is not")])
def test_rename_refuses_a_bad_or_taken_name(folder: Path, new: str, why: str) -> None:
    analysis = checked(folder, DOC)
    answer = rename(analysis, lines(analysis), "u", position_of(DOC, "limit"), new, EditStyle())
    assert isinstance(answer, Refusal) and answer.message.startswith(why), answer


def test_references_and_highlights(folder: Path) -> None:
    analysis = checked(folder, DOC)
    positions = lines(analysis)
    calm = position_of(DOC, "calm")
    every = references(analysis, positions, "u", calm, True, lambda s, n: None)
    assert [loc.range.start.line for loc in every] == [4, 5, 6, 6]
    uses = references(analysis, positions, "u", calm, False, lambda s, n: None)
    assert [loc.range.start.line for loc in uses] == [5, 6, 6]
    kinds = [h.kind for h in highlights(analysis, positions, calm)]
    assert kinds == [lsp.DocumentHighlightKind.Write] + [lsp.DocumentHighlightKind.Read] * 3
    tau = highlights(analysis, positions, position_of(DOC, "tau"))
    assert [(h.range.start.line, h.range.start.character) for h in tau] == \
        [(2, 6), (6, 27), (6, 55)]
    schema_file = lsp.Location("file:///arm.schema.toml", lsp.Range(lsp.Position(4, 8),
                                                                    lsp.Position(4, 13)))
    angle = references(analysis, positions, "u", position_of(DOC, "angle"), True,
                       lambda s, n: schema_file if n == "angle" else None)
    assert angle[0] == schema_file and [loc.uri for loc in angle[1:]] == ["u"]
    assert references(analysis, positions, "u", position_of(DOC, "always"), True,
                      lambda s, n: None) == []


def test_positions_count_a_byte_order_mark(folder: Path) -> None:
    """Names never follow a wide character on their line (only a comment may hold one), but
    a byte order mark shifts the first line by one code unit in every encoding."""
    text = "\ufeffsignal x: float\nspec a = always (x > 0)  # 😀\n"
    analysis = checked(folder, text)
    assert analysis.bom
    for encoding, width in ((None, 1), ("utf-32", 1), ("utf-8", 3)):
        found = highlights(analysis, lines(analysis, encoding), lsp.Position(1, 17))
        assert [(h.range.start.line, h.range.start.character) for h in found] == \
            [(0, 7 + width), (1, 17)]


def test_workspace_symbols(folder: Path) -> None:
    analysis = checked(folder, DOC)
    found = workspace_symbols([("u", analysis, lines(analysis))], "cl")
    assert [(s.name, s.kind) for s in found] == [("calm", lsp.SymbolKind.Variable)]
    assert {s.name for s in workspace_symbols([("u", analysis, lines(analysis))], "")} == \
        {"limit", "tau", "t0", "calm", "safe", "fast"}
    (folder / "other.stl").write_text(X + "spec zz_top = always (x < 1)\n", encoding="utf-8")
    (folder / "bad.stl").write_bytes(b"\xff\xfe")
    (folder / ".hidden").mkdir()
    (folder / ".hidden" / "h.stl").write_text(X + "spec zz_hidden = x > 0\n", encoding="utf-8")
    on_disk = [(uri, parse_file(path)) for uri, path in spec_files([str(folder)], ["u"])]
    assert sorted(Path(p.path).name for _, p in on_disk) == ["bad.stl", "other.stl"]
    symbols = workspace_symbols([(uri, p, _Lines.of(p.source, None, p.bom)) for uri, p in on_disk],
                                "zz")
    assert [s.name for s in symbols] == ["zz_top"]
    (folder / "deeper").mkdir()
    (folder / "deeper" / "d.stl").write_text(X + "spec deep = x > 0\n", encoding="utf-8")
    assert [p.name for _, p in spec_files([str(folder)], [], max_folders=1)] == \
        ["bad.stl", "other.stl"]
    assert [p.name for _, p in spec_files([str(folder)], [], limit=1)] == ["bad.stl"]


def test_every_error_page_is_linked() -> None:
    pages = sorted((Path(__file__).parents[1] / "docs" / "errors").glob("E*.md"))
    assert pages
    for page in pages:
        link = code_description(page.stem)
        assert link is not None and link.href.startswith("file://")
        assert Path(link.href.removeprefix("file://")).read_text(encoding="utf-8") == \
            page.read_text(encoding="utf-8")
    assert code_description("E9999") is None and code_description("bogus") is None


def test_the_fix_type_is_plain_data() -> None:
    from stlc.ast import Span

    fix = Fix(Span(0, 1, 1, 1, 1, 2), "x")
    assert fix == Fix(Span(0, 1, 1, 1, 1, 2), "x") and hash(fix) == hash(Fix(fix.span, "x"))


# --------------------------------------------------------------------------------------------
# Every request at many points of every prefix of a file: answered, never raising
# --------------------------------------------------------------------------------------------


def every_answer(folder: Path, text: str, encoding: str | None = None) -> None:
    analysis = checked(folder, text)
    positions = lines(analysis, encoding) if analysis.source else _Lines.of("", encoding)
    rows = text.split("\n")
    points = [lsp.Position(row, col) for row, line in enumerate(rows)
              for col in (*range(0, len(line) + 2, 3), len(line))]
    for style in (EditStyle(), EditStyle(True, 1)):
        code_actions(analysis, positions, "u", lsp.Range(lsp.Position(0, 0),
                                                         lsp.Position(len(rows), 0)),
                     lsp.CodeActionContext([]), style, lambda: formatting_edits(analysis, None))
    for point in [*points, lsp.Position(len(rows) + 2, 0), lsp.Position(0, 10**6)]:
        prepare_rename(analysis, positions, point)
        rename(analysis, positions, "u", point, "fresh", EditStyle())
        references(analysis, positions, "u", point, True, lambda s, n: None)
        highlights(analysis, positions, point)
    workspace_symbols([("u", analysis, positions)], "a")


def test_every_prefix_is_answered(folder: Path) -> None:
    broken = DOC.replace("speed < 0.5", "speeed < 0.5 && x").replace("[5, 10]", "[10, 5]")
    for text in (DOC, broken):
        for cut in range(0, len(text) + 1, 5):
            every_answer(folder, text[:cut])
    every_answer(folder, "\ufeff" + DOC.replace("\n", "\r\n") + "# 😀 é\r", "utf-8")


def test_diagnostics_carry_their_links(folder: Path) -> None:
    from stlc.lsp import schema_diagnostics, to_lsp_diagnostics

    analysis = checked(folder, ARM + "spec a = always (speeed < 1)\n")
    [shown] = to_lsp_diagnostics(analysis, "u", None)
    assert shown.code_description == code_description("E0101")
    (folder / "bad.schema.toml").write_text("name = \n", encoding="utf-8")
    [broken] = schema_diagnostics(str(folder / "bad.schema.toml"), None)
    assert broken.code_description == code_description(str(broken.code))
    assert broken.code_description is not None
