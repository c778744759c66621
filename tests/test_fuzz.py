"""Fuzz the parser from its own grammar: every input parses or yields located diagnostics.

Inputs are drawn four ways: sequences of the grammar's terminals (each regex terminal sampled
with `hypothesis.strategies.from_regex`), token-level mutations of valid specs, raw text over
an alphabet of the grammar's characters and some hostile ones, and raw bytes. For each, the
parser either returns a `SpecFile` (which then survives `stlc fmt` unchanged in meaning) or
raises `StlError` whose diagnostics carry a code, words without raw terminal names, and
spans inside the text whose line and column agree with their offset. Anything else (a Lark
exception, an `IndexError` in the error explainer, a `RecursionError`) fails.
"""

from __future__ import annotations

import re

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lark.lexer import PatternRE, PatternStr

from stlc.diagnostics import StlError, render_text
from stlc.fmt import format_source
from stlc.parser import _lark, parse, tokens

RAW_TERMINAL = re.compile(r"\b(RPAR|LPAR|RSQB|LSQB|COMMA|COLON|EQUAL|NAME|NUMBER|SECONDS|CMP|"
                          r"FUNC|UNIT|PLUS|MINUS|STAR|SLASH|_[A-Z]+|\$END)\b")


def _strip_lookaround(regex: str) -> str:
    """`regex` without its `(?!...)`/`(?=...)` groups (hypothesis cannot generate them)."""
    out, i = [], 0
    while i < len(regex):
        if regex.startswith(("(?!", "(?="), i):
            depth, i = 1, i + 3
            while depth:
                if regex[i] == "\\":
                    i += 1
                elif regex[i] == "(":
                    depth += 1
                elif regex[i] == ")":
                    depth -= 1
                i += 1
            continue
        out.append(regex[i])
        i += 1
    return "".join(out)


def _terminal(pattern: PatternStr | PatternRE) -> st.SearchStrategy[str]:
    if isinstance(pattern, PatternStr):
        return st.just(pattern.value)
    regex = _strip_lookaround(pattern.to_regexp())
    return st.from_regex(regex, fullmatch=True).filter(lambda s: len(s) < 12)


TERMINALS = {t.name: t for t in _lark().terminals}
terminal_text = st.one_of(*(_terminal(t.pattern) for t in TERMINALS.values()
                            if t.name != "COMMENT" and not t.name.startswith("__")))
separators = st.sampled_from([" ", " ", " ", "", "\n", "  # a comment\n", "\t"])


@st.composite
def token_sequences(draw: st.DrawFn) -> str:
    """Declarations-shaped token soup: mostly a keyword, a name, `=`, then terminals."""
    parts = []
    for _ in range(draw(st.integers(0, 3))):
        head = draw(st.sampled_from(["spec a =", "let b =", "const c =", "signal d:", "schema e",
                                     ""]))
        parts.append(head)
        parts += draw(st.lists(terminal_text, max_size=12))
    seps = draw(st.lists(separators, min_size=len(parts), max_size=len(parts)))
    return "".join(p + s for p, s in zip(parts, seps, strict=True))


CORPUS = [
    "signal x: float\nsignal theta: float\nconst limit = 0.1\n"
    "let upright = abs(theta) < 12 deg\nspec balance = always (abs(x) < limit and upright)\n"
    "spec reach = eventually[0, 50] (x > 0.4)\n"
    "spec follow = G (F[0,5] (x >= 0)) & !(theta > 1 -> x < -1)\n"
    "spec wait = (x > 0) until[2, inf] (theta <= 0.5)\n",
    "schema acc\nspec follow = eventually (always (d_rel > 15 and d_rel < 50))\n",
    "spec s = H[0s, 2.5s] a S[1, 3] b R c | X -x * 2 - -1 <= min(y, 3) <-> O true\n",
]


@st.composite
def mutations(draw: st.DrawFn) -> str:
    """A valid spec with a few tokens deleted, duplicated or replaced by another terminal."""
    text = draw(st.sampled_from(CORPUS))
    for _ in range(draw(st.integers(1, 3))):
        toks = list(tokens(text))
        if not toks:
            break
        tok = toks[draw(st.integers(0, len(toks) - 1))]
        start, end = tok.start_pos or 0, tok.end_pos or 0
        replacement = draw(st.one_of(st.just(""), st.just(text[start:end] * 2), terminal_text,
                                     st.sampled_from(["&&", "||", "==", "=", "**", ")", "(",
                                                      "]", "[", "G[0,5)", ";", "\x00"])))
        text = text[:start] + replacement + text[end:]
    return text


alphabet = st.sampled_from([*"abxyzGFUSRHOX_019.eE+-*/<>=!&|()[],:# \n\t",
                            "\x00", "θ", "∧", "\ufeff", "\r", "\u200b", "^", "%", "'", "\\"])
raw_text = st.text(alphabet, max_size=60)
raw_bytes = st.binary(max_size=60)


def _assert_parses_or_diagnoses(data: str | bytes) -> None:
    try:
        file = parse(data, "f.stl")
    except StlError as exc:
        assert exc.diagnostics
        sources = {s.path: s.text for s in exc.sources}
        for d in exc.diagnostics:
            assert re.fullmatch(r"E00\d\d", d.code), d
            words = re.sub(r"`[^`]*`", "", f"{d.message} {d.label} {d.help}")  # user's text
            assert not RAW_TERMINAL.search(words), d
            if d.span.line == 0:  # a whole-file problem (too large) has no span
                continue
            text = sources[d.path]
            s = d.span
            assert 0 <= s.start <= s.end <= len(text), (s, len(text))
            assert s.line == text.count("\n", 0, s.start) + 1, s
            assert s.column == s.start - (text.rfind("\n", 0, s.start) + 1) + 1, s
        render_text(exc.diagnostics, exc.sources)
        return
    text = data if isinstance(data, str) else data.decode("utf-8-sig")
    assert parse(format_source(text)) == file


FUZZ = settings(max_examples=250, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@FUZZ
@given(token_sequences())
def test_token_sequences(text: str) -> None:
    _assert_parses_or_diagnoses(text)


@FUZZ
@given(mutations())
def test_mutated_specs(text: str) -> None:
    _assert_parses_or_diagnoses(text)


@FUZZ
@given(raw_text)
def test_raw_text(text: str) -> None:
    _assert_parses_or_diagnoses(text)


@settings(max_examples=100, deadline=None)
@given(raw_bytes)
def test_raw_bytes(data: bytes) -> None:
    _assert_parses_or_diagnoses(data)


def test_the_terminal_strategy_covers_every_terminal() -> None:
    names = {t for t in TERMINALS if not t.startswith("__")}
    assert {"NAME", "NUMBER", "SECONDS", "_ALWAYS", "_UNTIL", "CMP", "FUNC", "UNIT"} <= names
    assert re.fullmatch(_strip_lookaround(TERMINALS["NAME"].pattern.to_regexp()), "G")
    assert _strip_lookaround(r"(?!(a|b)(?![x]))[a-z]+") == "[a-z]+"
