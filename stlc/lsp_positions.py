"""Client positions of the language server: LSP's 0-based lines and columns in the code units
the client negotiated, from and to character offsets into the text stlc's spans index.

What goes in: that text (line endings normalised, `stlc.source`), whether the editor's copy
starts with a byte order mark (which stlc does not count, and the client does), and the
position encoding (`utf-16` unless the client offered `utf-8` or `utf-32`).
What comes out: `unit_counter` (how many units a string is), `Walker` (the positions of
increasing offsets, each found from the last, so a document's tokens cost one pass over it
however long its lines) and `offset_at` (a position's offset, clamped into the text).
`stlc.lsp` converts spans with these units; `stlc.lsp_tokens` and `stlc.lsp_hints` use the rest.
"""

from __future__ import annotations

from collections.abc import Callable

from lsprotocol import types as lsp

__all__ = ["Walker", "offset_at", "unit_counter"]


def unit_counter(encoding: str | None) -> Callable[[str], int]:
    """How many code units of `encoding` a string is."""
    if encoding == lsp.PositionEncodingKind.Utf8:
        return lambda s: len(s.encode("utf-8", "surrogatepass"))
    if encoding == lsp.PositionEncodingKind.Utf32:
        return len
    return lambda s: len(s.encode("utf-16-le", "surrogatepass")) // 2


class Walker:
    """The client positions of increasing offsets into `source` (a smaller offset starts
    again from the top)."""

    def __init__(self, source: str, encoding: str | None, bom: bool) -> None:
        self.source = source
        self.units = unit_counter(encoding)
        self.bom_units = self.units("\ufeff") if bom else 0
        self.offset, self.line, self.character = 0, 0, self.bom_units

    def at(self, offset: int) -> lsp.Position:
        source = self.source
        if offset < self.offset:
            self.offset, self.line, self.character = 0, 0, self.bom_units
        newlines = source.count("\n", self.offset, offset)
        if newlines:
            self.line += newlines
            self.character = self.units(source[source.rfind("\n", self.offset, offset) + 1:
                                               offset])
        else:
            self.character += self.units(source[self.offset:offset])
        self.offset = offset
        return lsp.Position(self.line, self.character)

    def range(self, start: int, end: int) -> lsp.Range:
        return lsp.Range(self.at(start), self.at(end))


def offset_at(source: str, position: lsp.Position, encoding: str | None, bom: bool) -> int:
    """The offset into `source` of a client position, clamped into the text (a line past
    the end is the last line, a column past a line's end its end)."""
    units = unit_counter(encoding)
    starts = [0]
    line = min(max(position.line, 0), source.count("\n"))
    for _ in range(line):
        starts.append(source.index("\n", starts[-1]) + 1)
    start = starts[-1]
    end = source.find("\n", start)
    text = source[start: len(source) if end < 0 else end]
    wanted = position.character - (units("\ufeff") if bom and line == 0 else 0)
    column, used = 0, 0
    while column < len(text) and used + units(text[column]) <= wanted:
        used += units(text[column])
        column += 1
    return start + column
