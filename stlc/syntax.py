"""The grammar of `.stl` and its tokens: what the parser, its error table and the checker share.

What goes in: source text (from `stlc.source`).
What comes out: the Lark LALR parser built once from `grammar/stl.lark` (`lark_parser`), the
tokens of a text (`tokens`), its `# ...` comments (`comments`, which the tree does not hold;
`stlc fmt` keeps them), a token's `Span` (`token_span`), and two facts of the language: the
reserved words (`RESERVED`) and the deepest nesting accepted (`MAX_DEPTH`).

The parser (`stlc.parser`) builds the AST; the table of known mistakes
(`stlc.syntax_errors`) reads the tokens around a failure; the checker refuses reserved names
and too-deep inlined `let`s. None of them imports another for these.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import cast

from lark import Lark, Token
from lark.exceptions import UnexpectedCharacters

from stlc import operators
from stlc.ast import Span

MAX_DEPTH = 200
"""Deepest nesting of a formula or expression accepted (parentheses alone do not count)."""

RESERVED = operators.RESERVED
"""Words that cannot name a signal, const, let or spec (the grammar's NAME refuses them): the
operators' spellings and the other keywords, from the operator table (`stlc.operators`)."""


@dataclass(frozen=True, slots=True)
class Comment:
    """A `# ...` comment: its text (with the `#`, without the newline) and where it is."""

    text: str
    span: Span


@cache
def lark_parser() -> Lark:
    """The LALR parser of the grammar (start symbols `start` and `formula`), built once."""
    return Lark(
        grammar_text(), parser="lalr", lexer="basic", start=["start", "formula"],
        propagate_positions=True, maybe_placeholders=False,
    )


def grammar_text() -> str:
    """The grammar: `stlc.grammar/stl.lark` when installed, `grammar/stl.lark` in a checkout."""
    try:
        return (resources.files("stlc.grammar") / "stl.lark").read_text(encoding="utf-8")
    except (ModuleNotFoundError, FileNotFoundError):  # pragma: no cover - odd installs only
        path = Path(__file__).resolve().parent.parent / "grammar" / "stl.lark"
        return path.read_text(encoding="utf-8")


def token_span(tok: Token) -> Span:
    """Where `tok` is in the text it was lexed from."""
    return Span(
        cast(int, tok.start_pos), cast(int, tok.end_pos), cast(int, tok.line),
        cast(int, tok.column), cast(int, tok.end_line), cast(int, tok.end_column),
    )


def comments(text: str) -> tuple[Comment, ...]:
    """The `# ...` comments of `text` in source order (up to a character that cannot lex)."""
    found: list[Comment] = []
    try:
        for tok in lark_parser().lex(text, dont_ignore=True):
            if tok.type == "COMMENT":
                found.append(Comment(str(tok), token_span(tok)))
    except UnexpectedCharacters:
        pass
    return tuple(found)


def tokens(text: str) -> Iterator[Token]:
    """The tokens of `text` (comments and spaces skipped), up to the first that cannot lex."""
    try:
        yield from lark_parser().lex(text)
    except UnexpectedCharacters:
        return
