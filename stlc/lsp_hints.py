"""Inlay hints, signature help and folding ranges, for the language server.

What goes in: an analysis of one document (`stlc.lsp.analyse`), the position encoding the
client negotiated, and the request's range or position.
What comes out: lsprotocol values, made by pure functions the server's handlers call:

- `inlay_hints`: after an angle in degrees its value in radians (`12 deg` = 0.2094 rad), and
  after a bound in seconds its count of steps at the schema's `dt` (`2.5s` = 125 steps, as
  the checker converts it; nothing without a `dt`, in dense time, where seconds stay
  seconds, or for a bound that is no whole number of steps, which the checker reports);
- `signature_help`: inside `abs(`, `min(` or `max(`, the function's signature (from the
  word table, `stlc.operators.WORD_DOCS`) with the argument under the cursor;
- `folding_ranges`: each declaration written over several lines, and each block of two or
  more comment lines.

All three read the grammar's tokens (`stlc.lsp_tokens.lexemes`), so they answer for a file
that does not parse, too.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from lsprotocol import types as lsp

from stlc.lsp_positions import Walker, offset_at
from stlc.lsp_tokens import Document, Lexeme, discrete_dt, lexemes, seconds_to_steps
from stlc.operators import DECLARATIONS, FUNCTIONS, WORD_DOCS

__all__ = ["folding_ranges", "inlay_hints", "signature_help"]

_DECLARATION_TOKENS = frozenset("_" + word.upper() for word in DECLARATIONS)


def _radians(number: str) -> str:
    return f"= {math.radians(float(number)):.4g} rad"


def inlay_hints(analysis: Document, where: lsp.Range, encoding: str | None) -> list[lsp.InlayHint]:
    """The hints of the tokens that end inside `where`."""
    if not analysis.source:
        return []
    dt = discrete_dt(analysis)
    walker = Walker(analysis.source, encoding, analysis.bom)
    hints: list[lsp.InlayHint] = []
    before: Lexeme | None = None
    for word in lexemes(analysis.source):
        label = None
        if word.kind == "UNIT" and word.text == "deg" and before is not None \
                and before.kind == "NUMBER":
            label = _radians(before.text)
        elif word.kind == "SECONDS" and dt is not None:
            steps = seconds_to_steps(word.text, dt)
            if steps:  # `0s` is 0 steps whatever `dt` is: no hint
                label = f"= {steps} step{'s' * (steps != 1)}"
        if word.kind != "COMMENT":
            before = word
        if label is None:
            continue
        position = walker.at(word.end)
        if _inside(position, where):
            hints.append(lsp.InlayHint(position, label, padding_left=True))
    return hints


def _inside(position: lsp.Position, where: lsp.Range) -> bool:
    start, end = where.start, where.end
    return (start.line, start.character) <= (position.line, position.character) \
        <= (end.line, end.character)


# --------------------------------------------------------------------------------------------
# Signature help
# --------------------------------------------------------------------------------------------

_SIGNATURE = re.compile(r"`(\w+)\(([^)]*)\)`")


@dataclass(frozen=True, slots=True)
class _Signature:
    label: str
    parameters: tuple[str, ...]
    documentation: str


def _signatures() -> dict[str, _Signature]:
    """Each built-in function's signature, read from its completion text (`abs(e)`)."""
    found = {}
    for name in FUNCTIONS:
        doc = WORD_DOCS[name]
        m = _SIGNATURE.search(doc)
        if m is not None and m[1] == name:
            found[name] = _Signature(f"{name}({m[2]})",
                                     tuple(p.strip() for p in m[2].split(",")), doc)
    return found


SIGNATURES = _signatures()


def signature_help(analysis: Document, position: lsp.Position,
                   encoding: str | None) -> lsp.SignatureHelp | None:
    """The signature of the call of a built-in function the cursor is in, or None."""
    if not analysis.source:
        return None
    offset = offset_at(analysis.source, position, encoding, analysis.bom)
    # the brackets open before the cursor: the function each calls (None for a bracket that
    # calls none), and the commas seen inside it
    frames: list[tuple[str | None, int]] = []
    before: Lexeme | None = None
    for word in lexemes(analysis.source[:offset]):
        if word.kind in ("LPAR", "LSQB"):
            calls = word.kind == "LPAR" and before is not None and before.kind == "FUNC"
            frames.append((before.text if calls and before is not None else None, 0))
        elif word.kind in ("RPAR", "RSQB") and frames:
            frames.pop()
        elif word.kind == "COMMA" and frames:
            frames[-1] = (frames[-1][0], frames[-1][1] + 1)
        if word.kind != "COMMENT":
            before = word
    called, commas = next(((f, n) for f, n in reversed(frames) if f is not None), (None, 0))
    if called is None or called not in SIGNATURES:
        return None
    signature = SIGNATURES[called]
    active = min(commas, len(signature.parameters) - 1)
    return lsp.SignatureHelp(
        [lsp.SignatureInformation(
            signature.label, lsp.MarkupContent(lsp.MarkupKind.Markdown, signature.documentation),
            [lsp.ParameterInformation(p) for p in signature.parameters], active)],
        active_signature=0, active_parameter=active)


# --------------------------------------------------------------------------------------------
# Folding
# --------------------------------------------------------------------------------------------


def folding_ranges(analysis: Document) -> list[lsp.FoldingRange]:
    """Declarations over several lines (to their last token, not the comments after it), and
    blocks of two or more lines holding only a comment; lines are 0-based."""
    source = analysis.source
    if not source:
        return []

    counted = [0, 0]  # (offset, its line): each line found from the last

    def line_of(offset: int) -> int:
        if offset < counted[0]:
            counted[:] = [0, 0]
        counted[:] = [offset, counted[1] + source.count("\n", counted[0], offset)]
        return counted[1]

    out: list[lsp.FoldingRange] = []
    declaration: tuple[int, int] | None = None  # (first line, last line so far)
    comments: list[int] = []  # the lines of the comment block so far
    words = lexemes(source)
    for i, word in enumerate(words):
        line = line_of(word.start)
        if word.kind == "COMMENT":
            alone = i == 0 or words[i - 1].end <= source.rfind("\n", 0, word.start)
            if alone and comments and comments[-1] == line - 1:
                comments.append(line)
            elif alone:
                _fold(out, comments, lsp.FoldingRangeKind.Comment)
                comments = [line]
            continue
        if word.kind in _DECLARATION_TOKENS:
            if declaration is not None:
                _fold(out, list(declaration), None)
            declaration = (line, line)
        elif declaration is not None:
            declaration = (declaration[0], line)
    _fold(out, comments, lsp.FoldingRangeKind.Comment)
    if declaration is not None:
        _fold(out, list(declaration), None)
    return sorted(out, key=lambda r: r.start_line)


def _fold(out: list[lsp.FoldingRange], lines: list[int], kind: str | None) -> None:
    if lines and lines[-1] > lines[0]:
        out.append(lsp.FoldingRange(lines[0], lines[-1], kind=kind))
