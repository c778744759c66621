"""`stlc.reparse`: the language server's piecewise parse gives what `stlc.parser.parse` gives.

Differential: for every prefix of multi-declaration files, drawn edits of them and drawn
garbage, one `Reparser` (reused across the texts, so pieces are reused, shifted and dropped)
must give the same tree with the same spans at every node, or the same diagnostics.
"""

from __future__ import annotations

import dataclasses
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stlc import ast
from stlc.diagnostics import StlError
from stlc.parser import parse
from stlc.reparse import Reparser
from stlc.source import source_text

FILE = """\
# a file with every kind of declaration
schema arm
signal extra: bool
const limit = 30 deg
let calm = speed < 0.5
  and angle > -limit   # continued on the next line
spec safe = always (abs(angle) < limit and calm)

spec settles = eventually[0, 20] always calm
spec window = historically[0s, 2s] (angle < 1) until[0, 5] extra
"""
PARAMS = "param p in [0, 5]\nsignal x: float\nspec s = always[0, p] (x < p)\n"
BROKEN = "signal x: float\nspec a = x >\nspec b = always[0, 2] (x < 1)\nspec c = x ]\n"
PIECES = ["spec", "let", "const", "param", "signal", "schema", " ", "\n", "=", "x", "(", ")",
          "[0, 2]", "always", "and", "<", "1", "deg", "#", "$", "]", ",", "p", "in", "\t"]


def outcome(parse_fn: object, text: str) -> object:
    try:
        file = parse_fn(text, "doc.stl")  # type: ignore[operator]
    except StlError as exc:
        return [(d.code, d.message, d.span, d.label, d.help, d.notes) for d in exc.diagnostics]
    return file, spans(file)


def spans(node: object) -> list[ast.Span]:
    """Every span in the tree, in order (equality of nodes ignores spans)."""
    if isinstance(node, ast.Span):
        return [node]
    if isinstance(node, tuple):
        return [s for child in node for s in spans(child)]
    if dataclasses.is_dataclass(node) and type(node).__module__ == ast.__name__:
        return [s for f in dataclasses.fields(node) for s in spans(getattr(node, f.name))]
    return []


REPARSER = Reparser()


def same(text: str) -> None:
    try:
        text = source_text(text, "doc.stl")
    except StlError:
        return
    assert outcome(REPARSER.parse, text) == outcome(parse, text), text


@pytest.mark.parametrize("whole", [FILE, PARAMS, BROKEN, FILE + PARAMS, PARAMS + BROKEN])
def test_every_prefix_parses_as_the_whole_file_does(whole: str) -> None:
    for cut in range(len(whole) + 1):
        same(whole[:cut])


def test_drawn_edits_of_a_file_parse_as_the_whole_file_does() -> None:
    rnd = random.Random(30)
    text = FILE * 3
    for _ in range(400):  # a session of edits: each applies to the text before it
        at = rnd.randrange(len(text) + 1)
        insert = "".join(rnd.choice(PIECES) for _ in range(rnd.randrange(3)))
        text = text[:at] + insert + text[at + rnd.randrange(3):]
        same(text)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from(PIECES), max_size=40).map("".join))
def test_garbage_parses_as_the_whole_file_does(text: str) -> None:
    same(text)


def test_unchanged_declarations_are_not_parsed_again(monkeypatch: pytest.MonkeyPatch) -> None:
    import stlc.reparse as reparse

    parsed: list[str] = []
    real = reparse.parse_source

    def counting(text: str, path: str, *, params: bool) -> ast.SpecFile:
        parsed.append(text.lstrip())
        return real(text, path, params=params)

    monkeypatch.setattr(reparse, "parse_source", counting)
    reparser = Reparser()
    reparser.parse(FILE, "doc.stl")
    parsed.clear()
    edited = FILE.replace("speed < 0.5", "speed < 0.75")
    assert reparser.parse(edited, "doc.stl") == parse(edited)
    assert parsed == [edited[edited.index("let calm"): edited.index("spec safe")]]
