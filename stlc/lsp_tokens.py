"""Semantic tokens and hover on the language's own words, for the language server.

What goes in: the analysis of one document (`stlc.lsp.analyse`, read as a `Document`), the
position encoding the client negotiated and, for hover, a position.
What comes out: lsprotocol values, made by pure functions the server's handlers call:

- `semantic_tokens`: the `textDocument/semanticTokens/full` data of the document, in the
  types and modifiers of `LEGEND` (keywords, operators, the schema's name, signals with
  their type as a modifier, consts, lets, specs, params, units, numbers, comments);
  `tokens_delta` turns the previous data into the new as `/full/delta` edits, and
  `TokenHistory` remembers what each document was last sent;
- `word_hover`: what a keyword, an operator (by keyword, letter or symbol), a function or a
  unit means: the text completion shows, and for an operator its robustness as
  docs/semantics.md defines it (both from the operator table, `stlc.operators`).

Every token is one of the grammar's (`stlc.syntax.lark_parser`), lexed from the text stlc's
spans index, so a token's range is exactly the characters the parser reads; a character
the grammar cannot lex is skipped and lexing goes on after it. Names are resolved as the
checker binds them, from the declarations the tokens spell (so a half-typed file, which does
not parse, is still coloured) and the schema's signals.
"""

from __future__ import annotations

import math
import re
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Protocol

from lark.exceptions import UnexpectedCharacters
from lark.utils import TextSlice
from lsprotocol import types as lsp

from stlc.lsp_positions import Walker, offset_at
from stlc.operators import (
    CONSTANTS,
    DECLARATIONS,
    OPERATORS,
    RANGE_WORDS,
    SECONDS_DOC,
    WORD_DOCS,
    Operator,
)
from stlc.program import Program
from stlc.schema import Schema
from stlc.source import dense_pragma
from stlc.syntax import lark_parser

__all__ = ["LEGEND", "Document", "Lexeme", "SemanticToken", "TokenHistory", "classified",
           "discrete_dt", "lexemes", "seconds_to_steps", "semantic_tokens", "tokens_delta",
           "word_hover"]


class Document(Protocol):
    """What these functions read of an analysed document (`stlc.lsp.Analysis` is one)."""

    @property
    def source(self) -> str:
        """The text stlc's spans index; "" when undecodable."""
    @property
    def bom(self) -> bool: ...
    @property
    def schema(self) -> Schema | None: ...
    @property
    def program(self) -> Program | None: ...


TOKEN_TYPES = ("keyword", "operator", "namespace", "property", "variable", "function",
               "parameter", "type", "number", "comment")
"""The standard LSP token types used, so that every client's theme colours them."""
TOKEN_MODIFIERS = ("declaration", "readonly", "defaultLibrary", "float", "bool", "unit")
"""`float`/`bool`: a signal's type; `unit`: `deg`, `rad` and the `s` of `2.5s`."""
LEGEND = lsp.SemanticTokensLegend(list(TOKEN_TYPES), list(TOKEN_MODIFIERS))

MAX_RESUMES = 1000
"""Lexing goes on after at most this many runs of characters the grammar cannot lex."""
_LEXABLE = re.compile(r"[A-Za-z0-9_.#()\[\],:<>=!&|+\-*/ \t\n\f\r]")
_COMMENT = re.compile(r"#[^\n]*")

Kind = tuple[str, tuple[str, ...]]
"""A token's type and modifiers."""

_DECLARING: dict[str, Kind] = {
    "_SCHEMA": ("namespace", ()), "_SIGNAL": ("property", ()),
    "_CONST": ("variable", ("readonly",)), "_LET": ("variable", ()),
    "_SPEC": ("function", ()), "_PARAM": ("parameter", ()),
}
"""What the name after each declaration keyword is (`stlc.operators.DECLARATIONS`)."""

FIXED: dict[str, Kind] = {
    **{"_" + word.upper(): ("keyword", ()) for word in DECLARATIONS + RANGE_WORDS + CONSTANTS},
    **{op.token: ("keyword" if op.family == "temporal" else "operator", ()) for op in OPERATORS},
    "FUNC": ("function", ("defaultLibrary",)), "UNIT": ("type", ("unit",)),
    "NUMBER": ("number", ()), "CMP": ("operator", ()), "EQUAL": ("operator", ()),
    "PLUS": ("operator", ()), "MINUS": ("operator", ()), "STAR": ("operator", ()),
    "SLASH": ("operator", ()), "COMMENT": ("comment", ()),
}
"""The token type of each terminal of the grammar whose kind does not depend on context
(`SECONDS` is a number and a unit; a `NAME` is what it names; punctuation is no token)."""
PUNCTUATION = frozenset({"LPAR", "RPAR", "LSQB", "RSQB", "COMMA", "COLON"})



@dataclass(frozen=True, slots=True)
class Lexeme:
    """One token of the grammar: its terminal's name (`COMMENT` for a comment), its text and
    where it is (character offsets into the analysed source)."""

    kind: str
    text: str
    start: int
    end: int


@dataclass(frozen=True, slots=True)
class SemanticToken:
    """A coloured range of the source (character offsets), with its type and modifiers."""

    start: int
    end: int
    type: str
    modifiers: tuple[str, ...] = ()


def lexemes(source: str) -> list[Lexeme]:
    """The tokens of `source` with its comments, in order. A run of characters the grammar
    cannot lex (`θ`, `;`) is skipped; lexing goes on after it."""
    found: list[Lexeme] = []
    position, resumes = 0, 0
    while position < len(source):
        text = TextSlice(source, position, len(source)) if position else source
        try:
            for tok in lark_parser().lex(text):
                start = int(tok.start_pos or 0)
                found.append(Lexeme(tok.type, str(tok), start, start + len(tok)))
            break
        except UnexpectedCharacters as exc:
            resumes += 1
            failed = max(position, exc.pos_in_stream or 0)
            resume = _LEXABLE.search(source, failed + 1)
            if resume is None or resumes > MAX_RESUMES:
                break
            position = resume.start()
    # `#` begins a comment wherever it is (no other token holds one), so this finds exactly
    # the comments the lexer skipped.
    found.extend(Lexeme("COMMENT", m[0], m.start(), m.end()) for m in _COMMENT.finditer(source))
    found.sort(key=lambda lexeme: lexeme.start)
    return found


def _significant(words: Sequence[Lexeme]) -> list[Lexeme]:
    return [w for w in words if w.kind != "COMMENT"]


def _signal_kind(type_name: str | None) -> Kind:
    return "property", ((type_name,) if type_name in ("float", "bool") else ())


def _names(code: Sequence[Lexeme], analysis: Document) -> dict[str, Kind]:
    """What each name means: a declaration of the file (the first, as the checker binds),
    else a signal of the schema, else an inline signal."""
    declared: dict[str, Kind] = {}
    inline: dict[str, Kind] = {}
    for i, word in enumerate(code[:-1]):
        name = code[i + 1]
        if word.kind not in _DECLARING or name.kind != "NAME":
            continue
        if word.kind == "_SIGNAL":
            typed = i + 3 < len(code) and code[i + 2].kind == "COLON" and code[i + 3].kind == "NAME"
            inline.setdefault(name.text, _signal_kind(code[i + 3].text if typed else None))
        elif word.kind != "_SCHEMA":
            declared.setdefault(name.text, _DECLARING[word.kind])
    schema = analysis.schema
    for signal in schema.signals if schema is not None else ():
        declared.setdefault(signal.name, _signal_kind(signal.type))
    return {**inline, **declared}


def classified(analysis: Document) -> list[SemanticToken]:
    """The document's semantic tokens in source order, as character ranges."""
    words = lexemes(analysis.source)
    code = _significant(words)
    names = _names(code, analysis)
    index = {w.start: i for i, w in enumerate(code)}
    out: list[SemanticToken] = []
    for word in words:
        kind: Kind | None = FIXED.get(word.kind)
        if word.kind == "SECONDS":  # `2.5s`: a number, then its unit
            out.append(SemanticToken(word.start, word.end - 1, "number"))
            kind, word = ("type", ("unit",)), Lexeme("UNIT", "s", word.end - 1, word.end)
        elif word.kind == "NAME":
            kind = _name_kind(code, index[word.start], names)
        if kind is not None:
            out.append(SemanticToken(word.start, word.end, *kind))
    return out


def _name_kind(code: Sequence[Lexeme], i: int, names: dict[str, Kind]) -> Kind | None:
    """What the name `code[i]` is: declared there, a signal's type, or what it names."""
    word = code[i]
    kinds = [w.kind for w in code[max(0, i - 3):i]]  # the tokens before it
    before = kinds[-1] if kinds else None
    if before == "_SCHEMA":
        return "namespace", ()
    if before == "_SIGNAL":  # with its type as `_names` found it
        known = names.get(word.text)
        return "property", ("declaration", *(known[1] if known and known[0] == "property"
                                             else ()))
    if before in _DECLARING:
        kind, modifiers = _DECLARING[str(before)]
        return kind, ("declaration", *modifiers)
    if kinds == ["_SIGNAL", "NAME", "COLON"]:
        return "type", ("defaultLibrary",)  # `signal x: float`
    return names.get(word.text)


def semantic_tokens(analysis: Document, encoding: str | None) -> list[int]:
    """The document's tokens as LSP encodes them: five integers a token (line and start
    relative to the previous token's, length, type, modifier bits), in `encoding`'s units."""
    if not analysis.source:
        return []
    walker = Walker(analysis.source, encoding, analysis.bom)
    data: list[int] = []
    last_line, last_start = 0, 0
    for token in classified(analysis):
        where = walker.at(token.start)
        line, start = where.line, where.character
        length = walker.units(analysis.source[token.start:token.end])
        bits = sum(1 << TOKEN_MODIFIERS.index(m) for m in token.modifiers)
        data += [line - last_line, start - (last_start if line == last_line else 0), length,
                 TOKEN_TYPES.index(token.type), bits]
        last_line, last_start = line, start
    return data


def tokens_delta(previous: Sequence[int], current: Sequence[int]) -> list[lsp.SemanticTokensEdit]:
    """The edit that turns `previous` into `current`: what lies between their common prefix
    and suffix (whole tokens of five integers); no edit when they are equal."""
    if list(previous) == list(current):
        return []
    shortest = min(len(previous), len(current))
    prefix = 0
    while prefix < shortest and previous[prefix] == current[prefix]:
        prefix += 1
    prefix -= prefix % 5
    suffix = 0
    while (suffix < shortest - prefix
           and previous[len(previous) - 1 - suffix] == current[len(current) - 1 - suffix]):
        suffix += 1
    suffix -= suffix % 5
    return [lsp.SemanticTokensEdit(prefix, len(previous) - prefix - suffix,
                                   list(current[prefix:len(current) - suffix]))]


class TokenHistory:
    """The tokens last sent for each document, under the result id the client quotes when
    it asks for a delta (a few documents' worth: an old id gets the full tokens again)."""

    def __init__(self, documents: int = 64) -> None:
        self.documents = documents
        self.sent: OrderedDict[str, tuple[str, list[int]]] = OrderedDict()
        self.counter = 0

    def full(self, uri: str, data: list[int]) -> lsp.SemanticTokens:
        return lsp.SemanticTokens(data, self.remember(uri, data))

    def delta(self, uri: str, previous_id: str, data: list[int]
              ) -> lsp.SemanticTokens | lsp.SemanticTokensDelta:
        known = self.sent.get(uri)
        if known is None or known[0] != previous_id:
            return self.full(uri, data)
        return lsp.SemanticTokensDelta(tokens_delta(known[1], data), self.remember(uri, data))

    def remember(self, uri: str, data: list[int]) -> str:
        self.counter += 1
        self.sent[uri] = (str(self.counter), data)
        self.sent.move_to_end(uri)
        while len(self.sent) > self.documents:
            self.sent.popitem(last=False)
        return str(self.counter)


# --------------------------------------------------------------------------------------------
# Hover on keywords, operators, functions and units
# --------------------------------------------------------------------------------------------

_BY_TOKEN: dict[str, Operator] = {op.token: op for op in OPERATORS}


def _operator_text(op: Operator) -> str:
    family = "temporal operator" if op.family == "temporal" else "boolean connective"
    parts = [f"`{op.keyword}` · `{op.short}` · {family}", op.hover]
    if op.robustness:
        meaning = f"robustness in discrete time: `{op.robustness}`"
        if op.empty_window:
            meaning += f"; on an empty window `{op.empty_window}`"
        parts.append(meaning + " (docs/semantics.md)")
    return "\n\n".join(parts)


def seconds_to_steps(text: str, dt: float) -> int | None:
    """How many steps of `dt` the bound `text` (`2.5s`) is, as the checker counts them
    (exactly, in fractions of the written decimals); None when it is no whole number."""
    try:
        steps = Fraction(repr(float(text.removesuffix("s")))) / Fraction(repr(dt))
    except (ValueError, ZeroDivisionError, OverflowError):
        return None
    return int(steps) if steps.denominator == 1 and steps <= 2**53 else None


def discrete_dt(analysis: Document) -> float | None:
    """The schema's `dt` when bounds in seconds become steps of it: None without one, or in
    dense time (a `# stlc: dense` file, a timestamped schema), where seconds stay seconds."""
    schema = analysis.schema
    if schema is None or schema.dt is None or schema.interpolation is not None:
        return None
    if dense_pragma(analysis.source) or (analysis.program is not None and analysis.program.dense):
        return None
    return schema.dt


def _word_text(word: Lexeme, before: Lexeme | None, analysis: Document) -> str | None:
    op = _BY_TOKEN.get(word.kind)
    if op is not None:
        return _operator_text(op)
    if word.kind == "SECONDS":
        dt = discrete_dt(analysis)
        steps = seconds_to_steps(word.text, dt) if dt is not None else None
        return SECONDS_DOC + (f"\n\n`{word.text}` is {steps} step{'s' * (steps != 1)} of "
                          f"`dt = {dt:g}s`" if steps is not None else "")
    text = WORD_DOCS.get(word.text)
    if text is None or word.kind == "NAME":
        return None
    if word.kind == "UNIT" and word.text == "deg" and before is not None \
            and before.kind == "NUMBER" and before.end <= word.start:
        value = math.radians(float(before.text))
        text += f"\n\n`{before.text} deg` = `{value:.6g}` rad"
    return text


def _words_at(analysis: Document, offset: int) -> Iterator[tuple[Lexeme, Lexeme | None]]:
    line_start = analysis.source.rfind("\n", 0, offset) + 1
    line_end = analysis.source.find("\n", offset)
    line = analysis.source[line_start: len(analysis.source) if line_end < 0 else line_end]
    before: Lexeme | None = None
    for word in lexemes(line):
        shifted = Lexeme(word.kind, word.text, word.start + line_start, word.end + line_start)
        yield shifted, before
        before = shifted


def word_hover(analysis: Document, position: lsp.Position,
               encoding: str | None) -> lsp.Hover | None:
    """What the keyword, operator, function or unit at `position` means; None elsewhere
    (names are `stlc.lsp.hover_at`'s)."""
    if not analysis.source:
        return None
    offset = offset_at(analysis.source, position, encoding, analysis.bom)
    for word, before in _words_at(analysis, offset):
        if word.start <= offset <= word.end and word.kind not in PUNCTUATION:
            text = _word_text(word, before, analysis)
            if text is None:
                return None
            where = Walker(analysis.source, encoding, analysis.bom).range(word.start, word.end)
            return lsp.Hover(lsp.MarkupContent(lsp.MarkupKind.Markdown, text), where)
    return None
