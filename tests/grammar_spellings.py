"""What the grammar spells, read from `grammar/stl.lark` itself, for the editor-file tests.

What goes in: the grammar text (`stlc.syntax.grammar_text`).
What comes out: each keyword-like terminal with its spellings (`_UNTIL` -> `until`, `U`;
`_AND` -> `and`, `&`; `CMP` -> `<=`, ...), the literal strings of the rules (`"("`, `"="`,
...), and the line-comment marker. The highlighters (`stlc/highlight.py`,
`editors/vscode/syntaxes/stl.tmLanguage.json`) are tested against these, so a keyword or a
spelling added to the grammar fails those tests until the highlighters learn it.

A terminal is read as a finite set of spellings when each alternative is a string or a regex
of the grammar's keyword shape (`word`, or `(word|word)`, then the keyword lookahead); the
terminals matched by open patterns are listed in `PATTERN_TERMINALS`. Anything else raises,
so a terminal of a new shape is noticed, not skipped.
"""

from __future__ import annotations

import re
from functools import cache

from stlc.syntax import grammar_text

PATTERN_TERMINALS = frozenset({"NAME", "NUMBER", "SECONDS", "COMMENT"})
"""Terminals that match open sets (names, numbers, comments): no spellings to list."""

_KEYWORD_END = "(?![A-Za-z0-9_])"
_TERMINAL = re.compile(r"^(?P<name>_?[A-Z][A-Z_]*)(?:\.\d+)?:\s*(?P<body>.+)$")
_RULE = re.compile(r"^\s*(?:[?!]?[a-z_]+:|\|)(?P<body>.*)$")
_PIECE = re.compile(
    r'"(?P<str>(?:[^"\\]|\\.)*)"|/(?P<re>(?:[^/\\]|\\.)*)/|(?P<bar>\|)|(?P<bad>\S+)')
_WORDS = re.compile(r"^(?:(?P<one>[A-Za-z]+)|\((?P<many>[A-Za-z]+(?:\|[A-Za-z]+)*)\))$")


def _lines() -> list[str]:
    return [line.split("//", 1)[0].rstrip() if not line.lstrip().startswith("//") else ""
            for line in grammar_text().splitlines()]


def _alternatives(body: str) -> list[tuple[str, str]]:
    """The alternatives of a terminal body, each ("str", text) or ("re", pattern)."""
    found: list[tuple[str, str]] = []
    for m in _PIECE.finditer(body):
        if m.group("bad") is not None:
            raise ValueError(f"unexpected `{m.group('bad')}` in terminal body `{body}`")
        if m.group("str") is not None:
            found.append(("str", m.group("str")))
        elif m.group("re") is not None:
            found.append(("re", m.group("re")))
    return found


@cache
def terminal_bodies() -> dict[str, str]:
    """Every terminal the grammar defines, name -> its definition's text."""
    return {m["name"]: m["body"] for line in _lines() if (m := _TERMINAL.match(line))}


@cache
def keyword_terminals() -> dict[str, tuple[str, ...]]:
    """Each terminal with finitely many spellings -> those spellings, in grammar order."""
    found: dict[str, tuple[str, ...]] = {}
    for name, body in terminal_bodies().items():
        if name in PATTERN_TERMINALS:
            continue
        spellings: list[str] = []
        for kind, text in _alternatives(body):
            if kind == "str":
                spellings.append(text)
                continue
            if not text.endswith(_KEYWORD_END):
                raise ValueError(f"terminal {name}: regex `/{text}/` is not of the keyword "
                                 "shape; list it in PATTERN_TERMINALS or give it spellings")
            m = _WORDS.match(text[: -len(_KEYWORD_END)])
            if m is None:
                raise ValueError(f"terminal {name}: cannot list the spellings of `/{text}/`")
            spellings.extend((m["one"],) if m["one"] else m["many"].split("|"))
        found[name] = tuple(spellings)
    return found


@cache
def rule_literals() -> frozenset[str]:
    """The strings written inside rules (`":"`, `"("`, `"+"`...): punctuation and operators."""
    found: set[str] = set()
    for line in _lines():
        if _TERMINAL.match(line) or line.startswith("%"):
            continue
        m = _RULE.match(line)
        if m:
            found.update(re.findall(r'"((?:[^"\\]|\\.)*)"', m["body"]))
    return frozenset(found)


@cache
def line_comment_marker() -> str:
    """What starts a comment (`#`); the grammar's only comment runs to the end of the line."""
    ignored = [line.split(None, 1)[1] for line in _lines() if line.startswith("%ignore")]
    comments = [name for name in ignored if re.fullmatch(r"_?[A-Z][A-Z_]*", name)]
    assert comments == ["COMMENT"], f"expected one comment terminal, found {comments}"
    body = terminal_bodies()["COMMENT"]
    m = re.fullmatch(r"/(?P<marker>[^\[\]()|*+?\\]+)\[\^\\n\]\*/", body)
    assert m, f"COMMENT is not a line comment: {body}"
    return m["marker"]


def word_spellings() -> frozenset[str]:
    """The spellings made of letters: the reserved words."""
    return frozenset(s for spellings in keyword_terminals().values() for s in spellings
                     if s.isalpha())
