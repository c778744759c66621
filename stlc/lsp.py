"""The language server of `.stl` files (`stlc lsp`): pygls over stdio, for editors.

What goes in: Language Server Protocol messages on standard input (an editor's client), the
text of the `.stl` documents it opens, and the schema files they name (read from disk:
`schema NAME` finds `NAME.schema.toml` beside the file, then among the shipped schemas,
exactly as `stlc check` does).
What comes out: LSP messages on standard output:

- diagnostics on open, change (after a short pause in typing) and save: the codes, messages
  and spans `stlc check` reports for the same text, found by the same passes (`decode`,
  `parse`, `check`, as `stlc.loader.load_bytes` runs them); a problem in the schema file is
  shown on the `schema NAME` line, pointing into the schema file. Open documents are checked
  again when a `.schema.toml` changes (`workspace/didChangeWatchedFiles`, which the server
  registers for when the client allows, or a schema document saved in the editor);
- hover: a signal's type, unit, bounds and description from its schema, a const's value, the
  text of a let's (or spec's) definition, the schema's description and signals;
- go to definition: a let, const or spec to its declaration, a signal to its line in the
  schema file (or to its `signal` line), the schema's name to its file;
- completion: signals, consts, lets, keywords, functions and units (schema names after
  `schema`, signal types after `signal x:`);
- formatting: `stlc fmt`'s output as one edit of the whole document (no edit when the file
  does not parse);
- document symbols: the specs, lets, consts, signals and the schema line.
- semantic tokens (full and delta), hover on keywords, operators, functions and units,
  inlay hints, signature help and folding ranges: `stlc.lsp_tokens` and `stlc.lsp_hints`,
  registered here;
- diagnostics pulled (`textDocument/diagnostic`) by a client that declares it pulls them;
  such a client is sent none unasked (a client given both shows each twice).

Positions: stlc's spans have 1-based lines and columns counting characters (code points) in
the text with its line endings normalised (`stlc.source`); LSP positions are 0-based with
columns in the code units the client negotiated (UTF-16 unless it offers UTF-8 or UTF-32).
Both count lines at `\\n`, `\\r\\n` and a lone `\\r` only, so only columns need converting
(`_Lines`). A byte order mark, which `stlc check` drops, shifts the first line by one.

Nothing here can stop the server. Its wire is `stlc.lsp_transport`: bounded framing that
resynchronises after any framing error, and an answer to every request (invalid params
-32602, an unknown method -32601, an exception in a handler -32603 with its message, its
traceback in the client's log). Workspace files (schemas) are read only when they are regular
files, and no further than `MAX_SCHEMA_BYTES`, so a FIFO or a link to a device cannot hang or
flood the server.
"""

from __future__ import annotations

import asyncio
import functools
import math
import os
import re
import stat
import sys
import traceback
from collections.abc import Awaitable, Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ParamSpec, TypeVar

from lsprotocol import types as lsp
from pygls.exceptions import JsonRpcException
from pygls.lsp.server import LanguageServer
from pygls.protocol.language_server import lsp_method
from pygls.uris import from_fs_path, to_fs_path

from stlc import __version__, ast, ir
from stlc.checker import check
from stlc.diagnostics import Diagnostic, Source, StlError
from stlc.fmt import format_number, format_source
from stlc.lsp_edits import (
    SOURCE_FORMAT,
    Checked,
    EditStyle,
    Positions,
    Refusal,
    code_actions,
    code_description,
    highlights,
    parse_file,
    prepare_rename,
    references,
    rename,
    spec_files,
    workspace_symbols,
)
from stlc.lsp_hints import folding_ranges, inlay_hints, signature_help
from stlc.lsp_positions import unit_counter as _unit_counter
from stlc.lsp_tokens import LEGEND, TokenHistory, semantic_tokens, word_hover
from stlc.lsp_transport import StlProtocol, run_stdio
from stlc.operators import CONSTANTS, DECLARATIONS, OPERATORS, WORD_DOCS
from stlc.operators import FUNCTIONS as FUNCTION_WORDS
from stlc.operators import UNITS as UNIT_WORDS
from stlc.parser import parse
from stlc.program import Program
from stlc.reparse import Reparser
from stlc.schema import MAX_SCHEMA_BYTES, Schema, Signal, available_schemas, find_schema
from stlc.source import decode, dense_pragma

__all__ = ["Analysis", "analyse", "build_server", "serve"]

SCHEMA_SUFFIX = ".schema.toml"
TYPING_PAUSE_S = 0.05
"""How long after the last change a document is checked while changes keep coming (a change
in between restarts it): a burst of changes (typing, a paste, several cursors) is checked
once. A change after a quiet spell is checked at once, and a request that needs the new text
(hover, completion, ...) never waits for the pause."""
MAX_HOVER_CHARS = 2000
"""Longest definition text shown in a hover; longer ones are cut."""

_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_SCHEMA_LINE = re.compile(r"(?m)^[ \t]*schema[ \t]+([A-Za-z_][A-Za-z0-9_]*)")

KEYWORDS: tuple[tuple[str, str], ...] = (
    *((word, WORD_DOCS[word]) for word in DECLARATIONS),
    *((op.keyword, op.hover) for op in OPERATORS),
    *((word, WORD_DOCS[word]) for word in CONSTANTS),
)
"""The keywords completion offers, with their text (`stlc.operators` holds every word's)."""
FUNCTIONS: tuple[tuple[str, str], ...] = tuple((f, WORD_DOCS[f]) for f in FUNCTION_WORDS)
UNITS: tuple[tuple[str, str], ...] = tuple((u, WORD_DOCS[u]) for u in UNIT_WORDS)


# --------------------------------------------------------------------------------------------
# What the server knows about one document
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Analysis:
    """One version of a `.stl` document, checked as `stlc check` checks it."""

    text: str
    """The document's text as the editor holds it."""
    path: str
    """The name diagnostics carry (the file's path, as `stlc check PATH` would report it)."""
    source: str = ""
    """The text stlc's spans index (decoded, line endings normalised); "" when undecodable."""
    bom: bool = False
    """The editor's text starts with a byte order mark, which stlc does not count."""
    file: ast.SpecFile | None = None
    """The parse tree; None when the text does not parse."""
    program: Program | None = None
    """The checked program; None when the file has errors."""
    diagnostics: tuple[Diagnostic, ...] = ()
    schema: Schema | None = None
    """The schema the file names, when it can be loaded (even if the file has errors)."""
    schema_ref: ast.SchemaRef | None = None


def analyse(text: str, path: str, search: Sequence[Path],
            reparser: Reparser | None = None) -> Analysis:
    """Check `text` (the document at `path`) as `stlc check` would: `schema NAME` is looked
    up in `search`, then the shipped schemas. Never raises `StlError`. With the document's
    `reparser`, only the declarations changed since its last parse are parsed again (the
    same tree, spans and errors as `parse` gives)."""
    data = text.encode("utf-8", "surrogatepass")
    bom = text.startswith("\ufeff")
    try:
        source_text = decode(data, path)
    except StlError as exc:
        return Analysis(text, path, bom=bom, diagnostics=exc.diagnostics)
    file: ast.SpecFile | None = None
    program: Program | None = None
    diagnostics: tuple[Diagnostic, ...] = ()
    # The passes of `stlc.loader.load_bytes`, run one by one to keep the tree for hover.
    try:
        file = reparser.parse(source_text, path) if reparser else parse(source_text, path)
        program = check(file, None, source=Source(path, source_text), search=search,
                        dense=dense_pragma(source_text))
    except StlError as exc:
        diagnostics = exc.diagnostics
    ref = _schema_ref(file, source_text)
    return Analysis(text, path, source_text, bom, file, program, diagnostics,
                    _load_schema(ref, search, program), ref)


def _schema_ref(file: ast.SpecFile | None, source: str) -> ast.SchemaRef | None:
    if file is not None:
        return next((d for d in file.decls if isinstance(d, ast.SchemaRef)), None)
    m = _SCHEMA_LINE.search(source)  # a file that does not parse: its first `schema` line
    return ast.SchemaRef(m[1]) if m else None


def _load_schema(ref: ast.SchemaRef | None, search: Sequence[Path],
                 program: Program | None) -> Schema | None:
    if program is not None and program.schema.path:
        return program.schema
    if ref is None:
        return None
    try:
        found = find_schema(ref.name, search)
        return Schema.load(found) if found is not None else None
    except (StlError, OSError):
        return None


@dataclass(frozen=True, slots=True)
class _Lines:
    """Converts between stlc's positions (1-based, characters) and the client's."""

    lines: tuple[str, ...]
    units: Callable[[str], int]
    bom: bool = False

    @classmethod
    def of(cls, text: str, encoding: str | None, bom: bool = False) -> _Lines:
        return cls(tuple(text.split("\n")), _unit_counter(encoding), bom)

    def position(self, line: int, column: int) -> lsp.Position:
        if line <= 0:
            return lsp.Position(0, 0)
        if line > len(self.lines):
            return lsp.Position(len(self.lines) - 1, self.units(self.lines[-1]))
        character = self.units(self.lines[line - 1][: max(0, column - 1)])
        if self.bom and line == 1:
            character += self.units("\ufeff")
        return lsp.Position(line - 1, character)

    def range(self, span: ast.Span) -> lsp.Range:
        if span.line <= 0:
            return lsp.Range(lsp.Position(0, 0), lsp.Position(0, 0))
        return lsp.Range(self.position(span.line, span.column),
                         self.position(span.end_line, span.end_column))

    def offset(self, position: lsp.Position) -> int:
        """The character offset into the text of a client position (clamped into it)."""
        row = min(max(position.line, 0), len(self.lines) - 1)
        text = self.lines[row]
        wanted = position.character - (self.units("\ufeff") if self.bom and row == 0 else 0)
        column, used = 0, 0
        while column < len(text) and used + self.units(text[column]) <= wanted:
            used += self.units(text[column])
            column += 1
        return sum(len(line) + 1 for line in self.lines[:row]) + column

    def end(self) -> lsp.Position:
        last = len(self.lines) - 1
        extra = self.units("\ufeff") if self.bom and last == 0 else 0
        return lsp.Position(last, self.units(self.lines[last]) + extra)


def _editor_lines(text: str) -> list[str]:
    """The lines of an editor's text, split where LSP counts line ends."""
    return re.split(r"\r\n|\r|\n", text)


# --------------------------------------------------------------------------------------------
# Diagnostics
# --------------------------------------------------------------------------------------------

_SEVERITY = {"error": lsp.DiagnosticSeverity.Error, "warning": lsp.DiagnosticSeverity.Warning}


def to_lsp_diagnostics(analysis: Analysis, uri: str, encoding: str | None) -> list[lsp.Diagnostic]:
    """The document's diagnostics for the client; the schema file's on its `schema` line."""
    lines = _Lines.of(analysis.source, encoding, analysis.bom)
    out: list[lsp.Diagnostic] = []
    for d in analysis.diagnostics:
        message = d.message
        for note in d.notes:
            message += f"\nnote: {note}"
        if d.help:
            message += f"\nhelp: {d.help}"
        related: list[lsp.DiagnosticRelatedInformation] = []
        if d.path == analysis.path or not d.path:
            where = lines.range(d.span)
            if d.label:
                related.append(lsp.DiagnosticRelatedInformation(
                    lsp.Location(uri, where), d.label))
        else:  # the schema file's problem: shown where the file names it
            ref = analysis.schema_ref
            where = lines.range(ref.span) if ref is not None else lines.range(ast.NO_SPAN)
            related.append(lsp.DiagnosticRelatedInformation(
                lsp.Location(from_fs_path(d.path) or d.path, _file_range(d.path, d.span,
                                                                          encoding)),
                d.label or f"in {Path(d.path).name}"))
        out.append(lsp.Diagnostic(
            range=where, message=message, severity=_SEVERITY.get(d.severity),
            code=d.code, code_description=code_description(d.code), source="stlc",
            related_information=related or None))
    return out


def _file_range(path: str, span: ast.Span, encoding: str | None) -> lsp.Range:
    return _Lines.of("\n".join(_editor_lines(_read_text(path))), encoding).range(span)


def schema_diagnostics(path: str, encoding: str | None) -> list[lsp.Diagnostic]:
    """What is wrong with a schema file on disk, for its own document (a FIFO or a device is
    refused unopened, as E0402)."""
    special = _not_regular(path)
    if special is not None:
        return [lsp.Diagnostic(
            range=lsp.Range(lsp.Position(0, 0), lsp.Position(0, 0)),
            message=f"cannot read schema: it is {special}, not a regular file",
            severity=lsp.DiagnosticSeverity.Error, code="E0402", source="stlc")]
    try:
        Schema.load(path)
    except StlError as exc:
        return [lsp.Diagnostic(
            range=_file_range(path, d.span, encoding),
            message=d.message + (f"\nhelp: {d.help}" if d.help else ""),
            severity=_SEVERITY.get(d.severity), code=d.code,
            code_description=code_description(d.code), source="stlc")
            for d in exc.diagnostics]
    return []


# --------------------------------------------------------------------------------------------
# Names: what the word under the cursor means
# --------------------------------------------------------------------------------------------


def _word_at(source: str, offset: int) -> tuple[str, int] | None:
    """The identifier at `offset` (or just before it) and where it starts; None inside a
    comment or away from any name."""
    line_start = source.rfind("\n", 0, offset) + 1
    line_end = source.find("\n", offset)
    line = source[line_start: len(source) if line_end < 0 else line_end]
    column = offset - line_start
    hash_at = line.find("#")
    if 0 <= hash_at < column:
        return None
    for m in _WORD.finditer(line):
        if m.start() <= column <= m.end():
            return m[0], line_start + m.start()
    return None


def _declarations(file: ast.SpecFile | None) -> dict[str, ast.Decl]:
    """Each declared name's first declaration (what the checker binds it to)."""
    found: dict[str, ast.Decl] = {}
    for decl in file.decls if file is not None else ():
        if not isinstance(decl, ast.SchemaRef):
            found.setdefault(decl.name, decl)
    return found


def const_value(name: str, decls: dict[str, ast.Decl]) -> float | None:
    """A const's value in base units (radians for angles), folded as the checker folds it;
    None when it is not a number (the checker reports why)."""
    memo: dict[str, float | None] = {}

    def value_of(node: ast.Node, depth: int) -> float | None:
        if depth > 200:
            return None
        match node:
            case ast.Num():
                return node.si
            case ast.Name(id=other):
                decl = decls.get(other)
                if not isinstance(decl, ast.ConstDecl):
                    return None
                if other not in memo:
                    memo[other] = None  # a cycle reads None
                    memo[other] = value_of(decl.value, depth + 1)
                return memo[other]
            case ast.Neg(operand=o):
                v = value_of(o, depth + 1)
                return None if v is None else ir.fold("neg", v)
            case ast.BinOp(op=op, left=a, right=b):
                x, y = value_of(a, depth + 1), value_of(b, depth + 1)
                kind = {"+": "add", "-": "sub", "*": "mul", "/": "div"}[op]
                return None if x is None or y is None else ir.fold(kind, x, y)  # type: ignore[arg-type]
            case ast.Call(func=func, args=args) if args:
                values = [value_of(a, depth + 1) for a in args]
                if any(v is None for v in values):
                    return None
                result = values[0]
                assert result is not None
                if func == "abs":
                    return ir.fold("abs", result) if len(values) == 1 else None
                for v in values[1:]:
                    assert v is not None
                    result = ir.fold(func, result, v)
                return result
        return None

    decl = decls.get(name)
    return value_of(decl.value, 0) if isinstance(decl, ast.ConstDecl) else None


def _signal(analysis: Analysis, name: str) -> tuple[Signal, Schema | None] | None:
    if analysis.schema is not None and name in analysis.schema:
        return analysis.schema[name], analysis.schema
    decl = _declarations(analysis.file).get(name)
    if isinstance(decl, ast.SignalDecl):
        return Signal(decl.name, decl.type), None
    return None


def _decl_text(analysis: Analysis, decl: ast.Decl) -> str:
    text = analysis.source[decl.span.start: decl.span.end]
    return text if len(text) <= MAX_HOVER_CHARS else text[:MAX_HOVER_CHARS] + " ..."


def _number(value: float) -> str:
    if math.isfinite(value) and value.is_integer() and abs(value) < 1e16:
        return str(int(value))
    return f"{value:.6g}"


def hover_text(analysis: Analysis, name: str) -> str | None:
    """Markdown saying what `name` is in the document, or None."""
    decl = _declarations(analysis.file).get(name)
    if isinstance(decl, ast.ParamDecl):
        return (f"```stl\n{_decl_text(analysis, decl)}\n```\n\nparameter `{name}`: "
                "`stlc mine` finds its tightest value")
    if isinstance(decl, ast.ConstDecl | ast.LetDecl | ast.SpecDecl):
        text = f"```stl\n{_decl_text(analysis, decl)}\n```"
        if isinstance(decl, ast.ConstDecl):
            value = const_value(name, _declarations(analysis.file))
            if value is not None:
                shown = format_number(value) if math.isfinite(value) else str(value)
                text += f"\n\nconst `{name}` = `{shown}`"
                if _uses_angle(decl.value):
                    text += " (radians)"
        return text
    found = _signal(analysis, name)
    if found is None:
        schema = analysis.schema
        if schema is None or analysis.schema_ref is None or name != analysis.schema_ref.name:
            return None
        parts = [f"```stl\nschema {schema.name}\n```"]
        if schema.description:
            parts.append(schema.description)
        facts = [f"{len(schema.signals)} signals: "
                 + ", ".join(f"`{n}`" for n in schema.names[:12])
                 + (", ..." if len(schema.names) > 12 else "")]
        if schema.env:
            facts.append(f"environment `{schema.env}`")
        if schema.dt is not None:
            facts.append(f"dt = {_number(schema.dt)} s")
        if schema.interpolation is not None:
            facts.append(f"timestamped, `{schema.interpolation}` interpolation")
        facts.append(f"`{schema.path}`")
        parts.append(" · ".join(facts))
        return "\n\n".join(parts)
    signal, schema = found
    parts = [f"```stl\nsignal {signal.name}: {signal.type}\n```"]
    if signal.description:
        parts.append(signal.description)
    facts = []
    if signal.unit:
        facts.append(f"unit: `{signal.unit}`")
    if signal.bounds is not None:
        facts.append(f"bounds: `[{_number(signal.bounds[0])}, {_number(signal.bounds[1])}]`")
    if signal.interpolation is not None:
        facts.append(f"`{signal.interpolation}` interpolation")
    if schema is not None:
        facts.append(f"schema `{schema.name}`" + (f", column {schema.index(name)}"))
        if signal.source:
            facts.append(f"reads `{signal.source}`")
    else:
        facts.append("declared in this file")
    parts.append(" · ".join(facts))
    return "\n\n".join(parts)


def _uses_angle(node: ast.Node) -> bool:
    if isinstance(node, ast.Num):
        return node.unit is not None
    return any(_uses_angle(c) for c in ast.children(node))


def signal_definition(schema_path: str, name: str) -> tuple[int, int, int] | None:
    """Where a signal is named in a schema file: (0-based line, start, end characters) of the
    name in its `name = "..."` line, preferring one inside a `[[signals]]` table."""
    text = _read_text(schema_path)
    pattern = re.compile(r"""\bname\s*=\s*(["'])(""" + re.escape(name) + r")\1")
    fallback: tuple[int, int, int] | None = None
    in_signals = False
    for i, line in enumerate(_editor_lines(text)):
        stripped = line.strip()
        if stripped.startswith("["):
            in_signals = re.match(r"\[\[\s*signals\s*\]\]", stripped) is not None
        m = pattern.search(line)
        if m:
            hit = (i, m.start(2), m.end(2))
            if in_signals:
                return hit
            fallback = fallback or hit
    return fallback


# --------------------------------------------------------------------------------------------
# The answers to requests, from an analysis (the server's handlers call these)
# --------------------------------------------------------------------------------------------


def _word_under(analysis: Analysis, position: lsp.Position,
                encoding: str | None) -> tuple[_Lines, tuple[str, int]] | None:
    """The document's lines and the identifier at `position` with its start, or None."""
    if not analysis.source:
        return None
    lines = _Lines.of(analysis.source, encoding, analysis.bom)
    word = _word_at(analysis.source, lines.offset(position))
    return None if word is None else (lines, word)


def hover_at(analysis: Analysis, last_parsed: Analysis | None, position: lsp.Position,
             encoding: str | None) -> lsp.Hover | None:
    """What the name at `position` is; names of `last_parsed` when the text does not parse."""
    found = _word_under(analysis, position, encoding)
    if found is None:
        return None
    lines, word = found
    # half-typed text does not parse: its names are those of the last text that did
    known = analysis if analysis.file is not None else (last_parsed or analysis)
    text = hover_text(known, word[0])
    if text is None:
        return None
    span = _offset_span(analysis.source, word[1], len(word[0]))
    return lsp.Hover(lsp.MarkupContent(lsp.MarkupKind.Markdown, text), lines.range(span))


def definition_at(analysis: Analysis, uri: str, position: lsp.Position,
                  encoding: str | None) -> lsp.Location | None:
    """Where the name at `position` is declared: in the document, or in the schema file."""
    found = _word_under(analysis, position, encoding)
    if found is None:
        return None
    lines, word = found
    name = word[0]
    schema = analysis.schema
    if schema is not None and name in schema and schema.path:
        target = from_fs_path(schema.path) or schema.path
        where = signal_definition(schema.path, name)
        if where is None:
            return lsp.Location(target, lsp.Range(lsp.Position(0, 0), lsp.Position(0, 0)))
        row, start, end = where
        toml = _Lines.of("\n".join(_editor_lines(_read_text(schema.path))), encoding)
        return lsp.Location(target, lsp.Range(toml.position(row + 1, start + 1),
                                              toml.position(row + 1, end + 1)))
    decl = _declarations(analysis.file).get(name)
    if decl is not None and not isinstance(decl, ast.SchemaRef):
        return lsp.Location(uri, lines.range(decl.name_span))
    ref = analysis.schema_ref
    if schema is not None and schema.path and ref is not None and name == ref.name:
        top = lsp.Position(0, 0)
        return lsp.Location(from_fs_path(schema.path) or schema.path, lsp.Range(top, top))
    return None


def completion_at(analysis: Analysis, last_parsed: Analysis | None, position: lsp.Position,
                  encoding: str | None, search: Sequence[Path]) -> list[lsp.CompletionItem]:
    """What may be typed at `position`."""
    source = analysis.source or analysis.text
    lines = _Lines.of(source, encoding, analysis.bom and bool(analysis.source))
    offset = lines.offset(position)
    before = source[source.rfind("\n", 0, offset) + 1: offset]
    return completion_items(analysis, last_parsed, before, search)


def formatting_edits(analysis: Analysis, encoding: str | None) -> list[lsp.TextEdit] | None:
    """`stlc fmt`'s text as one edit of the whole document; None when it does not parse."""
    if analysis.file is None:
        return None
    try:
        formatted = format_source(analysis.source, analysis.path)
    except StlError:
        return None
    if formatted == analysis.text:
        return []
    end = _Lines.of("\n".join(_editor_lines(analysis.text)), encoding).end()
    return [lsp.TextEdit(lsp.Range(lsp.Position(0, 0), end), formatted)]


def _read_text(path: str) -> str:
    """A workspace file's text for positions in it: "" unless it is a regular file (checked
    before it is opened, and again once open without blocking, so a FIFO without a writer
    cannot hang the server), and no more than its first `MAX_SCHEMA_BYTES` (the most
    `Schema.load` reads)."""
    if _not_regular(path) is not None:
        return ""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return ""
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return ""
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(MAX_SCHEMA_BYTES)
    except OSError:
        return ""
    finally:
        os.close(fd)
    return data.decode("utf-8", errors="replace")


def _not_regular(path: str) -> str | None:
    """What `path` is when it exists and is not a regular file (links followed), else None."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return None
    if stat.S_ISREG(mode):
        return None
    return ("a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode) else
            "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else
            "a socket" if stat.S_ISSOCK(mode) else "not a regular file")


# --------------------------------------------------------------------------------------------
# The server
# --------------------------------------------------------------------------------------------

P = ParamSpec("P")
R = TypeVar("R")


class _Protocol(StlProtocol):
    """pygls's protocol (with `stlc.lsp_transport`'s checks), with the capabilities it builds
    put right."""

    @lsp_method(lsp.INITIALIZE)
    def lsp_initialize(self, params: lsp.InitializeParams) -> Any:
        result = yield from super().lsp_initialize(params)
        options = self.fm.feature_options.get(lsp.TEXT_DOCUMENT_SIGNATURE_HELP)
        if isinstance(options, lsp.SignatureHelpOptions):  # pygls 3.0 files it under
            result.capabilities.signature_help_provider = options  # typeHierarchyProvider
            result.capabilities.type_hierarchy_provider = None
        return result


class StlLanguageServer(LanguageServer):
    """The server and what it holds per open document."""

    def __init__(self) -> None:
        super().__init__("stlc", __version__,
                         text_document_sync_kind=lsp.TextDocumentSyncKind.Full,
                         protocol_cls=_Protocol)
        self.analyses: dict[str, Analysis] = {}
        self.last_parsed: dict[str, Analysis] = {}
        """Per document, the last analysis whose text parsed (names for completion)."""
        self.pending: dict[str, asyncio.Task[None]] = {}
        self.last_change: dict[str, float] = {}
        """Per document, when (event loop time) its last edit came."""
        self.pausing: set[str] = set()
        """The documents whose pending check still waits for the typing pause."""
        self.reparsers: dict[str, Reparser] = {}
        """Per open document, its last parse's declarations, reused by the next parse."""
        self.checker_thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="stlc-check")

    # positions and paths ---------------------------------------------------------------------
    @property
    def encoding(self) -> str | None:
        try:
            return self.server_capabilities.position_encoding
        except Exception:  # before initialize
            return None

    def search_for(self, uri: str) -> tuple[str, tuple[Path, ...]]:
        """The path diagnostics name for `uri`, and where its `schema NAME` is looked up."""
        path = to_fs_path(uri)
        if path:
            return path, (Path(path).parent,)
        root = self.workspace.root_path
        return uri, ((Path(root),) if root else (Path("."),))

    def is_open(self, uri: str) -> bool:
        return uri in self.workspace.text_documents

    def log(self, message: str, kind: lsp.MessageType = lsp.MessageType.Error) -> None:
        try:
            self.window_log_message(lsp.LogMessageParams(kind, message))
        except Exception:
            sys.stderr.write(message + "\n")

    def report_server_error(self, error: Exception, source: Any) -> None:
        """pygls's own errors (a document it does not hold, an unknown method) and every
        exception in a handler (answered -32603 when it was a request): to the log with the
        traceback, not a pop-up."""
        text = f"stlc: {type(error).__name__}: {error}"
        if isinstance(error, JsonRpcException):
            tb = error.data.get("traceback") if isinstance(error.data, dict) else None
            if error.code == -32603:
                text = f"stlc: internal error: {error.message}"
            if tb:
                text += "\nTraceback (most recent call last):\n" + "".join(tb)
        self.log(text)

    # analysis --------------------------------------------------------------------------------
    async def current(self, uri: str) -> Analysis | None:
        """The analysis of the open document's present text: the one a waiting check is
        about to make, or one made now in the checking thread (the server stays responsive
        while a large file is parsed)."""
        if not self.is_open(uri) or uri.endswith(SCHEMA_SUFFIX):
            return None
        text = self.workspace.get_text_document(uri).source
        if uri in self.pausing:  # a check waits for typing to pause: start it now
            self.schedule(uri, 0)
        pending = self.pending.get(uri)
        if pending is not None and not pending.done():
            await asyncio.wait([pending])  # returns when it is done or cancelled
        known = self.analyses.get(uri)
        if known is not None and known.text == text:
            return known
        path, search = self.search_for(uri)
        analysis = await asyncio.get_running_loop().run_in_executor(
            self.checker_thread, analyse, text, path, search, self.reparser(uri))
        return self.remember(uri, analysis)

    def reparser(self, uri: str) -> Reparser:
        return self.reparsers.setdefault(uri, Reparser())

    def remember(self, uri: str, analysis: Analysis) -> Analysis:
        self.analyses[uri] = analysis
        if analysis.file is not None:
            self.last_parsed[uri] = analysis
        return analysis

    def changed(self, uri: str) -> None:
        """An edit: checked at once when it comes after a pause in typing (nothing waiting
        and no edit for `TYPING_PAUSE_S`), else after the pause, with the edits to come."""
        now = asyncio.get_running_loop().time()
        last = self.last_change.get(uri)
        self.last_change[uri] = now
        quiet = (last is None or now - last >= TYPING_PAUSE_S) and uri not in self.pending
        self.schedule(uri, 0 if quiet else TYPING_PAUSE_S)

    def schedule(self, uri: str, delay: float) -> None:
        """Check `uri` after `delay` seconds, replacing a check already waiting."""
        old = self.pending.pop(uri, None)
        if old is not None:
            old.cancel()
        self.pending[uri] = asyncio.ensure_future(self.check_later(uri, delay))

    async def check_later(self, uri: str, delay: float) -> None:
        try:
            if delay:
                self.pausing.add(uri)
                await asyncio.sleep(delay)
            self.pausing.discard(uri)
            if not self.is_open(uri):
                return
            doc = self.workspace.get_text_document(uri)
            text, version = doc.source, doc.version
            if uri.endswith(SCHEMA_SUFFIX):
                path = to_fs_path(uri)
                if path:
                    diagnostics = await asyncio.get_running_loop().run_in_executor(
                        self.checker_thread, schema_diagnostics, path, self.encoding)
                    self.publish(uri, diagnostics, version)
                return
            path, search = self.search_for(uri)
            analysis = await asyncio.get_running_loop().run_in_executor(
                self.checker_thread, analyse, text, path, search, self.reparser(uri))
            if not self.is_open(uri) or self.workspace.get_text_document(uri).source != text:
                return  # changed meanwhile: the newer check publishes
            self.remember(uri, analysis)
            self.publish(uri, to_lsp_diagnostics(analysis, uri, self.encoding), version)
        except asyncio.CancelledError:
            raise
        except Exception:
            self.log(f"stlc: internal error while checking {uri}:\n{traceback.format_exc()}")
        finally:
            if self.pending.get(uri) is asyncio.current_task():
                del self.pending[uri]
                self.pausing.discard(uri)

    @property
    def pulls_diagnostics(self) -> bool:
        """The client asks for diagnostics (`textDocument/diagnostic`), so none are pushed:
        a client given both shows each twice."""
        try:
            caps = self.client_capabilities.text_document
        except Exception:  # before initialize
            return False
        return caps is not None and caps.diagnostic is not None

    def publish(self, uri: str, diagnostics: list[lsp.Diagnostic], version: int | None) -> None:
        if not self.pulls_diagnostics:
            self.text_document_publish_diagnostics(
                lsp.PublishDiagnosticsParams(uri, diagnostics, version))

    def recheck_all(self) -> None:
        """Check every open `.stl` document again (a schema file changed); a client that
        pulls diagnostics is asked to pull them again."""
        for uri in list(self.workspace.text_documents):
            if not uri.endswith(SCHEMA_SUFFIX):
                self.analyses.pop(uri, None)
                self.schedule(uri, 0)
        caps = self.client_capabilities.workspace
        refresh = caps.diagnostics if caps is not None else None
        if self.pulls_diagnostics and refresh is not None and refresh.refresh_support:
            self.workspace_diagnostic_refresh(None)


def _guarded(handler: Callable[P, Awaitable[R]]) -> Callable[P, Awaitable[R | None]]:
    """A handler, as every handler here is registered. What it raises is the protocol's to
    handle (`stlc.lsp_transport`, pygls): a request is answered with a JSON-RPC internal
    error (-32603) carrying the exception's message, and `report_server_error` writes the
    traceback to the client's log; a notification's is logged the same way."""

    @functools.wraps(handler)
    async def guarded(*args: P.args, **kwargs: P.kwargs) -> R | None:
        return await handler(*args, **kwargs)
    return guarded


def _refusing(handler: Callable[P, Awaitable[R | Refusal]]) -> Callable[P, Awaitable[R | None]]:
    """The guarded handler, answering a `Refusal` as an error response with its message
    (RequestFailed), which clients show the user."""
    guarded = _guarded(handler)

    @functools.wraps(handler)
    async def refusing(*args: P.args, **kwargs: P.kwargs) -> R | None:
        result = await guarded(*args, **kwargs)
        if isinstance(result, Refusal):
            raise JsonRpcException(result.message, code=lsp.LSPErrorCodes.RequestFailed)
        return result
    return refusing


def build_server() -> StlLanguageServer:
    """The server with every feature registered."""
    server = StlLanguageServer()
    _register_document_sync(server)
    _register_language_features(server)
    _register_edit_features(server)
    return server


def _register_document_sync(server: StlLanguageServer) -> None:
    """What keeps the diagnostics current: the documents' and schemas' life cycle."""
    @server.feature(lsp.INITIALIZED)
    @_guarded
    async def initialized(ls: StlLanguageServer, params: lsp.InitializedParams) -> None:
        caps = ls.client_capabilities.workspace
        watched = caps.did_change_watched_files if caps is not None else None
        if watched is None or not watched.dynamic_registration:
            return
        try:
            await ls.client_register_capability_async(lsp.RegistrationParams([
                lsp.Registration(
                    id="stlc-schema-files", method=lsp.WORKSPACE_DID_CHANGE_WATCHED_FILES,
                    register_options=lsp.DidChangeWatchedFilesRegistrationOptions(
                        [lsp.FileSystemWatcher(glob_pattern=f"**/*{SCHEMA_SUFFIX}")]))]))
        except Exception as exc:  # the client refused: schema edits are seen on save only
            ls.log(f"stlc: cannot watch schema files ({exc}); open documents are checked "
                   "again when a schema is saved in the editor", lsp.MessageType.Warning)

    @server.feature(lsp.TEXT_DOCUMENT_DID_OPEN)
    @_guarded
    async def did_open(ls: StlLanguageServer, params: lsp.DidOpenTextDocumentParams) -> None:
        ls.schedule(params.text_document.uri, 0)

    @server.feature(lsp.TEXT_DOCUMENT_DID_CHANGE)
    @_guarded
    async def did_change(ls: StlLanguageServer,
                         params: lsp.DidChangeTextDocumentParams) -> None:
        if not params.text_document.uri.endswith(SCHEMA_SUFFIX):  # schemas are read on save
            ls.changed(params.text_document.uri)

    @server.feature(lsp.TEXT_DOCUMENT_DID_SAVE)
    @_guarded
    async def did_save(ls: StlLanguageServer, params: lsp.DidSaveTextDocumentParams) -> None:
        uri = params.text_document.uri
        ls.schedule(uri, 0)
        if uri.endswith(SCHEMA_SUFFIX):
            ls.recheck_all()

    @server.feature(lsp.TEXT_DOCUMENT_DID_CLOSE)
    @_guarded
    async def did_close(ls: StlLanguageServer, params: lsp.DidCloseTextDocumentParams) -> None:
        uri = params.text_document.uri
        task = ls.pending.pop(uri, None)
        if task is not None:
            task.cancel()
        ls.analyses.pop(uri, None)
        ls.last_parsed.pop(uri, None)
        ls.reparsers.pop(uri, None)
        ls.last_change.pop(uri, None)
        ls.pausing.discard(uri)
        ls.publish(uri, [], None)

    @server.feature(lsp.WORKSPACE_DID_CHANGE_WATCHED_FILES)
    @_guarded
    async def watched_files(ls: StlLanguageServer,
                            params: lsp.DidChangeWatchedFilesParams) -> None:
        if any(change.uri.endswith(SCHEMA_SUFFIX) for change in params.changes):
            ls.recheck_all()


def _register_language_features(server: StlLanguageServer) -> None:
    """What the editor asks for: hover, definition, completion, formatting, symbols."""
    @server.feature(lsp.TEXT_DOCUMENT_HOVER)
    @_guarded
    async def hover(ls: StlLanguageServer, params: lsp.HoverParams) -> lsp.Hover | None:
        uri = params.text_document.uri
        analysis = await ls.current(uri)
        if analysis is None:
            return None
        found = hover_at(analysis, ls.last_parsed.get(uri), params.position, ls.encoding)
        return found or word_hover(analysis, params.position, ls.encoding)

    @server.feature(lsp.TEXT_DOCUMENT_DEFINITION)
    @_guarded
    async def definition(ls: StlLanguageServer,
                         params: lsp.DefinitionParams) -> lsp.Location | None:
        uri = params.text_document.uri
        analysis = await ls.current(uri)
        if analysis is None:
            return None
        return definition_at(analysis, uri, params.position, ls.encoding)

    @server.feature(lsp.TEXT_DOCUMENT_COMPLETION)
    @_guarded
    async def completion(ls: StlLanguageServer,
                         params: lsp.CompletionParams) -> lsp.CompletionList | None:
        uri = params.text_document.uri
        analysis = await ls.current(uri)
        if analysis is None:
            return None
        _, search = ls.search_for(uri)
        return lsp.CompletionList(False, completion_at(
            analysis, ls.last_parsed.get(uri), params.position, ls.encoding, search))

    @server.feature(lsp.TEXT_DOCUMENT_FORMATTING)
    @_guarded
    async def formatting(ls: StlLanguageServer,
                         params: lsp.DocumentFormattingParams) -> list[lsp.TextEdit] | None:
        analysis = await ls.current(params.text_document.uri)
        return None if analysis is None else formatting_edits(analysis, ls.encoding)

    @server.feature(lsp.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    @_guarded
    async def symbols(ls: StlLanguageServer,
                      params: lsp.DocumentSymbolParams) -> list[lsp.DocumentSymbol] | None:
        analysis = await ls.current(params.text_document.uri)
        if analysis is None or analysis.file is None:
            return None
        return document_symbols(analysis, _Lines.of(analysis.source, ls.encoding, analysis.bom))

    _register_editor_aids(server)


def _register_editor_aids(server: StlLanguageServer) -> None:
    """Colour, hints and folding (`stlc.lsp_tokens`, `stlc.lsp_hints`), and diagnostics
    for clients that ask for them. What lexes the whole document runs in the checking
    thread, as checks do, so the server stays responsive while a large file is lexed."""
    history = TokenHistory()

    async def in_thread(ls: StlLanguageServer, work: Callable[..., R], *args: Any) -> R:
        return await asyncio.get_running_loop().run_in_executor(ls.checker_thread, work, *args)

    @server.feature(lsp.TEXT_DOCUMENT_SEMANTIC_TOKENS_FULL, LEGEND)
    @_guarded
    async def tokens(ls: StlLanguageServer,
                     params: lsp.SemanticTokensParams) -> lsp.SemanticTokens | None:
        uri = params.text_document.uri
        analysis = await ls.current(uri)
        data = [] if analysis is None else await in_thread(ls, semantic_tokens, analysis,
                                                           ls.encoding)
        return history.full(uri, data)

    @server.feature(lsp.TEXT_DOCUMENT_SEMANTIC_TOKENS_FULL_DELTA, LEGEND)
    @_guarded
    async def tokens_delta(ls: StlLanguageServer, params: lsp.SemanticTokensDeltaParams,
                           ) -> lsp.SemanticTokens | lsp.SemanticTokensDelta | None:
        uri = params.text_document.uri
        analysis = await ls.current(uri)
        data = [] if analysis is None else await in_thread(ls, semantic_tokens, analysis,
                                                           ls.encoding)
        return history.delta(uri, params.previous_result_id, data)

    @server.feature(lsp.TEXT_DOCUMENT_INLAY_HINT)
    @_guarded
    async def hints(ls: StlLanguageServer,
                    params: lsp.InlayHintParams) -> list[lsp.InlayHint] | None:
        analysis = await ls.current(params.text_document.uri)
        return None if analysis is None else await in_thread(ls, inlay_hints, analysis,
                                                             params.range, ls.encoding)

    @server.feature(lsp.TEXT_DOCUMENT_SIGNATURE_HELP,
                    lsp.SignatureHelpOptions(trigger_characters=["(", ","],
                                             retrigger_characters=[")"]))
    @_guarded
    async def signatures(ls: StlLanguageServer,
                         params: lsp.SignatureHelpParams) -> lsp.SignatureHelp | None:
        analysis = await ls.current(params.text_document.uri)
        return None if analysis is None else signature_help(
            analysis, params.position, ls.encoding)

    @server.feature(lsp.TEXT_DOCUMENT_FOLDING_RANGE)
    @_guarded
    async def folding(ls: StlLanguageServer,
                      params: lsp.FoldingRangeParams) -> list[lsp.FoldingRange] | None:
        analysis = await ls.current(params.text_document.uri)
        return None if analysis is None else await in_thread(ls, folding_ranges, analysis)

    @server.feature(lsp.TEXT_DOCUMENT_DIAGNOSTIC, lsp.DiagnosticOptions(
        identifier="stlc", inter_file_dependencies=True, workspace_diagnostics=False))
    @_guarded
    async def pull_diagnostics(ls: StlLanguageServer, params: lsp.DocumentDiagnosticParams,
                               ) -> lsp.RelatedFullDocumentDiagnosticReport | None:
        uri = params.text_document.uri
        path = to_fs_path(uri)
        if uri.endswith(SCHEMA_SUFFIX) and path:
            items = await in_thread(ls, schema_diagnostics, path, ls.encoding)
            return lsp.RelatedFullDocumentDiagnosticReport(items)
        analysis = await ls.current(uri)
        return lsp.RelatedFullDocumentDiagnosticReport(
            [] if analysis is None else to_lsp_diagnostics(analysis, uri, ls.encoding))


def _edit_style(ls: StlLanguageServer, uri: str) -> EditStyle:
    """`documentChanges` with the document's version when the client takes them."""
    workspace = ls.client_capabilities.workspace
    edit = workspace.workspace_edit if workspace is not None else None
    version = ls.workspace.get_text_document(uri).version if ls.is_open(uri) else None
    return EditStyle(bool(edit is not None and edit.document_changes), version)


def _schema_location(schema: Schema, name: str, encoding: str | None) -> lsp.Location | None:
    """A schema signal's `name = "..."` in its schema file."""
    where = signal_definition(schema.path, name)
    if where is None:
        return None
    row, start, end = where
    toml = _Lines.of("\n".join(_editor_lines(_read_text(schema.path))), encoding)
    return lsp.Location(from_fs_path(schema.path) or schema.path, lsp.Range(
        toml.position(row + 1, start + 1), toml.position(row + 1, end + 1)))


def _register_edit_features(server: StlLanguageServer) -> None:
    """Quick fixes and the format action, rename, references, highlights, workspace symbols
    (`stlc.lsp_edits`)."""
    @server.feature(lsp.TEXT_DOCUMENT_CODE_ACTION, lsp.CodeActionOptions(
        code_action_kinds=[lsp.CodeActionKind.QuickFix, SOURCE_FORMAT]))
    @_guarded
    async def code_action(ls: StlLanguageServer,
                          params: lsp.CodeActionParams) -> list[lsp.CodeAction] | None:
        uri = params.text_document.uri
        analysis = await ls.current(uri)
        if analysis is None:
            return None
        return code_actions(analysis, _Lines.of(analysis.source, ls.encoding, analysis.bom),
                            uri, params.range, params.context, _edit_style(ls, uri),
                            lambda: formatting_edits(analysis, ls.encoding))

    @server.feature(lsp.TEXT_DOCUMENT_PREPARE_RENAME)
    @_refusing
    async def prepare_rename_(ls: StlLanguageServer,
                              params: lsp.PrepareRenameParams) -> lsp.Range | Refusal | None:
        analysis = await ls.current(params.text_document.uri)
        if analysis is None:
            return None
        return prepare_rename(analysis, _Lines.of(analysis.source, ls.encoding, analysis.bom),
                              params.position)

    @server.feature(lsp.TEXT_DOCUMENT_RENAME)
    @_refusing
    async def rename_(ls: StlLanguageServer,
                      params: lsp.RenameParams) -> lsp.WorkspaceEdit | Refusal | None:
        uri = params.text_document.uri
        analysis = await ls.current(uri)
        if analysis is None:
            return None
        return rename(analysis, _Lines.of(analysis.source, ls.encoding, analysis.bom), uri,
                      params.position, params.new_name, _edit_style(ls, uri))

    @server.feature(lsp.TEXT_DOCUMENT_REFERENCES)
    @_guarded
    async def references_(ls: StlLanguageServer,
                          params: lsp.ReferenceParams) -> list[lsp.Location] | None:
        uri = params.text_document.uri
        analysis = await ls.current(uri)
        if analysis is None:
            return None
        return references(analysis, _Lines.of(analysis.source, ls.encoding, analysis.bom), uri,
                          params.position, params.context.include_declaration,
                          lambda schema, name: _schema_location(schema, name, ls.encoding))

    @server.feature(lsp.TEXT_DOCUMENT_DOCUMENT_HIGHLIGHT)
    @_guarded
    async def highlight(ls: StlLanguageServer, params: lsp.DocumentHighlightParams,
                        ) -> list[lsp.DocumentHighlight] | None:
        analysis = await ls.current(params.text_document.uri)
        if analysis is None:
            return None
        return highlights(analysis, _Lines.of(analysis.source, ls.encoding, analysis.bom),
                          params.position)

    @server.feature(lsp.WORKSPACE_SYMBOL)
    @_guarded
    async def symbols_everywhere(ls: StlLanguageServer, params: lsp.WorkspaceSymbolParams,
                                 ) -> list[lsp.WorkspaceSymbol] | None:
        def find() -> list[lsp.WorkspaceSymbol]:
            docs: list[tuple[str, Checked, Positions]] = [
                (uri, a, _Lines.of(a.source, ls.encoding, a.bom))
                for uri, a in list(ls.analyses.items())]
            roots = [to_fs_path(f.uri) for f in ls.workspace.folders.values()] or [
                ls.workspace.root_path]
            for uri, path in spec_files([r for r in roots if r], ls.analyses):
                parsed = parse_file(path)
                docs.append((uri, parsed, _Lines.of(parsed.source, ls.encoding, parsed.bom)))
            return workspace_symbols(docs, params.query)

        return await asyncio.get_running_loop().run_in_executor(ls.checker_thread, find)


def _offset_span(source: str, start: int, length: int) -> ast.Span:
    line = source.count("\n", 0, start) + 1
    column = start - (source.rfind("\n", 0, start) + 1) + 1
    return ast.Span(start, start + length, line, column, line, column + length)


_SYMBOL_KINDS: dict[type, lsp.SymbolKind] = {
    ast.SpecDecl: lsp.SymbolKind.Function, ast.LetDecl: lsp.SymbolKind.Variable,
    ast.ConstDecl: lsp.SymbolKind.Constant, ast.SignalDecl: lsp.SymbolKind.Field,
    ast.SchemaRef: lsp.SymbolKind.Module, ast.ParamDecl: lsp.SymbolKind.TypeParameter,
}
_SYMBOL_DETAIL: dict[type, str] = {
    ast.SpecDecl: "spec", ast.LetDecl: "let", ast.ConstDecl: "const",
    ast.SignalDecl: "signal", ast.SchemaRef: "schema", ast.ParamDecl: "param",
}


def document_symbols(analysis: Analysis, lines: _Lines) -> list[lsp.DocumentSymbol]:
    """One symbol per declaration, in source order."""
    out = []
    for decl in analysis.file.decls if analysis.file is not None else ():
        if isinstance(decl, ast.SchemaRef):
            name, selection = decl.name, decl.span
        else:
            name, selection = decl.name, decl.name_span
        out.append(lsp.DocumentSymbol(
            name=name, kind=_SYMBOL_KINDS[type(decl)], range=lines.range(decl.span),
            selection_range=lines.range(selection), detail=_SYMBOL_DETAIL[type(decl)]))
    return out


def completion_items(analysis: Analysis, last_parsed: Analysis | None, before: str,
                     search: Sequence[Path]) -> list[lsp.CompletionItem]:
    """What may be typed at a point whose line so far reads `before`."""
    if re.fullmatch(r"\s*schema\s+\w*", before):
        return [lsp.CompletionItem(n, kind=lsp.CompletionItemKind.Module, detail="schema")
                for n in available_schemas(search)]
    if re.search(r"\bsignal\s+\w+\s*:\s*\w*$", before):
        return [lsp.CompletionItem(t, kind=lsp.CompletionItemKind.TypeParameter,
                                   detail="signal type") for t in ("float", "bool")]
    items: dict[str, lsp.CompletionItem] = {}
    known = analysis if analysis.file is not None else (last_parsed or analysis)
    if analysis.schema is not None:
        for s in analysis.schema.signals:
            detail = s.type + (f" [{s.unit}]" if s.unit else "")
            items[s.name] = lsp.CompletionItem(
                s.name, kind=lsp.CompletionItemKind.Variable, detail=f"signal: {detail}",
                documentation=s.description or None)
    for name, decl in _declarations(known.file).items():
        if name in items:
            continue
        if isinstance(decl, ast.SignalDecl):
            items[name] = lsp.CompletionItem(name, kind=lsp.CompletionItemKind.Variable,
                                             detail=f"signal: {decl.type}")
        elif isinstance(decl, ast.ConstDecl):
            items[name] = lsp.CompletionItem(name, kind=lsp.CompletionItemKind.Constant,
                                             detail="const")
        elif isinstance(decl, ast.LetDecl):
            items[name] = lsp.CompletionItem(name, kind=lsp.CompletionItemKind.Function,
                                             detail="let")
        elif isinstance(decl, ast.ParamDecl):
            items[name] = lsp.CompletionItem(name, kind=lsp.CompletionItemKind.TypeParameter,
                                             detail="param")
    for word, doc in KEYWORDS:
        items.setdefault(word, lsp.CompletionItem(
            word, kind=lsp.CompletionItemKind.Keyword, detail="keyword", documentation=doc))
    for word, doc in FUNCTIONS:
        items.setdefault(word, lsp.CompletionItem(
            word, kind=lsp.CompletionItemKind.Function, detail="function", documentation=doc))
    for word, doc in UNITS:
        items.setdefault(word, lsp.CompletionItem(
            word, kind=lsp.CompletionItemKind.Unit, detail="unit", documentation=doc))
    return list(items.values())


def serve(stdin: Any = None, stdout: Any = None) -> None:
    """Run the server on standard input and output until the client says exit."""
    server = build_server()
    run_stdio(server, stdin or sys.stdin.buffer, stdout or sys.stdout.buffer)
