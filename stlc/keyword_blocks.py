"""The copies of the operator table that cannot import Python, generated from it.

What goes in: the operator table (`stlc.operators`) and the two files holding copies of it.
What comes out: those files with their generated parts rewritten:

- `grammar/stl.lark`: each block between `// operators: begin generated NAME` and
  `// operators: end generated NAME` (the operators' rule alternatives, their terminals, and
  the NAME regex that refuses every reserved word);
- `editors/vscode/syntaxes/stl.tmLanguage.json`: the repository entries named in
  `TEXTMATE_KEYS` (the declarations, whose name patterns refuse the reserved words, and the
  temporal and boolean keyword patterns). JSON has no comments, so the grammar's own
  `comment` says which entries are generated; the file is written as `json.dumps(indent=2)`;
- `editors/vim/syntax/stl.vim` and `editors/vim/indent/stl.vim`: each block between
  `" operators: begin generated NAME` and `" operators: end generated NAME` (the syntax
  file's keyword groups and declared-name patterns, the indent file's declaration pattern).

After editing the table, rewrite both with

    python -m stlc.keyword_blocks --write

(`--check` exits 1 naming each stale file; `tests/test_operator_table.py` fails on a stale one).
Nothing in `stlc` imports this module: it reads the checkout, not an installed package.
"""

from __future__ import annotations

import json
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stlc.operators import (
    CONSTANTS,
    DECLARATIONS,
    FUNCTIONS,
    GRAMMAR_ORDER,
    RANGE_WORDS,
    RESERVED_WORDS,
    UNITS,
    Operator,
)

_GRAMMAR_TEMPORAL = tuple(op for op in GRAMMAR_ORDER if op.family == "temporal")
_GRAMMAR_BOOLEAN = tuple(op for op in GRAMMAR_ORDER if op.family == "boolean")

ROOT = Path(__file__).resolve().parent.parent
GRAMMAR = ROOT / "grammar" / "stl.lark"
TEXTMATE = ROOT / "editors" / "vscode" / "syntaxes" / "stl.tmLanguage.json"
VIM_SYNTAX = ROOT / "editors" / "vim" / "syntax" / "stl.vim"
VIM_INDENT = ROOT / "editors" / "vim" / "indent" / "stl.vim"
WORD_END = "(?![A-Za-z0-9_])"
"""Every keyword ends with this lookahead: `Gx` is a name, `G x` is always x."""



def _block_pattern(leader: str) -> re.Pattern[str]:
    """The generated blocks of a file whose comments start with `leader`."""
    return re.compile(rf"({leader} operators: begin generated (?P<name>[a-z]+)[^\n]*\n)"
                      rf"(?P<body>.*?)({leader} operators: end generated (?P=name)\n)", re.DOTALL)


_BLOCK = _block_pattern("//")
_VIM_BLOCK = _block_pattern('"')


def _rule_alternatives(arity: int, column: int) -> str:
    """One alternative per temporal operator of `arity`, its alias at `column`."""
    lines = []
    for op in _GRAMMAR_TEMPORAL:
        if op.arity != arity:
            continue
        interval = " interval?" if op.interval == "window" else ""
        body = (f"unary {op.token}{interval} binary_temporal" if arity == 2
                else f"{op.token}{interval} unary")
        lines.append(f"     | {body:<{column}}-> {op.rule}\n")
    return "".join(lines)


def _terminal(op: Operator) -> str:
    if op.short.isalpha():
        return f"{op.token}.2: /({op.keyword}|{op.short}){WORD_END}/\n"
    return f'{op.token}.2: /{op.keyword}{WORD_END}/ | "{op.short}"\n'


def grammar_blocks() -> dict[str, str]:
    """The text of each generated block of grammar/stl.lark, by the block's name."""
    name = "|".join(RESERVED_WORDS)
    return {
        "binary": _rule_alternatives(2, 43),
        "unary": _rule_alternatives(1, 33),
        "terminals": "".join(_terminal(op) for op in GRAMMAR_ORDER),
        "reserved": f"NAME: /(?!({name}){WORD_END})[A-Za-z_][A-Za-z0-9_]*/\n",
    }


def _rewrite_blocks(text: str, blocks: dict[str, str], pattern: re.Pattern[str],
                    where: str) -> str:
    found = [m["name"] for m in pattern.finditer(text)]
    if sorted(found) != sorted(blocks):
        raise ValueError(f"{where} has generated blocks {found}, expected {sorted(blocks)}")
    return pattern.sub(lambda m: m[1] + blocks[m["name"]] + m[4], text)


def generate_grammar(text: str) -> str:
    """`text` (the grammar) with each generated block rewritten from the table."""
    return _rewrite_blocks(text, grammar_blocks(), _BLOCK, "grammar/stl.lark")


_VIM_NAMES = {"schema": "stlSchemaName", "signal": "stlSignalName", "const": "stlConstName",
              "let": "stlLetName", "spec": "stlSpecName", "param": "stlParamName"}
"""The Vim syntax group of the name each declaration keyword declares."""


def _vim_words(words: tuple[str, ...]) -> str:
    """A Vim regex (magic) matching any of `words` as a whole word."""
    return r"\<\%(" + r"\|".join(words) + r"\)\>"


def vim_syntax_blocks() -> dict[str, str]:
    """The generated blocks of editors/vim/syntax/stl.vim: each reserved word's group, the
    boolean symbols, and the name after each declaration keyword (never a reserved word)."""
    name = r"\%(" + _vim_words(RESERVED_WORDS) + r"\)\@!\h\w*"
    temporal = [op.keyword for op in _GRAMMAR_TEMPORAL] + [op.short for op in _GRAMMAR_TEMPORAL]
    shorts = [op.short for op in _GRAMMAR_BOOLEAN]
    longer = sorted((s for s in shorts if len(s) > 1), key=len, reverse=True)
    single = "".join(re.escape(s) if s in "]\\^-" else s for s in shorts if len(s) == 1)
    symbols = r"\|".join([*longer, f"[{single}]"])  # a literal `|` in a Vim regex is itself
    lines = [f"syn keyword stlTemporal {' '.join(temporal)}",
             f"syn keyword stlBoolean {' '.join(op.keyword for op in _GRAMMAR_BOOLEAN)}",
             f"syn match stlBooleanSymbol /{symbols}/",
             f"syn keyword stlConstant {' '.join(CONSTANTS)}",
             f"syn keyword stlFunction {' '.join(FUNCTIONS)}",
             f"syn keyword stlUnit {' '.join(UNITS)}",
             f"syn keyword stlDeclaration {' '.join(RANGE_WORDS)}"]
    for word in DECLARATIONS:
        group = _VIM_NAMES[word]
        after = " nextgroup=stlTypeSep skipwhite" if word == "signal" else ""
        lines.append(f"syn keyword stlDeclaration {word} nextgroup={group} skipwhite skipnl")
        lines.append(f"syn match {group} /{name}/ contained{after}")
    return {"keywords": "".join(line + "\n" for line in lines)}


def vim_indent_blocks() -> dict[str, str]:
    """The generated block of editors/vim/indent/stl.vim: what starts a declaration."""
    return {"declaration": f"let s:declaration = '^\\s*{_vim_words(DECLARATIONS)}'\n"}


def generate_vim_syntax(text: str) -> str:
    """`text` (editors/vim/syntax/stl.vim) with its generated block rewritten."""
    return _rewrite_blocks(text, vim_syntax_blocks(), _VIM_BLOCK, "editors/vim/syntax/stl.vim")


def generate_vim_indent(text: str) -> str:
    """`text` (editors/vim/indent/stl.vim) with its generated block rewritten."""
    return _rewrite_blocks(text, vim_indent_blocks(), _VIM_BLOCK, "editors/vim/indent/stl.vim")


TEXTMATE_KEYS = ("declaration", "temporal", "boolean")
"""The repository entries of the TextMate grammar that `generate_textmate` owns."""

_TEXTMATE_NAMES = {
    "schema": "entity.name.namespace.stl", "const": "variable.other.constant.stl",
    "let": "variable.other.definition.let.stl", "spec": "entity.name.function.spec.stl",
    "param": "variable.other.definition.param.stl",
}


def _alternation(words: tuple[str, ...]) -> str:
    return "(?:" + "|".join(words) + ")" + WORD_END


def _textmate_declaration(word: str) -> dict[str, Any]:
    name = r"((?!" + _alternation(RESERVED_WORDS) + r")[A-Za-z_][A-Za-z0-9_]*)"
    keyword = {"1": {"name": f"keyword.declaration.{word}.stl"}}
    if word == "signal":
        return {
            "match": f"({word}){WORD_END}(?:\\s+{name}(?:\\s*(:)\\s*([A-Za-z_][A-Za-z0-9_]*))?)?",
            "captures": keyword | {"2": {"name": "variable.other.definition.signal.stl"},
                                   "3": {"name": "punctuation.separator.type.stl"},
                                   "4": {"name": "support.type.stl"}},
        }
    if word == "param":  # `param p in [lo, hi]`: the name, then the word `in`
        return {
            "match": f"({word}){WORD_END}(?:\\s+{name}(?:\\s+(in){WORD_END})?)?",
            "captures": keyword | {"2": {"name": _TEXTMATE_NAMES[word]},
                                   "3": {"name": "keyword.declaration.in.stl"}},
        }
    return {"match": f"({word}){WORD_END}(?:\\s+{name})?",
            "captures": keyword | {"2": {"name": _TEXTMATE_NAMES[word]}}}


def textmate_entries() -> dict[str, Any]:
    """The TextMate grammar's repository entries that the table determines."""
    symbols = [op.short for op in _GRAMMAR_BOOLEAN]
    longer = sorted((s for s in symbols if len(s) > 1), key=len, reverse=True)
    single = "".join(re.escape(s) if s in "]\\^-" else s for s in symbols if len(s) == 1)
    return {
        "declaration": {"patterns": [
            *(_textmate_declaration(w) for w in DECLARATIONS),
            {"match": _alternation(RANGE_WORDS), "name": "keyword.declaration.in.stl"}]},
        "temporal": {
            "match": _alternation(tuple(op.keyword for op in _GRAMMAR_TEMPORAL)
                                  + tuple(op.short for op in _GRAMMAR_TEMPORAL)),
            "name": "keyword.control.temporal.stl",
        },
        "boolean": {"patterns": [
            {"match": _alternation(tuple(op.keyword for op in _GRAMMAR_BOOLEAN)),
             "name": "keyword.operator.wordlike.logical.stl"},
            {"match": "|".join([*longer, f"[{single}]"]), "name": "keyword.operator.logical.stl"},
        ]},
    }


def generate_textmate(text: str) -> str:
    """`text` (the TextMate grammar's JSON) with the entries of `TEXTMATE_KEYS` rewritten."""
    grammar = json.loads(text)
    repository, entries = grammar["repository"], textmate_entries()
    for key in TEXTMATE_KEYS:
        if key not in repository:
            raise ValueError(f"the TextMate grammar has no repository entry `{key}`")
        repository[key] = entries[key]
    return json.dumps(grammar, indent=2, ensure_ascii=False) + "\n"


GENERATED: tuple[tuple[Path, Callable[[str], str]], ...] = (
    (GRAMMAR, generate_grammar), (TEXTMATE, generate_textmate),
    (VIM_SYNTAX, generate_vim_syntax), (VIM_INDENT, generate_vim_indent))
"""Each file holding a copy of the table, with what rewrites it."""


def stale() -> list[Path]:
    """The generated files that differ from what the table says."""
    found = []
    for path, generate in GENERATED:
        text = path.read_text(encoding="utf-8")
        if generate(text) != text:
            found.append(path)
    return found


def main(argv: list[str]) -> int:
    """`python -m stlc.keyword_blocks --write | --check`."""
    if argv not in (["--write"], ["--check"]):
        print("usage: python -m stlc.keyword_blocks --write | --check", file=sys.stderr)
        return 2
    paths = stale()
    if argv == ["--check"]:
        for path in paths:
            print(f"{path.relative_to(ROOT)} is stale: run python -m stlc.keyword_blocks --write")
        return 1 if paths else 0
    for path, generate in GENERATED:
        if path in paths:
            path.write_text(generate(path.read_text(encoding="utf-8")), encoding="utf-8")
            print(f"wrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
