"""Parse a document again after an edit, reusing the declarations that did not change.

What goes in: the source text of one `.stl` document after each edit (decoded and with its
line endings normalised, as `stlc.source.decode` gives it), to one `Reparser` per document.
What comes out: exactly what `stlc.parser.parse` gives for the whole text, spans included:
the `ast.SpecFile`, or the same `StlError`. The language server (`stlc.lsp`) parses with it,
so an edit of a 64 KiB file costs the parse of the declaration edited, not of the file.

How: the text is cut into pieces at each line whose first word is a declaration keyword
(`stlc.operators.DECLARATIONS`: `schema`, `signal`, ..., reserved words that cannot be part
of an expression). Tokens never cross such a cut, so the file parses exactly when each piece parses
on its own (the grammar is `decl*`, and LALR parses a string one way only), and its tree is
the pieces' declarations in order. A piece is parsed once, padded with whitespace to where it
starts so its spans are the file's; when an edit above it moves it, its tree is copied with
its spans shifted. When a piece fails, the first that fails is parsed again together with
everything after it: up to there the file held whole declarations, so the parser fails where
and as it fails on the whole file (the same token, the same state), and the diagnostic is the
whole file's. Which grammar every piece uses (with or without parameter bounds) is decided
for the whole file, as `parse` decides it: a `param` token before any character that cannot
be lexed.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

from lark.exceptions import UnexpectedCharacters

from stlc import ast
from stlc.diagnostics import Source, StlError
from stlc.operators import DECLARATIONS
from stlc.parser import parse_source
from stlc.syntax import lark_parser

__all__ = ["Reparser"]

_DECL_START = re.compile(r"(?m)^[ \t\f]*(?:" + "|".join(DECLARATIONS) + r")(?![A-Za-z0-9_])")
"""Where a piece starts: a line whose first word is a declaration keyword (the table's)."""
_NODES: dict[type, tuple[str, ...]] = {
    cls: tuple(f.name for f in dataclasses.fields(cls))
    for cls in vars(ast).values()
    if isinstance(cls, type) and dataclasses.is_dataclass(cls) and cls.__module__ == ast.__name__
    and cls is not ast.Span
}
"""The AST's node classes and their fields: what `_shifted` copies."""


@dataclass(frozen=True, slots=True)
class _Parsed:
    """A piece's declarations, parsed (or shifted) to where it started then."""

    decls: tuple[ast.Decl, ...]
    start: int
    line: int


@dataclass(frozen=True, slots=True)
class _Lexed:
    """What a piece's tokens say about the whole file's grammar."""

    param: bool
    """A `param` token comes before any character that cannot be lexed."""
    stops: bool
    """A character that cannot be lexed: the file's tokens end in this piece."""


class Reparser:
    """The pieces of one document's last parse, reused by the next."""

    def __init__(self) -> None:
        self.parsed: dict[tuple[str, bool], _Parsed] = {}
        self.lexed: dict[str, _Lexed] = {}

    def parse(self, source: str, path: str) -> ast.SpecFile:
        """`stlc.parser.parse(source, path)`, reusing the unchanged declarations."""
        pieces = _pieces(source)
        params = False
        if "param" in source:  # else no piece needs lexing to know
            lexed = {text: self.lexed.get(text) or _lex(text) for text, _, _ in pieces}
            self.lexed = lexed
            params = _file_params([lexed[text] for text, _, _ in pieces])
        parsed: dict[tuple[str, bool], _Parsed] = {}
        decls: list[ast.Decl] = []
        for text, start, line in pieces:
            known = parsed.get((text, params)) or self.parsed.get((text, params))
            if known is None:
                try:
                    file = parse_source(_pad(start, line) + text, path, params=params)
                except StlError:
                    self.parsed = parsed
                    raise self._failure(source, path, start, line, params) from None
                known = _Parsed(file.decls, start, line)
            elif known.start != start or known.line != line:
                known = _Parsed(tuple(_shifted(d, start - known.start, line - known.line)
                                      for d in known.decls), start, line)
            parsed[(text, params)] = known
            decls.extend(known.decls)
        self.parsed = parsed
        if not decls:
            return ast.SpecFile(())
        first, last = decls[0].span, decls[-1].span
        return ast.SpecFile(tuple(decls), ast.Span(
            first.start, last.end, first.line, first.column, last.end_line, last.end_column))

    @staticmethod
    def _failure(source: str, path: str, start: int, line: int, params: bool) -> StlError:
        """The whole file's error, found from the first piece that fails on."""
        try:
            parse_source(_pad(start, line) + source[start:], path, params=params)
        except StlError as exc:
            return StlError(exc.diagnostics, [Source(path, source)])
        try:  # pragma: no cover - the pieces' argument above says this cannot happen
            parse_source(source, path, params=params)
        except StlError as exc:
            return exc
        raise AssertionError("a piece failed but the file parses")  # pragma: no cover


def _pieces(source: str) -> list[tuple[str, int, int]]:
    """(text, offset, 1-based line) of each piece, in order; they cover the whole text."""
    starts = [0, *(m.start() for m in _DECL_START.finditer(source) if m.start() > 0)]
    out, line = [], 1
    for i, start in enumerate(starts):
        if i:
            line += source.count("\n", starts[i - 1], start)
        end = starts[i + 1] if i + 1 < len(starts) else len(source)
        out.append((source[start:end], start, line))
    return out


def _pad(start: int, line: int) -> str:
    """Whitespace that puts the next character at offset `start`, line `line`, column 1."""
    return " " * (start - (line - 1)) + "\n" * (line - 1)


def _lex(text: str) -> _Lexed:
    if "param" not in text and _lexes(text):
        return _Lexed(False, False)
    try:
        for tok in lark_parser().lex(text):
            if tok.type == "_PARAM":
                return _Lexed(True, False)
    except UnexpectedCharacters:
        return _Lexed(False, True)
    return _Lexed(False, False)


def _lexes(text: str) -> bool:
    try:
        for _ in lark_parser().lex(text):
            pass
    except UnexpectedCharacters:
        return False
    return True


def _file_params(lexed: list[_Lexed]) -> bool:
    """What `stlc.parser` decides for the whole file: a `param` token among the tokens it
    lexes, which end at the first character that cannot be lexed."""
    for piece in lexed:
        if piece.param:
            return True
        if piece.stops:
            return False
    return False


def _shifted(node: ast.Decl, by: int, lines: int) -> ast.Decl:
    """`node` with every span moved `by` characters and `lines` lines (columns unchanged:
    pieces start at the start of a line)."""
    span_type, new, put = ast.Span, object.__new__, object.__setattr__

    def copy(value: object) -> object:
        kind = type(value)
        if kind is span_type:
            s = value
            assert isinstance(s, ast.Span)
            if s.line <= 0:
                return s
            return span_type(s.start + by, s.end + by, s.line + lines, s.column,
                             s.end_line + lines, s.end_column)
        fields = _NODES.get(kind)
        if fields is not None:
            out = new(kind)
            for name in fields:
                put(out, name, copy(getattr(value, name)))
            return out
        if kind is tuple:
            return tuple(copy(v) for v in value)  # type: ignore[attr-defined]
        return value

    return copy(node)  # type: ignore[return-value]
