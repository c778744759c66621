"""The Pygments lexer of `.stl` files: `pygmentize -l stl`, and `stl` code blocks in docs.

What goes in: `.stl` source text (Pygments calls `StlLexer().get_tokens(text)`).
What comes out: Pygments tokens, one class per kind of thing the grammar (`grammar/stl.lark`)
has:

- `Keyword.Declaration`: `schema signal const let spec param`; the name each declares is
  `Name.Namespace` (schema), `Name.Variable` (signal, let), `Name.Constant` (const),
  `Name.Function` (spec), `Name.Variable` also for a param, and a signal's type (`float` in
  `signal x: float`) `Name.Builtin`;
- `Keyword`: the temporal operators, each by keyword and letter (`stlc.operators`); the `in`
  of `param p in [lo, hi]` is a `Keyword.Declaration`, as `param` is;
- `Operator.Word`: the boolean connectives' keywords; `Operator`: their symbols, the
  comparisons `< <= > >=`, arithmetic `+ - * /` and the `=` of a declaration;
- `Keyword.Constant`: `true false inf`; `Name.Builtin`: `abs min max`;
- `Keyword.Type`: the units `deg rad`, and the `s` of a bound in seconds (`2.5s`);
- `Number.Integer`, `Number.Float`: `3`, `.5`, `5.`, `1e-3`;
- `Punctuation`: `( ) [ ] , :` (an interval is `[a, b]`);
- `Comment.Single`: `# ...` to the end of the line; `Name`: any other name.

Like the grammar's own lexer, the tokens do not depend on where they are (an interval's bounds
are numbers, `inf` and the `s` unit wherever they appear), except the name after a
declaration keyword and a signal's type. A character the grammar cannot lex is
`Token.Error`. `tests/test_highlight.py` checks the table against the grammar, so a new
keyword without a rule here fails there.

Pygments is an optional dependency (the `test` extra, or `pip install pygments`): only this
module imports it, and nothing in `stlc` imports this module; Pygments finds it through the
`pygments.lexers` entry point in `pyproject.toml`.
"""

from __future__ import annotations

from typing import Any, ClassVar

from pygments.lexer import RegexLexer, bygroups, default, include, words  # type: ignore[import-untyped]
from pygments.token import (  # type: ignore[import-untyped]
    Comment,
    Keyword,
    Name,
    Number,
    Operator,
    Punctuation,
    Whitespace,
)

from stlc.operators import (
    BOOLEAN,
    CONSTANTS,
    DECLARATIONS,
    FUNCTIONS,
    RANGE_WORDS,
    TEMPORAL,
    UNITS,
)

__all__ = ["StlLexer"]

# The grammar ends every keyword with this lookahead: `Gx` is a name, `G x` is always x.
_WORD_END = r"(?![A-Za-z0-9_])"

BOOLEAN_WORDS = tuple(op.keyword for op in BOOLEAN)
TEMPORAL_WORDS = tuple(spelling for op in TEMPORAL for spelling in op.spellings)
RESERVED = (DECLARATIONS + RANGE_WORDS + CONSTANTS + BOOLEAN_WORDS + TEMPORAL_WORDS + FUNCTIONS
            + UNITS)
"""The reserved words, by kind, from the operator table (they equal `stlc.syntax.RESERVED`;
the tests check)."""

# Like the grammar's NAME: a reserved word is never a name.
_NAME = r"(?!(?:" + "|".join(RESERVED) + ")" + _WORD_END + r")[A-Za-z_][A-Za-z0-9_]*"
_FLOAT = r"(?:(?:[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[0-9]+[eE][+-]?[0-9]+)"
_INTEGER = r"[0-9]+"


def _declared(token: Any) -> list[Any]:
    """The state after a declaration keyword: the declared name gets `token`."""
    return [include("space"), (_NAME, token, "#pop"), default("#pop")]


class StlLexer(RegexLexer):  # type: ignore[misc]  # Pygments is untyped
    """Signal Temporal Logic specifications as `stlc` reads them (`grammar/stl.lark`)."""

    name = "STL"
    aliases: ClassVar[list[str]] = ["stl"]
    filenames: ClassVar[list[str]] = ["*.stl"]
    mimetypes: ClassVar[list[str]] = ["text/x-stl"]

    tokens: ClassVar[dict[str, list[Any]]] = {
        "space": [
            (r"[ \t\r\n\f]+", Whitespace),
            (r"#[^\n]*", Comment.Single),
        ],
        "root": [
            include("space"),
            (r"schema" + _WORD_END, Keyword.Declaration, "schema-name"),
            (r"signal" + _WORD_END, Keyword.Declaration, "signal-name"),
            (r"const" + _WORD_END, Keyword.Declaration, "const-name"),
            (r"let" + _WORD_END, Keyword.Declaration, "let-name"),
            (r"spec" + _WORD_END, Keyword.Declaration, "spec-name"),
            (r"param" + _WORD_END, Keyword.Declaration, "param-name"),
            (words(RANGE_WORDS, suffix=_WORD_END), Keyword.Declaration),
            (words(CONSTANTS, suffix=_WORD_END), Keyword.Constant),
            (words(BOOLEAN_WORDS, suffix=_WORD_END), Operator.Word),
            (words(TEMPORAL_WORDS, suffix=_WORD_END), Keyword),
            (words(FUNCTIONS, suffix=_WORD_END), Name.Builtin),
            (words(UNITS, suffix=_WORD_END), Keyword.Type),
            # a bound in seconds (`2.5s`) is one token in the grammar; here number and unit
            (r"(" + _FLOAT + r")(s)" + _WORD_END, bygroups(Number.Float, Keyword.Type)),
            (r"(" + _INTEGER + r")(s)" + _WORD_END, bygroups(Number.Integer, Keyword.Type)),
            (_FLOAT, Number.Float),
            (_INTEGER, Number.Integer),
            # longest first: `<->` before `<=` and `<`, `->` before `-`
            (r"<->|->|<=|>=|[<>|&!+\-*/=]", Operator),
            (r"[()\[\],:]", Punctuation),
            (r"[A-Za-z_][A-Za-z0-9_]*", Name),
        ],
        "schema-name": _declared(Name.Namespace),
        "const-name": _declared(Name.Constant),
        "let-name": _declared(Name.Variable),
        "spec-name": _declared(Name.Function),
        "param-name": _declared(Name.Variable),
        # `signal x: float`: the name, then the type after the colon
        "signal-name": [
            include("space"),
            (_NAME, Name.Variable, ("#pop", "signal-colon")),
            default("#pop"),
        ],
        "signal-colon": [
            include("space"),
            (r":", Punctuation, ("#pop", "signal-type")),
            default("#pop"),
        ],
        "signal-type": _declared(Name.Builtin),
    }
