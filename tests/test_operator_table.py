"""The operator table (`stlc/operators.py`) is the one home of the operators.

- The copies that cannot import Python are generated from it and do not drift: the blocks of
  `grammar/stl.lark`, the TextMate grammar's entries and the blocks of the Vim syntax and
  indent files (`stlc.keyword_blocks`).
- Every row is reachable: each keyword and short spelling parses to a node carrying that row,
  and `stlc fmt` prints it back so that it parses to the same tree.
- Rows compare, hash and pickle as the AST needs; `parse(fmt(f)) == f` holds with spans
  excluded from equality.
- Outside the table and the files generated from it, no hand-written file (tests, docs,
  benchmarks and golden files aside) spells an operator's name (counted with `historically`,
  the one name no other word contains).
"""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import pytest

from stlc import ast, keyword_blocks, operators
from stlc.fmt import format_node
from stlc.operators import OPERATORS, Operator
from stlc.parser import parse_formula
from stlc.syntax import RESERVED

ROOT = Path(__file__).resolve().parent.parent

ALLOWED = {"stlc/operators.py", "grammar/stl.lark", "editors/vscode/syntaxes/stl.tmLanguage.json",
           "editors/vim/syntax/stl.vim"}
"""The files that may spell an operator's name: the table and the files it generates (the Vim
indent file is generated too, but holds only the declaration words)."""
MAX_SPELLING_FILES = 4


def test_generated_copies_are_current() -> None:
    stale = keyword_blocks.stale()
    assert not stale, (f"{[str(p.relative_to(ROOT)) for p in stale]} drifted from "
                       "stlc/operators.py: run python -m stlc.keyword_blocks --write")


def test_generated_blocks_are_where_the_markers_say() -> None:
    text = keyword_blocks.GRAMMAR.read_text(encoding="utf-8")
    for name, body in keyword_blocks.grammar_blocks().items():
        begin = f"// operators: begin generated {name}\n"
        assert f"{begin}{body}// operators: end generated {name}\n" in text


def test_a_drifted_copy_is_noticed_and_rewritten() -> None:
    grammar = keyword_blocks.GRAMMAR.read_text(encoding="utf-8")
    drifted = grammar.replace("-> until\n", "-> untill\n")
    assert drifted != grammar
    assert keyword_blocks.generate_grammar(drifted) == grammar
    textmate = keyword_blocks.TEXTMATE.read_text(encoding="utf-8")
    drifted = textmate.replace("|since|", "|")
    assert drifted != textmate
    assert keyword_blocks.generate_textmate(drifted) == textmate


def test_a_missing_marker_is_an_error() -> None:
    grammar = keyword_blocks.GRAMMAR.read_text(encoding="utf-8")
    with pytest.raises(ValueError, match="generated blocks"):
        keyword_blocks.generate_grammar(grammar.replace("// operators: end generated unary\n",
                                                        ""))


def test_the_check_entry_point() -> None:
    done = subprocess.run([sys.executable, "-m", "stlc.keyword_blocks", "--check"],
                          cwd=ROOT, capture_output=True, text=True, check=False)
    assert (done.returncode, done.stdout, done.stderr) == (0, "", "")


def _spelling_files() -> set[str]:
    try:
        listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                                capture_output=True, text=True, check=True).stdout.split("\n")
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    found = set()
    for name in filter(None, listed):
        if name.split("/")[0] in ("tests", "docs", "benchmarks", ".git") or "golden" in name:
            continue
        path = ROOT / name
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            continue
        if "historically" in text.lower():
            found.add(name)
    return found


def test_only_the_table_and_its_generated_copies_spell_an_operator() -> None:
    found = _spelling_files()
    assert found <= ALLOWED, f"spell the operators from the table: {found - ALLOWED}"
    assert len(found) <= MAX_SPELLING_FILES


@pytest.mark.parametrize("op", OPERATORS, ids=lambda op: op.keyword)
def test_every_spelling_parses_to_its_row_and_round_trips(op: Operator) -> None:
    interval = "[1, 4]" if op.interval == "window" else ""
    for spelling in op.spellings:
        text = f"{spelling}{interval} a" if op.arity == 1 else f"a {spelling}{interval} b"
        node = parse_formula(text)
        if op.family == "temporal":
            assert isinstance(node, ast.Temporal | ast.BinaryTemporal)
            assert node.op is op
            assert (node.interval is not None) == (op.interval == "window")
        printed = format_node(node)
        assert printed.split()[0 if op.arity == 1 else 1].startswith(op.keyword)
        assert parse_formula(printed) == node


def test_the_rows_are_the_reserved_words_and_the_grammar_rules() -> None:
    assert {s for op in OPERATORS for s in op.spellings if s.isalpha()} <= RESERVED
    assert RESERVED == operators.RESERVED
    assert len({op.keyword for op in OPERATORS}) == len(OPERATORS)
    assert len({op.token for op in OPERATORS}) == len(OPERATORS)
    assert all(operators.by_rule(op.rule) is op for op in OPERATORS)
    for op in operators.TEMPORAL:
        assert op.direction is not None and op.precedence in (
            operators.PREFIX_LEVEL, operators.BINARY_TEMPORAL_LEVEL)


def test_rows_compare_hash_and_pickle_by_keyword() -> None:
    for op in OPERATORS:
        assert pickle.loads(pickle.dumps(op)) is op
        assert operators.by_keyword(op.keyword) is op
        assert hash(op) == hash(Operator(op.keyword, "?", "boolean", 1, 0, ""))
    node = parse_formula("H[0, 3] x > 0 S y > 1")
    assert pickle.loads(pickle.dumps(node)) == node
    assert node == parse_formula("  H[0,3]   x>0   S   y >1")  # spans differ, nodes do not
    assert hash(node) == hash(parse_formula("H[0,3] x>0 S y>1"))
    assert repr(operators.ALWAYS) == "Operator('always')"


def test_a_node_refuses_a_row_of_the_other_arity() -> None:
    with pytest.raises(TypeError, match="`until` is not a unary temporal operator"):
        ast.Temporal(operators.UNTIL, None, ast.BoolConst(True))
    with pytest.raises(TypeError, match="`and` is not a binary temporal operator"):
        ast.BinaryTemporal(operators.AND, None, ast.BoolConst(True), ast.BoolConst(True))
