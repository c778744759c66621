"""The table of known syntax mistakes: a parse failure becomes one human diagnostic.

What goes in: the Lark exception a parse failed with and the text it failed on.
What comes out: one `Diagnostic` (`explain_syntax_error`), E0001-E0012, with the smallest span,
a label and a concrete `help`; never a Lark terminal name such as `RSQB`.

Lark's `match_examples` idea, matched on tokens rather than on whole example texts: the failure
is described by the offending token, the tokens before it, the one after it and the terminals
the parser would have accepted there (`_Failure`); each rule of `_RULES`, in order, either
explains it or passes, so the specific mistakes (`&&`, `==`, `G[0,5)`, a missing operand, an
unbalanced parenthesis, ...) come before the general ones and `_generic` catches the rest. A
character that cannot lex at all (`^`, `≤`, a quote, an invisible character) is
`_bad_character`'s.

`stlc.parser` calls `explain_syntax_error` when Lark fails; the table reads the grammar's
tokens from `stlc.syntax` and knows nothing of the AST.
"""

from __future__ import annotations

import unicodedata
from collections.abc import Callable
from dataclasses import dataclass
from typing import cast

from lark import Token
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from stlc.ast import Span
from stlc.diagnostics import Diagnostic, Fix
from stlc.docs_links import doc_page
from stlc.operators import OPERATORS
from stlc.source import span_at
from stlc.syntax import RESERVED, token_span, tokens

# The operators' terminals, by shape, from the operator table.
_PREFIX = frozenset(op.token for op in OPERATORS if op.arity == 1)
_OPERAND_START = _PREFIX | {"NAME", "NUMBER", "LPAR", "FUNC", "_TRUE", "_FALSE", "MINUS"}
_BINARY = frozenset(op.token for op in OPERATORS if op.arity == 2) | {
    "CMP", "PLUS", "MINUS", "STAR", "SLASH"}
_TEMPORAL = frozenset(op.token for op in OPERATORS if op.interval == "window")
"""The operators that take an interval."""
_DECL = frozenset({"_SCHEMA", "_SIGNAL", "_CONST", "_LET", "_SPEC", "_PARAM"})
_UNIT_LIKE = frozenset({"degree", "degrees", "degs", "radian", "radians", "rads"})
"""Words written for a unit; each stands for the unit it starts with (`degrees`: `deg`)."""

_OTHER_LANGUAGES: dict[str, tuple[str, str | None]] = {
    # character: the help that says what to write instead, and what it stands for (the quick
    # fix's text) when that is one thing
    "^": ("there is no power operator: write `x * x`", None),
    "%": ("there is no remainder operator", None),
    "~": ("negation is written `not` (or `!`)", "not"),
    "≤": ("write `<=`", "<="),
    "≥": ("write `>=`", ">="),
    "≠": ("there is no inequality operator: write `not (abs(a - b) <= eps)`", None),
    "−": ("minus is the ASCII `-`", "-"),
    "×": ("write `*`", "*"),
    "÷": ("write `/`", "/"),
    "∞": ("write `inf`", "inf"),
} | {glyph: (f"write `{op.keyword}` (or `{op.short}`)", op.keyword)
     for op in OPERATORS for glyph in op.glyphs}

_WORDS = {
    "NAME": "a name", "NUMBER": "a number", "SECONDS": "a time in seconds",
    "CMP": "a comparison", "LPAR": "`(`", "RPAR": "`)`", "LSQB": "`[`", "RSQB": "`]`",
    "COMMA": "`,`", "COLON": "`:`", "EQUAL": "`=`", "PLUS": "`+`", "MINUS": "`-`",
    "STAR": "`*`", "SLASH": "`/`", "FUNC": "`abs`, `min` or `max`", "UNIT": "a unit",
    "$END": "the end of the file",
    "_TRUE": "`true`", "_FALSE": "`false`", "_INF": "`inf`", "_SCHEMA": "`schema`",
    "_SIGNAL": "`signal`", "_CONST": "`const`", "_LET": "`let`", "_SPEC": "`spec`",
    "_PARAM": "`param`", "_IN": "`in`",
} | {op.token: f"`{op.keyword}`" for op in OPERATORS}


def _after(text: str, tok: Token) -> Span:
    """A one-character span just after `tok`, where something is missing."""
    return span_at(text, cast(int, tok.end_pos))


@dataclass(frozen=True)
class _Failure:
    """Where the parse stopped: the offending token (None at the end of the file), the tokens
    before it, the one after it, and the terminals the parser would have accepted."""

    text: str
    tok: Token | None
    before: tuple[Token, ...]
    after: Token | None
    expected: frozenset[str]

    @property
    def prev(self) -> Token | None:
        return self.before[-1] if self.before else None

    @property
    def kind(self) -> str:
        return self.tok.type if self.tok is not None else "$END"

    def adjacent(self, a: Token | None, b: Token | None) -> bool:
        return a is not None and b is not None and a.end_pos == b.start_pos

    def span(self) -> Span:
        if self.tok is not None:
            return token_span(self.tok)
        return span_at(self.text, len(self.text.rstrip()))

    def operand_position(self) -> bool:
        return "NUMBER" in self.expected and "SECONDS" not in self.expected

    def unclosed(self, opener: str = "LPAR", closer: str = "RPAR") -> Token | None:
        """The innermost bracket opened before the failure and not closed."""
        stack: list[Token] = []
        for t in self.before:
            if t.type == opener:
                stack.append(t)
            elif t.type == closer and stack:
                stack.pop()
        return stack[-1] if stack else None

    def declaration(self) -> tuple[Token, Token | None] | None:
        """The keyword (and name) of the declaration the failure is in."""
        for i in range(len(self.before) - 1, -1, -1):
            if self.before[i].type in _DECL:
                name = self.before[i + 1] if i + 1 < len(self.before) else None
                return self.before[i], name
        return None


def _show(tok: Token | None) -> str:
    return "the end of the file" if tok is None else f"`{tok}`"


def _describe(expected: frozenset[str]) -> str:
    words = sorted({_WORDS.get(t, "a symbol") for t in expected})
    if len(words) > 5:
        if "NUMBER" in expected:
            return "a formula or an expression"
        if "_AND" in expected:
            return "an operator or a new declaration" if "_SPEC" in expected else "an operator"
        if expected <= _DECL | {"$END"}:
            return "a declaration"
        return "something else"
    if len(words) == 1:
        return words[0]
    return ", ".join(words[:-1]) + " or " + words[-1]


def _failure(exc: UnexpectedToken | UnexpectedEOF, text: str) -> _Failure:
    tok = getattr(exc, "token", None)
    if tok is not None and tok.type == "$END":
        tok = None
    # Lex only as far as the token after the failure: the rest of a large file is irrelevant.
    before_list: list[Token] = []
    after: Token | None = None
    for t in tokens(text):
        if tok is not None and cast(int, t.start_pos) >= cast(int, tok.end_pos):
            after = t
            break
        if tok is None or cast(int, t.end_pos) <= cast(int, tok.start_pos):
            before_list.append(t)
    before = tuple(before_list)
    return _Failure(text, tok, before, after, frozenset(exc.expected or ()))


def explain_syntax_error(exc: UnexpectedInput, text: str) -> Diagnostic:
    """Turn a Lark parse failure on `text` into one human diagnostic."""
    if isinstance(exc, UnexpectedCharacters):
        return _bad_character(text, cast(int, exc.pos_in_stream))
    if isinstance(exc, UnexpectedToken | UnexpectedEOF):
        failure = _failure(exc, text)
        for rule in _RULES:
            found = rule(failure)
            if found is not None:
                return found
        return _generic(failure)
    return Diagnostic("E0001", "syntax error", span_at(text, 0))  # pragma: no cover


def _bad_character(text: str, pos: int) -> Diagnostic:
    span = span_at(text, pos)
    if pos >= len(text):  # pragma: no cover - the lexer fails only on a character
        return Diagnostic("E0001", "unexpected end of file", span, label="here",
                          help=f"see {doc_page('language')} for the grammar")
    ch = text[pos]
    if ch in _OTHER_LANGUAGES:
        help, meant = _OTHER_LANGUAGES[ch]
        return Diagnostic("E0002", f"`{ch}` is not an STL operator", span,
                          label="not part of the language", help=help,
                          fixes=_spaced(text, span, meant) if meant is not None else ())
    if ch == ";":
        return Diagnostic("E0001", "unexpected `;`", span, label="not needed",
                          help="declarations need no separator; remove the `;`",
                          fixes=(Fix(span, ""),))
    if ch in "\"'":
        return Diagnostic("E0001", "STL has no strings", span, label="unexpected quote",
                          help="names are written without quotes: `spec reach = ...`")
    if ch == ".":
        return Diagnostic("E0001", "unexpected `.`", span, label="not part of a number or name",
                          help="numbers are written `0.5` or `.5`; names cannot contain `.`")
    if not ch.isprintable() or unicodedata.category(ch).startswith("Z"):
        return Diagnostic("E0001", f"unexpected character U+{ord(ch):04X}", span,
                          label="invisible character",
                          help="remove it; spec files are plain text", fixes=(Fix(span, ""),))
    if ch.isalpha() or ch.isdigit():
        return Diagnostic("E0001", f"`{ch}` cannot be part of a name", span,
                          label="not ASCII",
                          help="names use ASCII letters, digits and `_` (write `theta`, not `θ`)")
    return Diagnostic("E0001", f"unexpected character `{ch}`", span,
                      label="not part of the language",
                      help=f"see {doc_page('language')} for the symbols a spec may use")


# Each rule looks at a failure and either explains it or passes (returns None); the first
# that explains it wins, so the specific mistakes come before the general ones.

_Rule = Callable[[_Failure], Diagnostic | None]
_RULES: list[_Rule] = []
_EXAMPLES = {
    "schema": "schema cartpole", "signal": "signal x: float", "const": "const limit = 0.1",
    "let": "let upright = abs(theta) < 12 deg", "spec": "spec reach = eventually (x > 0.4)",
}


def _rule(fn: _Rule) -> _Rule:
    _RULES.append(fn)
    return fn


def _diag(code: str, message: str, span: Span, label: str, help: str,
          *fixes: Fix) -> Diagnostic:
    return Diagnostic(code, message, span, label=label, help=help, fixes=fixes)


def _spaced(text: str, span: Span, word: str) -> tuple[Fix]:
    """The fix that writes `word` over `span`, with a space where it would touch a name
    (`x∧y` becomes `x and y`)."""
    def touches(at: int) -> bool:
        return 0 <= at < len(text) and (text[at].isalnum() or text[at] == "_")

    wordy = word[:1].isalpha()
    before = " " if wordy and touches(span.start - 1) else ""
    after = " " if wordy and touches(span.end) else ""
    return (Fix(span, before + word + after),)


@_rule
def _declaration(f: _Failure) -> Diagnostic | None:
    """A declaration missing its keyword, name, `=`, `:` or type; a reserved word as a name."""
    tok, prev = f.tok, f.prev
    if ("_SPEC" in f.expected and tok is not None and tok.type == "NAME"
            and f.after is not None and f.after.type in ("EQUAL", "COLON")):
        if f.after.type == "COLON":
            fix = f"write `signal {tok}: float` (or `bool`)"
            keywords: tuple[str, ...] = ("signal",)
        else:
            fix = (f"write `spec {tok} = ...` for a spec, `let {tok} = ...` for a named "
                   f"formula, or `const {tok} = ...` for a number")
            keywords = ("spec", "let", "const")
        at = span_at(f.text, cast(int, tok.start_pos), 0)
        return _diag("E0011", f"`{tok}` is missing a declaration keyword", token_span(tok),
                     "expected `spec`, `let`, `const` or `signal` before this", fix,
                     *(Fix(at, f"{k} ") for k in keywords))
    if f.expected == {"NAME"}:
        if prev is not None and prev.type == "COLON":
            label = "expected `float` or `bool`"
            if tok is None or tok.type in _DECL:
                return _diag("E0011", "a signal declaration needs a type", _after(f.text, prev),
                             label, "write `signal x: float` or `signal x: bool`")
            return _diag("E0011", f"expected a signal type, found {_show(tok)}", f.span(), label,
                         "write `signal x: float` or `signal x: bool`")
        keyword = str(prev) if prev is not None else "the keyword"
        if tok is not None and str(tok) in RESERVED:
            return _diag("E0010", f"`{tok}` is a reserved word", token_span(tok),
                         "cannot be used as a name",
                         f"choose another name, e.g. {_alternatives(str(tok))}; reserved "
                         f"words are listed in {doc_page('language')}",
                         *(Fix(token_span(tok), name) for name in _alternative_names(str(tok))))
        example = _EXAMPLES.get(keyword, "spec name = formula")
        if tok is None or tok.type in _DECL:
            where = _after(f.text, prev) if prev is not None else f.span()
            return _diag("E0011", f"expected a name after `{keyword}`", where, "name missing",
                         f"write e.g. `{example}`")
        return _diag("E0011", f"expected a name after `{keyword}`, found {_show(tok)}", f.span(),
                     "not a name", f"write e.g. `{example}`; names start with a letter or `_` "
                     "and continue with letters, digits and `_`")
    if f.expected == {"EQUAL"} or f.expected == {"COLON"}:
        sign = "=" if f.expected == {"EQUAL"} else ":"
        decl = f.declaration()
        head = f"`{decl[0]} {decl[1]}`" if decl and decl[1] is not None else "the declaration"
        example = "signal x: float" if sign == ":" else "spec name = formula"
        if (tok is not None and tok.type == "COLON" and sign == "=" and f.after is not None
                and f.after.type == "EQUAL" and f.adjacent(tok, f.after)):
            walrus = token_span(tok).cover(token_span(f.after))
            return _diag("E0011", "declarations use `=`, not `:=`", walrus, "write `=`",
                         f"write `{example}`", Fix(walrus, "="))
        if tok is not None and tok.type == "EQUAL" and sign == ":":
            return _diag("E0011", "a signal declaration takes `:` and a type", token_span(tok),
                         "expected `:`", "write `signal x: float`; signals have no value")
        if tok is None or tok.type in _DECL:
            where = _after(f.text, prev) if prev is not None else f.span()
            return _diag("E0011", f"expected `{sign}` after {head}", where, f"expected `{sign}`",
                         f"write `{example}`")
        return _diag("E0011", f"expected `{sign}` after {head}, found {_show(tok)}", f.span(),
                     f"expected `{sign}` before this", f"write `{example}`")
    # LALR reduces on a `)` that may close a group elsewhere, so the parser can stop at a
    # declaration boundary on one; unbalanced closers are the parenthesis rule's business.
    if ("_SPEC" in f.expected and f.expected <= _DECL | {"$END"} and tok is not None
            and tok.type not in ("RPAR", "RSQB")):
        return _diag("E0011", f"expected a declaration, found {_show(tok)}", f.span(),
                     "not a declaration",
                     "a file holds declarations: `schema`, `signal`, `const`, `let` and `spec`")
    return None


@_rule
def _doubled_operator(f: _Failure) -> Diagnostic | None:
    """`&&`, `||`, `**`, `==`, `=>`, `=<`, `!=`: operators from other languages."""
    tok, prev, nxt = f.tok, f.prev, f.after
    if tok is None:
        return None
    pair = str(tok) + (str(nxt) if f.adjacent(tok, nxt) else "")
    back = (str(prev) if f.adjacent(prev, tok) else "") + str(tok)
    if back in ("&&", "||", "**") and prev is not None:
        span = token_span(prev).cover(token_span(tok))
        if back == "**":
            return _diag("E0002", "`**` is not an STL operator", span, "no power operator",
                         "there is no power operator: write `x * x`")
        single, word = ("&", "and") if back == "&&" else ("|", "or")
        return _diag("E0002", f"`{back}` is not an STL operator", span,
                     f"use `{word}` or `{single}`", f"write `a {word} b` or `a {single} b`",
                     *_spaced(f.text, span, word), Fix(span, single))
    if tok.type == "EQUAL" and "EQUAL" not in f.expected and "COLON" not in f.expected:
        if back == "==" and prev is not None:
            return _equality(token_span(prev).cover(token_span(tok)))
        if pair == "==" and nxt is not None:
            return _equality(token_span(tok).cover(token_span(nxt)))
        if pair in ("=>", "=<") and nxt is not None:
            right = "`->` (or `implies`)" if pair == "=>" else "`<=`"
            arrow = token_span(tok).cover(token_span(nxt))
            return _diag("E0002", f"`{pair}` is not an STL operator", arrow, "not an operator",
                         f"write {right}", Fix(arrow, "->" if pair == "=>" else "<="))
        return _diag("E0002", "`=` is not a comparison", token_span(tok), "not allowed here",
                     "`=` only names things in declarations; compare with `<=`, `>=`, `<` "
                     "or `>`")
    if str(tok) == "!" and pair == "!=" and nxt is not None:
        return _diag("E0002", "`!=` is not an STL comparison",
                     token_span(tok).cover(token_span(nxt)), "not allowed here",
                     "write `not (abs(a - b) <= eps)`, or compare with `<` or `>`")
    return None


def _alternatives(word: str) -> str:
    first, second = _alternative_names(word)
    return f"`{first}` or `{second}`"


def _alternative_names(word: str) -> tuple[str, str]:
    lower = word.lower()
    if lower != word and lower not in RESERVED:
        return lower, f"{word}_"
    return f"{word}_", f"my_{word}"


def _equality(span: Span) -> Diagnostic:
    return _diag("E0002", "`==` is not an STL comparison", span, "not allowed here",
                 "compare with `<=`, `>=`, `<` or `>`; equality of real signals is written "
                 "`abs(a - b) <= eps`")


@_rule
def _interval(f: _Failure) -> Diagnostic | None:
    """Malformed intervals: `G[0,5)`, `[0 5]`, `[a, 5]`, `[0, 5, 6]`, `G(0, 5]`."""
    tok = f.tok
    bound_position = "SECONDS" in f.expected
    tail_position = bool(f.expected) and f.expected <= {"COMMA", "RSQB"}
    opener = f.unclosed("LSQB", "RSQB")
    example = "write intervals as `[lo, hi]`, e.g. `[0, 5]`, `[2, inf]` or `[0s, 2.5s]`"
    if bound_position:
        if tok is None or tok.type in _DECL:
            return _unclosed_interval(f, opener, example)
        if tok.type in ("RSQB", "COMMA"):
            return _diag("E0005", "an interval bound is missing", token_span(tok),
                         "expected a number before this", example)
        if tok.type == "NAME":
            return _diag("E0005", "interval bounds must be numbers", token_span(tok),
                         "not a number", "use a number of steps, `inf`, or seconds such as "
                         "`2.5s`; names and expressions are not allowed in intervals")
        return _diag("E0005", f"expected an interval bound, found {_show(tok)}", f.span(),
                     "expected a number", example)
    if tail_position:
        commas = 0
        for t in reversed(f.before):
            if t.type == "LSQB":
                break
            commas += t.type == "COMMA"
        if tok is None or tok.type in _DECL:
            return _unclosed_interval(f, opener, example)
        if tok.type == "RPAR":
            return _diag("E0005", "an interval must end with `]`", token_span(tok),
                         "expected `]`", "intervals are closed on both ends: write `[0, 5]`",
                         Fix(token_span(tok), "]"))
        if commas == 0 and tok.type == "RSQB":
            return _diag("E0005", "an interval needs two bounds", token_span(tok),
                         "expected `, hi` before this", example)
        if commas == 0:
            return _diag("E0005", "expected `,` between the interval's bounds", f.span(),
                         "expected `,` before this", example)
        if tok.type == "COMMA":
            return _diag("E0005", "an interval has exactly two bounds", token_span(tok),
                         "expected `]`", example)
        return _diag("E0005", f"expected `]`, found {_show(tok)}", f.span(), "expected `]`",
                     example)
    if tok is not None and tok.type == "LSQB" and f.operand_position():
        return _diag("E0005", "an interval must follow a temporal operator", token_span(tok),
                     "no operator before this interval",
                     "write `always[0, 5] f`, `eventually[0, 5] f` or `f until[0, 5] g`")
    b = f.before
    if (tok is not None and tok.type == "COMMA" and len(b) >= 3 and b[-3].type in _TEMPORAL
            and b[-2].type == "LPAR" and f.unclosed() is b[-2]):
        return _diag("E0005", "intervals are written with square brackets",
                     token_span(b[-2]), "expected `[`", example, Fix(token_span(b[-2]), "["))
    return None


def _unclosed_interval(f: _Failure, opener: Token | None, example: str) -> Diagnostic:
    span = token_span(opener) if opener is not None else f.span()
    return _diag("E0005", "unclosed interval", span, "this `[` is never closed", example)


@_rule
def _parenthesis(f: _Failure) -> Diagnostic | None:
    """Unbalanced parentheses, both ways, and `()`."""
    tok, prev = f.tok, f.prev
    if tok is not None and tok.type == "RPAR" and "RPAR" not in f.expected:
        if prev is not None and prev.type == "LPAR":
            return _diag("E0004", "empty parentheses", token_span(prev).cover(token_span(tok)),
                         "expected a formula or expression inside",
                         "put a formula or expression between `(` and `)`, or remove them")
        if f.operand_position() and prev is not None and (prev.type in _BINARY | _PREFIX):
            return _missing_right(f, prev)
        if f.unclosed() is None:
            return _diag("E0003", "unmatched `)`", token_span(tok), "no `(` to close",
                         "remove it, or add the `(` it closes", Fix(token_span(tok), ""))
    if (tok is None or tok.type in _DECL) and "RPAR" in f.expected:
        opener = f.unclosed()
        if opener is not None:
            return _diag("E0003", "unclosed `(`", token_span(opener), "this `(` is never closed",
                         "add the `)` that closes it")
    if (tok is None or tok.type in _DECL) and prev is not None and prev.type in ("LPAR",
                                                                                  "COMMA"):
        opener = f.unclosed()
        if opener is not None:
            return _diag("E0003", "unclosed `(`", token_span(opener), "this `(` is never closed",
                         "complete the expression and add the `)` that closes it")
    return None


def _missing_right(f: _Failure, op: Token) -> Diagnostic:
    if op.type in _PREFIX or op.type == "RSQB":
        return _diag("E0004", f"`{op}` is missing its operand", token_span(op),
                     "expected a formula after this",
                     f"write `{op} f` for some formula `f`")
    return _diag("E0004", f"`{op}` is missing its right operand", token_span(op),
                 "expected an operand after this",
                 "an operator needs a formula or expression on each side")


@_rule
def _missing_operand(f: _Failure) -> Diagnostic | None:
    """`x > 1 and`, `and x`, `x +`, `always`, `spec a =`: an operator without its argument."""
    if not f.operand_position():
        return None
    tok, prev = f.tok, f.prev
    if tok is not None and tok.type not in _DECL and tok.type not in _BINARY | {"RSQB", "COMMA",
                                                                                  "COLON"}:
        return None
    if prev is None:
        return None
    if tok is None or tok.type in _DECL:
        if prev.type == "EQUAL":
            decl = f.declaration()
            what = "a formula" if decl and decl[0].type == "_SPEC" else "an expression"
            head = f"`{decl[0]} {decl[1]}`" if decl and decl[1] is not None else "it"
            return _diag("E0004", f"expected {what} after `=`", token_span(prev),
                         f"{head} has no value", f"write {what} after `=`")
        if prev.type == "RSQB":
            op = _interval_owner(f)
            return _missing_right(f, op if op is not None else prev)
        if prev.type in _BINARY | _PREFIX:
            return _missing_right(f, prev)
        return None
    # An operator where an operand should start.
    if prev.type in _BINARY | _PREFIX:
        return _diag("E0004", f"expected an operand after `{prev}`, found `{tok}`",
                     token_span(tok), "expected a formula or expression before this",
                     "an operator is missing its argument here")
    if prev.type == "RSQB":
        op = _interval_owner(f)
        name = f"`{f.text[op.start_pos:prev.end_pos]}`" if op is not None else "the interval"
        return _diag("E0004", f"expected an operand after {name}, found `{tok}`",
                     token_span(tok), "expected a formula before this",
                     "a temporal operator is followed by its interval, then its formula")
    if tok.type in _BINARY:
        return _diag("E0004", f"`{tok}` is missing its left operand", token_span(tok),
                     "nothing on its left", "an operator needs a formula or expression on "
                     "each side")
    return None


def _interval_owner(f: _Failure) -> Token | None:
    """The temporal operator whose interval ends at the last token before the failure."""
    for i in range(len(f.before) - 1, -1, -1):
        if f.before[i].type == "LSQB":
            return f.before[i - 1] if i > 0 and f.before[i - 1].type in _TEMPORAL else None
    return None


@_rule
def _misplaced_token(f: _Failure) -> Diagnostic | None:
    """Tokens valid elsewhere: `inf`, `2s` or `deg` in a formula, `abs` without `(`,
    `sqrt(x)`, `12 degrees`."""
    tok, prev = f.tok, f.prev
    if prev is not None and prev.type == "FUNC" and f.expected == {"LPAR"}:
        return _diag("E0001", f"`{prev}` must be followed by `(`",
                     f.span() if tok is not None else _after(f.text, prev),
                     "expected `(`", f"write `{prev}(x)`")
    if tok is None:
        return None
    if tok.type == "_INF":
        return _diag("E0001", "`inf` can only be an interval bound", token_span(tok),
                     "not a number", "compare with a large number instead, or drop the bound")
    if tok.type == "SECONDS":
        return _diag("E0001", f"`{tok}` is a time, allowed only in an interval",
                     token_span(tok), "seconds outside an interval",
                     "write times in intervals, e.g. `eventually[0s, 2.5s] f`; elsewhere "
                     "use a plain number")
    if tok.type == "UNIT":
        return _diag("E0001", f"`{tok}` must follow a number", token_span(tok),
                     "unit without a number", f"write a literal such as `12 {tok}`")
    if prev is not None and prev.type == "NAME" and tok.type == "LPAR" and f.adjacent(prev, tok):
        return _diag("E0001", f"unknown function `{prev}`", token_span(prev), "not a function",
                     "the functions are `abs`, `min` and `max`")
    if (prev is not None and prev.type == "NUMBER" and tok.type == "NAME"
            and str(tok) in _UNIT_LIKE):
        return _diag("E0001", f"`{tok}` is not a unit", token_span(tok), "unknown unit",
                     "the units are `deg` and `rad`: write `12 deg`",
                     Fix(token_span(tok), str(tok)[:3]))
    for word in (tok, prev):
        # `x > 1 AND y`, `Always x`: a keyword in the wrong case reads as a name.
        if (word is not None and word.type == "NAME" and str(word) not in RESERVED
                and str(word).lower() in RESERVED and len(str(word)) > 1
                and ("_AND" in f.expected or "RPAR" in f.expected)):
            return _diag("E0001", f"`{word}` is not a keyword", token_span(word),
                         "keywords are lowercase", f"write `{str(word).lower()}`",
                         Fix(token_span(word), str(word).lower()))
    if tok.type in _OPERAND_START and ("_AND" in f.expected or "RPAR" in f.expected):
        return _diag("E0001", f"unexpected `{tok}` after a complete formula",
                     token_span(tok), "expected an operator before this",
                     "an operator such as `and` may be missing; a new declaration starts "
                     "with `spec`, `let`, `const`, `signal` or `schema`")
    return None


def _generic(f: _Failure) -> Diagnostic:
    what = "end of file" if f.tok is None else _show(f.tok)
    return _diag("E0001", f"unexpected {what}", f.span(),
                 f"expected {_describe(f.expected)}", f"see {doc_page('language')} for the grammar")
