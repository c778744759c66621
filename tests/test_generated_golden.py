"""Generated code is byte for byte what `tests/golden_generated/` holds.

Every kernel module, plan, numba loop, torch backward and scalar-monitor phase stlc generates
for the corpus of `tests/generated_corpus.py` (the shipped specs and 80 drawn formulas over
every operator) must equal its golden text; a refactor of the operator or op tables, codegen
or the generators that changes one byte fails here. After a change meant to alter generated
code: `python tests/generated_corpus.py --write`, and review the diff.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from generated_corpus import GOLDEN, corpus, snapshot

ROOT = str(Path(__file__).parent.parent) + "/"
CORPUS = corpus()


def test_every_golden_has_an_entry_and_back() -> None:
    assert sorted(p.stem for p in GOLDEN.glob("*.txt")) == sorted(CORPUS)


@pytest.mark.parametrize("name", sorted(CORPUS))
def test_generated_code_is_unchanged(name: str) -> None:
    expected = (GOLDEN / f"{name}.txt").read_text()
    got = snapshot(CORPUS[name]).replace(ROOT, "")
    if got != expected:
        pairs = enumerate(zip(got, expected, strict=False))
        at = next((i for i, (a, b) in pairs if a != b), min(len(got), len(expected)))
        line = expected[:at].count("\n") + 1
        pytest.fail(f"{name}: generated code differs from the golden at line {line}:\n"
                    f"golden: {expected[at - 80:at + 80]!r}\ngot:    {got[at - 80:at + 80]!r}")
