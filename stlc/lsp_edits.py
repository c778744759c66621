"""What the language server edits and finds by name: quick fixes, rename, references.

What goes in: one checked document (the server's `stlc.lsp.Analysis`, read through the
`Checked` protocol below), a `Positions` converter between stlc's spans and the client's
positions (`stlc.lsp._Lines`), and the request's position or range.
What comes out: lsprotocol values, from pure functions the server's handlers call:

- `code_actions`: a quick fix for each replacement a diagnostic suggests (`Diagnostic.fixes`,
  filled where the checker and the syntax-error table write their `help`), and "format
  document" (`stlc fmt`'s edit) as a `source.format` action;
- `prepare_rename`, `rename`, `references`, `highlights`: the occurrences of a name
  (`occurrences`): its declaration(s) and every use, in bodies and interval bounds, across
  the file. Consts, lets, specs, params and the file's own `signal` lines can be renamed; a
  signal of the named schema cannot (its name is the schema file's and every trace's), but
  its references include its line in the schema file;
- `workspace_symbols`: the declarations of every document given;
- `code_description`: a `file://` link from a diagnostic's code to its page, `E0101.md`,
  where the installed package holds it (`stlc explain E0101` prints the same page).

A request that cannot be answered for a reason the user should read (a keyword under the
cursor, a schema signal, a name that is taken) gets a `Refusal`, which the server turns into
an error response carrying the message.

This module imports nothing of `stlc.lsp` (which registers it), so the two never form a
circle: what it needs of a document and of positions is the two protocols.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Protocol

from lark import Token
from lsprotocol import types as lsp
from pygls.uris import from_fs_path

from stlc import ast
from stlc.diagnostics import Diagnostic, Fix, StlError
from stlc.operators import FUNCTIONS, RESERVED, UNITS
from stlc.parser import parse
from stlc.schema import Schema
from stlc.source import decode, span_at
from stlc.syntax import tokens

__all__ = ["Checked", "EditStyle", "Occurrence", "Positions", "Refusal", "code_actions",
           "code_description", "highlights", "occurrences", "prepare_rename", "references",
           "rename", "workspace_symbols"]

SOURCE_FORMAT = "source.format"
"""The code action kind of "format document" (a `source` action, as clients list them)."""
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_PAGE = re.compile(r"E\d{4}\.md")


class Checked(Protocol):
    """What this module reads of a checked document (`stlc.lsp.Analysis` has it)."""

    @property
    def text(self) -> str: ...
    @property
    def path(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def file(self) -> ast.SpecFile | None: ...
    @property
    def diagnostics(self) -> tuple[Diagnostic, ...]: ...
    @property
    def schema(self) -> Schema | None: ...


class Positions(Protocol):
    """Converts stlc's spans to the client's ranges and back (`stlc.lsp._Lines`)."""

    def range(self, span: ast.Span) -> lsp.Range: ...
    def offset(self, position: lsp.Position) -> int: ...


@dataclass(frozen=True, slots=True)
class Refusal:
    """Why a request is refused, in words for the user."""

    message: str


@dataclass(frozen=True, slots=True)
class EditStyle:
    """How the client takes a `WorkspaceEdit`: `documentChanges` (versioned) when it says it
    can (`workspace.workspaceEdit.documentChanges`), else `changes`."""

    document_changes: bool = False
    version: int | None = None
    """The document's version the edits are made against."""

    def edit(self, uri: str, edits: Sequence[lsp.TextEdit]) -> lsp.WorkspaceEdit:
        if self.document_changes:
            return lsp.WorkspaceEdit(document_changes=[lsp.TextDocumentEdit(
                lsp.OptionalVersionedTextDocumentIdentifier(uri, self.version), list(edits))])
        return lsp.WorkspaceEdit(changes={uri: list(edits)})


# --------------------------------------------------------------------------------------------
# Quick fixes and the source action
# --------------------------------------------------------------------------------------------


def code_actions(doc: Checked, positions: Positions, uri: str, wanted: lsp.Range,
                 context: lsp.CodeActionContext, style: EditStyle,
                 formatting: Callable[[], Sequence[lsp.TextEdit] | None] = lambda: None,
                 ) -> list[lsp.CodeAction]:
    """The quick fixes of the diagnostics in `wanted` (or named in `context`), then "format
    document" when `formatting()` (the formatter's edits, asked for only when that kind is
    wanted) changes something; only the kinds `context.only` asks for."""
    actions: list[lsp.CodeAction] = []
    if _asked(context.only, lsp.CodeActionKind.QuickFix):
        offered: set[Fix] = set()  # two diagnostics with one fix (two signals in a const)
        for d in doc.diagnostics:
            if d.fixes and d.path in ("", doc.path) and not offered.issuperset(d.fixes):
                actions += _quick_fixes(doc, positions, uri, d, wanted, context, style)
                offered.update(d.fixes)
    edits = formatting() if _asked(context.only, SOURCE_FORMAT) else None
    if edits:
        actions.append(lsp.CodeAction("Format document (stlc fmt)", kind=SOURCE_FORMAT,
                                      edit=style.edit(uri, edits)))
    return actions


def _asked(only: Sequence[str] | None, kind: str) -> bool:
    """Whether an action of `kind` is wanted: kinds nest at dots (`source` holds
    `source.format`)."""
    if only is None:
        return True
    asked = [k.value if isinstance(k, lsp.CodeActionKind) else k for k in only]
    return any(kind == k or kind.startswith(k + ".") or not k for k in asked)


def _quick_fixes(doc: Checked, positions: Positions, uri: str, d: Diagnostic,
                 wanted: lsp.Range, context: lsp.CodeActionContext,
                 style: EditStyle) -> list[lsp.CodeAction]:
    where = positions.range(d.span)
    theirs = [c for c in context.diagnostics
              if c.range == where and str(c.code) == d.code and c.source in (None, "stlc")]
    if not theirs and not _overlaps(where, wanted):
        return []
    return [lsp.CodeAction(
        _title(doc.source, fix), kind=lsp.CodeActionKind.QuickFix, diagnostics=theirs or None,
        is_preferred=len(d.fixes) == 1 or None,
        edit=style.edit(uri, [lsp.TextEdit(positions.range(fix.span), fix.text)]))
        for fix in d.fixes]


def _overlaps(a: lsp.Range, b: lsp.Range) -> bool:
    def key(p: lsp.Position) -> tuple[int, int]:
        return p.line, p.character

    return key(a.start) <= key(b.end) and key(b.start) <= key(a.end)


def _title(source: str, fix: Fix) -> str:
    old = source[fix.span.start:fix.span.end]
    new = fix.text.strip() or fix.text
    if not old:
        return f"insert `{new}`"
    if not fix.text:
        return f"remove `{old}`" if old.isprintable() else f"remove U+{ord(old[0]):04X}"
    return f"replace `{old}` with `{new}`"


# --------------------------------------------------------------------------------------------
# Links from codes to their pages
# --------------------------------------------------------------------------------------------


def code_description(code: str) -> lsp.CodeDescription | None:
    """A `file://` link to `code`'s page in the installed package (`stlc.errors`, or
    `docs/errors` in a checkout); None when there is no such file (a zipped install, a
    code without a page): a link to a web site would name a host nobody runs."""
    href = _page_links().get(code)
    return lsp.CodeDescription(href) if href is not None else None


@cache
def _page_links() -> dict[str, str]:
    folder: Traversable
    try:
        folder = resources.files("stlc.errors")
    except ModuleNotFoundError:  # a checkout on the path (or an editable install made
        folder = Path(__file__).resolve().parents[1] / "docs" / "errors"  # before the pages)
    if not folder.is_dir():
        return {}
    # a page is linked only where it is a file on disk (not inside a zip)
    return {page.stem: page.as_uri() for page in folder.iterdir()
            if isinstance(page, Path) and _PAGE.fullmatch(page.name) and page.is_file()}


# --------------------------------------------------------------------------------------------
# Occurrences of names: rename, references, highlights
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Occurrence:
    """Where a name is written: its declaration (`declares`) or a use."""

    name: str
    span: ast.Span
    declares: bool = False


def occurrences(doc: Checked) -> dict[str, list[Occurrence]]:
    """Every name written in the file, with its declarations and uses in source order (the
    namespace is flat: a name means the same everywhere)."""
    found: dict[str, list[Occurrence]] = {}
    source = doc.source
    for decl in doc.file.decls if doc.file is not None else ():
        if isinstance(decl, ast.SchemaRef):
            continue
        found.setdefault(decl.name, []).append(Occurrence(decl.name, decl.name_span, True))
        body = decl.value if isinstance(decl, ast.ConstDecl | ast.LetDecl) else \
            decl.formula if isinstance(decl, ast.SpecDecl) else None
        if body is not None:
            for use in _uses(body, source):
                found.setdefault(use.name, []).append(use)
    for spots in found.values():
        spots.sort(key=lambda o: o.span.start)
    return found


def _uses(body: ast.Node, source: str) -> Iterator[Occurrence]:
    """The names used in `body`: `Name` nodes and the parameters written as interval bounds."""
    stack = [body]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.Name):
            yield Occurrence(node.id, node.span)
        elif isinstance(node, ast.Temporal | ast.BinaryTemporal) and node.interval is not None:
            yield from _bound_names(node.interval, source)
        stack.extend(reversed(ast.children(node)))


def _bound_names(interval: ast.Interval, source: str) -> Iterator[Occurrence]:
    span = interval.span
    if not interval.params or not span.line:
        return
    text = source[span.start:span.end]
    for name in dict.fromkeys(interval.params):
        for m in re.finditer(rf"(?<![A-Za-z0-9_]){re.escape(name)}(?![A-Za-z0-9_])", text):
            yield Occurrence(name, span_at(source, span.start + m.start(), len(name)))


def _token_at(source: str, offset: int) -> Token | None:
    """The token under `offset`, or just before it (the cursor at a word's end)."""
    before: Token | None = None
    for tok in tokens(source):
        start, end = tok.start_pos or 0, tok.end_pos or 0
        if start <= offset < end:
            return tok
        if end == offset:
            before = tok
        if start > offset:
            break
    return before


def _name_at(doc: Checked, positions: Positions,
             position: lsp.Position) -> tuple[str, list[Occurrence]] | Refusal:
    """The name under `position` and its occurrences, or why there is none to act on."""
    if doc.file is None:
        return Refusal("the file does not parse: fix its syntax error first")
    offset = positions.offset(position)
    tok = _token_at(doc.source, offset)
    if tok is None:
        return Refusal("there is no name here")
    if tok.type != "NAME":
        return Refusal(_what(str(tok), tok.type))
    found = occurrences(doc).get(str(tok), [])
    ref = next((d for d in doc.file.decls if isinstance(d, ast.SchemaRef)), None)
    if ref is not None and ref.span.start <= (tok.start_pos or 0) < ref.span.end:
        return Refusal(f"`{tok}` names the schema file `{tok}.schema.toml`: rename the file, "
                       "then this line")
    if not any(o.span.start == tok.start_pos for o in found):
        return Refusal(f"`{tok}` is not a name here" if str(tok) not in ("float", "bool")
                       else f"`{tok}` is a signal type")
    return str(tok), found


def _what(word: str, kind: str) -> str:
    if word in UNITS or kind == "UNIT":
        return f"`{word}` is a unit and cannot be renamed"
    if word in FUNCTIONS:
        return f"`{word}` is a built-in function and cannot be renamed"
    if word in RESERVED:
        return f"`{word}` is a keyword and cannot be renamed"
    if kind in ("NUMBER", "SECONDS"):
        return f"`{word}` is a number, not a name"
    return f"`{word}` is an operator or a symbol, not a name"


def _schema_signal(doc: Checked, name: str) -> Schema | None:
    """The named schema when `name` is one of its signals (a schema file's, not the file's
    own `signal` lines)."""
    schema = doc.schema
    return schema if schema is not None and schema.path and name in schema else None


def prepare_rename(doc: Checked, positions: Positions,
                   position: lsp.Position) -> lsp.Range | Refusal:
    """The range of the name that would be renamed, or why it cannot be."""
    found = _name_at(doc, positions, position)
    if isinstance(found, Refusal):
        return found
    name, spots = found
    schema = _schema_signal(doc, name)
    if schema is not None:
        return _schema_refusal(name, schema)
    offset = positions.offset(position)
    here = next((o for o in spots if o.span.start <= offset <= o.span.end), spots[0])
    return positions.range(here.span)


def _schema_refusal(name: str, schema: Schema) -> Refusal:
    return Refusal(f"`{name}` is a signal of schema `{schema.name}` ({Path(schema.path).name}): "
                   "its name is the schema's and every trace's column; rename it in the "
                   "schema file (and the traces), then here")


def rename(doc: Checked, positions: Positions, uri: str, position: lsp.Position,
           new_name: str, style: EditStyle) -> lsp.WorkspaceEdit | Refusal:
    """Every occurrence of the name at `position` written `new_name`, or why not."""
    found = _name_at(doc, positions, position)
    if isinstance(found, Refusal):
        return found
    name, spots = found
    schema = _schema_signal(doc, name)
    if schema is not None:
        return _schema_refusal(name, schema)
    problem = _bad_name(doc, new_name, name)
    if problem is not None:
        return Refusal(problem)
    return style.edit(uri, [lsp.TextEdit(positions.range(o.span), new_name) for o in spots])


def _bad_name(doc: Checked, new: str, old: str) -> str | None:
    if not _IDENTIFIER.match(new):
        return (f"`{new}` is not a name: names start with a letter or `_` and continue with "
                "letters, digits and `_`")
    if new in FUNCTIONS or new in UNITS:
        return f"`{new}` is a built-in {'function' if new in FUNCTIONS else 'unit'}"
    if new in RESERVED:
        return f"`{new}` is a reserved word"
    if new == old:
        return None
    if doc.schema is not None and new in doc.schema:
        return f"`{new}` is already a signal of schema `{doc.schema.name}`"
    if new in occurrences(doc):
        return f"`{new}` is already a name in this file"
    return None


def references(doc: Checked, positions: Positions, uri: str, position: lsp.Position,
               include_declaration: bool,
               schema_location: Callable[[Schema, str], lsp.Location | None],
               ) -> list[lsp.Location]:
    """Where the name at `position` is written in the file; a schema signal's line in the
    schema file first (as its declaration)."""
    found = _name_at(doc, positions, position)
    if isinstance(found, Refusal):
        return []
    name, spots = found
    out: list[lsp.Location] = []
    schema = _schema_signal(doc, name)
    if schema is not None and include_declaration:
        there = schema_location(schema, name)
        if there is not None:
            out.append(there)
    out += [lsp.Location(uri, positions.range(o.span)) for o in spots
            if include_declaration or not o.declares]
    return out


def highlights(doc: Checked, positions: Positions,
               position: lsp.Position) -> list[lsp.DocumentHighlight]:
    """The occurrences of the name at `position`: declarations as writes, uses as reads."""
    found = _name_at(doc, positions, position)
    if isinstance(found, Refusal):
        return []
    return [lsp.DocumentHighlight(positions.range(o.span), lsp.DocumentHighlightKind.Write
                                  if o.declares else lsp.DocumentHighlightKind.Read)
            for o in found[1]]


# --------------------------------------------------------------------------------------------
# Workspace symbols
# --------------------------------------------------------------------------------------------

_SYMBOL_KINDS: dict[type, lsp.SymbolKind] = {
    ast.SpecDecl: lsp.SymbolKind.Function, ast.LetDecl: lsp.SymbolKind.Variable,
    ast.ConstDecl: lsp.SymbolKind.Constant, ast.SignalDecl: lsp.SymbolKind.Field,
    ast.ParamDecl: lsp.SymbolKind.TypeParameter,
}
MAX_WORKSPACE_SYMBOLS = 1000
"""The most symbols one `workspace/symbol` answer holds."""


def workspace_symbols(documents: Iterable[tuple[str, Checked, Positions]],
                      query: str) -> list[lsp.WorkspaceSymbol]:
    """The declarations of `documents` (uri, document, positions) whose names hold the
    query's characters in order, case-insensitively (as clients filter)."""
    wanted = re.compile(".*?".join(re.escape(c) for c in query.lower()))
    out: list[lsp.WorkspaceSymbol] = []
    for uri, doc, positions in documents:
        for decl in doc.file.decls if doc.file is not None else ():
            if isinstance(decl, ast.SchemaRef) or not wanted.search(decl.name.lower()):
                continue
            out.append(lsp.WorkspaceSymbol(
                location=lsp.Location(uri, positions.range(decl.name_span)),
                name=decl.name, kind=_SYMBOL_KINDS[type(decl)],
                container_name=Path(doc.path).name))
            if len(out) >= MAX_WORKSPACE_SYMBOLS:
                return out
    return out


@dataclass(frozen=True, slots=True)
class Parsed:
    """A `.stl` file on disk, parsed but not checked (enough for its symbols)."""

    text: str
    path: str
    source: str
    file: ast.SpecFile | None
    bom: bool = False
    diagnostics: tuple[Diagnostic, ...] = ()
    schema: Schema | None = None


def parse_file(path: Path) -> Parsed:
    """`path` parsed (no declarations when it cannot be read, decoded or parsed)."""
    try:
        data = path.read_bytes()
        source = decode(data, str(path))
        return Parsed(source, str(path), source, parse(source, str(path)),
                      data.startswith(b"\xef\xbb\xbf"))
    except (OSError, StlError):
        return Parsed("", str(path), "", None)


def spec_files(folders: Iterable[str], skip: Iterable[str], limit: int = 200,
               max_folders: int = 2000) -> Iterator[tuple[str, Path]]:
    """The `.stl` files under `folders` as (uri, path), except the uris in `skip`: at most
    `limit` files from at most `max_folders` folders (hidden ones, `node_modules` and
    `__pycache__` left out), so a workspace that is a home folder answers quickly."""
    skipped, found, walked = set(skip), 0, 0
    for folder in folders:
        for where, subfolders, names in os.walk(folder):
            walked += 1
            if walked > max_folders:
                return
            subfolders[:] = sorted(d for d in subfolders if not d.startswith(".")
                                   and d not in ("node_modules", "__pycache__"))
            for name in sorted(n for n in names if n.endswith(".stl")):
                path = Path(where, name)
                uri = from_fs_path(str(path)) or str(path)
                if uri in skipped or not path.is_file():
                    continue
                yield uri, path
                found += 1
                if found >= limit:
                    return
