"""The VS Code extension's files (`editors/vscode/`), checked without VS Code or npm.

- The JSON files parse, and `package.json`'s paths, language id, extension and settings agree
  with the other files and with `stlc lsp`.
- The language configuration's comment marker and brackets are the grammar's.
- The TextMate grammar's regexes compile with Python's `re`, standing in for Oniguruma (the
  grammar avoids the constructs where the two differ, and a test keeps it so). A small
  TextMate tokenizer (single-line `match` rules, which is all the grammar uses) applies it line
  by line: every spelling of every keyword terminal of `grammar/stl.lark` gets its scope, and
  on every shipped spec, example and parsing golden input each token's scope matches the
  Pygments lexer's class for it.
- `extension.js` runs under Node against stand-ins for the `vscode` and
  `vscode-languageclient` modules: it starts `stlc lsp` (or the configured command), restarts
  on a settings change, and explains a failed start.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from grammar_spellings import keyword_terminals, line_comment_marker, rule_literals

from stlc.cli import COMMANDS
from stlc.diagnostics import StlError
from stlc.parser import parse
from stlc.source import decode

ROOT = Path(__file__).resolve().parent.parent
EXT = ROOT / "editors" / "vscode"


def load(name: str) -> Any:
    return json.loads((EXT / name).read_text(encoding="utf-8"))


PACKAGE = load("package.json")
LANGUAGE_CONFIG = load("language-configuration.json")
GRAMMAR = load("syntaxes/stl.tmLanguage.json")

TERMINAL_SCOPE: dict[str, str] = {
    "_SCHEMA": "keyword.declaration.", "_SIGNAL": "keyword.declaration.",
    "_CONST": "keyword.declaration.", "_LET": "keyword.declaration.",
    "_SPEC": "keyword.declaration.", "_PARAM": "keyword.declaration.",
    "_IN": "keyword.declaration.",
    "_TRUE": "constant.language.", "_FALSE": "constant.language.", "_INF": "constant.language.",
    "_IMPLIES": "keyword.operator.wordlike.", "_IFF": "keyword.operator.wordlike.",
    "_OR": "keyword.operator.wordlike.", "_AND": "keyword.operator.wordlike.",
    "_NOT": "keyword.operator.wordlike.",
    "_UNTIL": "keyword.control.temporal.", "_RELEASE": "keyword.control.temporal.",
    "_SINCE": "keyword.control.temporal.", "_ALWAYS": "keyword.control.temporal.",
    "_EVENTUALLY": "keyword.control.temporal.", "_HISTORICALLY": "keyword.control.temporal.",
    "_ONCE": "keyword.control.temporal.", "_NEXT": "keyword.control.temporal.",
    "FUNC": "support.function.", "UNIT": "keyword.other.unit.",
    "CMP": "keyword.operator.comparison.",
}
"""The scope of each keyword terminal's word spellings; its symbols are `keyword.operator.`."""


# --- a TextMate tokenizer, for the single-line `match` rules this grammar is made of --------

@dataclass(frozen=True)
class Rule:
    regex: re.Pattern[str]
    name: str | None
    captures: dict[int, str]


def rules(patterns: list[dict[str, Any]]) -> list[Rule]:
    """The grammar's `match` rules in the order TextMate tries them (includes expanded)."""
    found: list[Rule] = []
    for p in patterns:
        if "include" in p:
            key = p["include"]
            assert key.startswith("#"), f"only repository includes are supported: {key}"
            entry = GRAMMAR["repository"][key[1:]]
            found.extend(rules(entry.get("patterns", [entry])))
        elif "patterns" in p:
            found.extend(rules(p["patterns"]))
        else:
            assert set(p) <= {"match", "name", "captures", "comment"}, (
                f"the test tokenizer knows single-line `match` rules only: {sorted(p)}")
            captures = {int(k): v["name"] for k, v in p.get("captures", {}).items()}
            found.append(Rule(re.compile(p["match"]), p.get("name"), captures))
    return found


RULES = rules(GRAMMAR["patterns"])


def stacks(line: str) -> list[tuple[str, ...]]:
    """The scopes of each character of `line`, outermost first: at each position the rule
    whose match starts first wins, the earlier rule on a tie (as vscode-textmate scans)."""
    out: list[tuple[str, ...]] = [()] * len(line)
    pos = 0
    while pos < len(line):
        best: tuple[re.Match[str], Rule] | None = None
        for rule in RULES:
            m = rule.regex.search(line, pos)
            if m and m.end() > m.start() and (best is None or m.start() < best[0].start()):
                best = (m, rule)
        if best is None:
            break
        m, rule = best
        outer = (rule.name,) if rule.name else ()
        for i in range(m.start(), m.end()):
            out[i] = outer
        for group, name in rule.captures.items():
            for i in range(max(m.start(group), 0), max(m.end(group), 0)):
                out[i] = (*outer, name)
        pos = m.end()
    return out


def scopes(line: str) -> list[str | None]:
    """The innermost scope of each character of `line`."""
    return [stack[-1] if stack else None for stack in stacks(line)]


def stack_at(text: str, offset: int) -> tuple[str, ...]:
    line_start = text.rfind("\n", 0, offset) + 1
    line_end = text.find("\n", offset)
    line = text[line_start: len(text) if line_end < 0 else line_end]
    return stacks(line)[offset - line_start]


# --- package.json and the language configuration ---------------------------------------------

def test_package_json_points_at_files_that_exist() -> None:
    # `main` is the esbuild bundle of extension.js, built before packaging (not committed)
    bundle = PACKAGE["scripts"]["bundle"].split()
    assert bundle[:2] == ["esbuild", "extension.js"] and (EXT / bundle[1]).is_file()
    assert f"--outfile={PACKAGE['main'].removeprefix('./')}" in bundle
    assert PACKAGE["scripts"]["vscode:prepublish"] == "npm run bundle"
    [language] = PACKAGE["contributes"]["languages"]
    [grammar] = PACKAGE["contributes"]["grammars"]
    assert (EXT / language["configuration"]).resolve() == EXT / "language-configuration.json"
    assert (EXT / grammar["path"]).resolve() == EXT / "syntaxes" / "stl.tmLanguage.json"
    assert (EXT / "README.md").is_file()


def test_the_license_is_the_repositorys() -> None:
    text = (EXT / "LICENSE").read_text(encoding="utf-8")
    assert PACKAGE["license"] == "MIT" and text.startswith("MIT License\n")
    root = ROOT / "LICENSE"
    if root.is_file():  # vsce packs the folder's own LICENSE: a copy of the repository's
        assert text == root.read_text(encoding="utf-8")


def test_the_language_is_stl_everywhere() -> None:
    [language] = PACKAGE["contributes"]["languages"]
    [grammar] = PACKAGE["contributes"]["grammars"]
    assert language["id"] == grammar["language"] == "stl"
    assert language["extensions"] == [".stl"]
    assert GRAMMAR["fileTypes"] == ["stl"]
    assert grammar["scopeName"] == GRAMMAR["scopeName"] == "source.stl"
    assert f"onLanguage:{language['id']}" in PACKAGE["activationEvents"]
    assert "vscode-languageclient" in PACKAGE["dependencies"]


def test_the_settings_start_stlc_lsp() -> None:
    settings = PACKAGE["contributes"]["configuration"]["properties"]
    assert settings["stlc.server.path"]["default"] == "stlc"
    assert settings["stlc.server.args"]["default"] == ["lsp"]
    assert "lsp" in dict(COMMANDS)


def test_comments_are_the_grammars() -> None:
    assert LANGUAGE_CONFIG["comments"] == {"lineComment": line_comment_marker()}


def test_brackets_are_the_grammars() -> None:
    pairs = [[o, c] for o, c in (("(", ")"), ("[", "]")) if {o, c} <= rule_literals()]
    assert pairs == [["(", ")"], ["[", "]"]]
    assert LANGUAGE_CONFIG["brackets"] == pairs
    assert LANGUAGE_CONFIG["surroundingPairs"] == pairs
    assert [[p["open"], p["close"]] for p in LANGUAGE_CONFIG["autoClosingPairs"]] == pairs
    # the grammar has no strings: quotes are not paired
    assert not {'"', "'"} & rule_literals()


def test_the_word_pattern_takes_names_and_numbers_whole() -> None:
    word = re.compile(LANGUAGE_CONFIG["wordPattern"])
    for text in ("theta_dot", "_x1", "G", "12", "0.5", ".5", "1e-3", "2.5s"):
        assert word.fullmatch(text), text
    assert [m.group() for m in word.finditer("abs(x_1)<12deg")] == ["abs", "x_1", "12", "deg"]


def test_indentation_follows_open_brackets() -> None:
    rules_ = LANGUAGE_CONFIG["indentationRules"]
    increase = re.compile(rules_["increaseIndentPattern"])
    decrease = re.compile(rules_["decreaseIndentPattern"])
    assert increase.search("spec a = always (")
    assert increase.search("spec a = G[0, 5] (  # then the body")
    assert not increase.search("spec a = always (x > 0)")
    assert not increase.search("# a comment (")
    assert decrease.search("  )") and not decrease.search("  x > 0")


# --- the TextMate grammar --------------------------------------------------------------------

def all_regexes() -> list[str]:
    found: list[str] = []

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                if key in ("match", "begin", "end", "while") and isinstance(value, str):
                    found.append(value)
                else:
                    walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    walk(GRAMMAR)
    return found


@pytest.mark.parametrize("regex", all_regexes())
def test_regexes_compile_and_avoid_oniguruma_differences(regex: str) -> None:
    re.compile(regex)
    # escapes and groups that Oniguruma and `re` read differently (or only one knows)
    for construct in (r"\h", r"\H", r"\G", r"\A", r"\z", r"\Z", r"\K", r"\p{", r"\R", r"\X",
                      "(?<name>", "(?i", "(?x", "++", "*+", "?+"):
        assert construct not in regex, construct
    assert not re.search(r"\(\?<[A-Za-z]", regex), "named groups are spelled differently"
    # inside a class, Oniguruma reads `[` as a nested class and `&&` as an intersection
    for cls in re.findall(r"(?<!\\)\[((?:\\.|[^\]\\])*)\]", regex):
        assert not re.search(r"(?<!\\)\[", cls), f"unescaped `[` inside [{cls}]"
        assert "&&" not in cls


def test_every_scope_names_the_language() -> None:
    names = [r.name for r in RULES if r.name] + [n for r in RULES for n in r.captures.values()]
    assert names and all(n.endswith(".stl") for n in names)


def test_every_terminal_has_a_scope() -> None:
    assert set(keyword_terminals()) == set(TERMINAL_SCOPE)


@pytest.mark.parametrize(
    ("terminal", "spelling"),
    [(t, s) for t, spellings in keyword_terminals().items() for s in spellings])
def test_every_spelling_gets_its_scope(terminal: str, spelling: str) -> None:
    line = f"spec a = x {spelling} y"
    at = len("spec a = x ")
    got = scopes(line)
    want = TERMINAL_SCOPE[terminal] if spelling.isalpha() else "keyword.operator."
    assert len(set(got[at: at + len(spelling)])) == 1, got
    assert (got[at] or "").startswith(want), got


@pytest.mark.parametrize("literal", sorted(rule_literals()))
def test_every_rule_literal_is_operator_or_punctuation(literal: str) -> None:
    [scope] = set(scopes(literal))
    assert scope and scope.startswith(("keyword.operator.", "punctuation.")), scope


def test_declarations_comments_and_intervals() -> None:
    line = "signal ok: bool  # a flag"
    got = scopes(line)
    assert got[0] == "keyword.declaration.signal.stl"
    assert got[7] == "variable.other.definition.signal.stl"
    assert got[9] == "punctuation.separator.type.stl"
    assert got[11] == "support.type.stl"
    assert got[17] == "punctuation.definition.comment.stl"
    assert got[19] == "comment.line.number-sign.stl"
    got = scopes("G[0.5s, inf]")
    assert got[0].startswith("keyword.control.temporal")
    assert got[1] == "punctuation.section.interval.begin.stl"
    assert got[2] == got[4] == "constant.numeric.stl"
    assert got[5] == "keyword.other.unit.seconds.stl"
    assert got[8].startswith("constant.language")
    # a keyword inside a name is part of the name; a reserved word is not a declared name
    assert set(scopes("Gx")) == {"variable.other.stl"}
    assert scopes("spec G")[5].startswith("keyword.control.temporal")


def spec_files() -> list[Path]:
    candidates = sorted(
        [*ROOT.glob("specs/*.stl"), *ROOT.glob("examples/**/*.stl"),
         *ROOT.glob("tests/golden/*.stl"), *ROOT.glob("tests/golden_eval/*.stl")])
    found = []
    for path in candidates:
        try:
            parse(decode(path.read_bytes(), str(path)), str(path))
        except StlError:
            continue
        found.append(path)
    return found


@pytest.mark.parametrize("path", spec_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_scopes_match_the_lexer_on_specs(path: Path) -> None:
    pytest.importorskip("pygments")
    from pygments.token import (
        Comment,
        Keyword,
        Name,
        Number,
        Operator,
        Punctuation,
        Whitespace,
    )

    from stlc.highlight import StlLexer

    class_scope = {
        Keyword.Declaration: "keyword.declaration.", Keyword.Constant: "constant.language.",
        Keyword.Type: "keyword.other.unit.", Keyword: "keyword.control.temporal.",
        Operator.Word: "keyword.operator.wordlike.", Operator: "keyword.operator.",
        Name.Builtin: "support.", Name.Namespace: "entity.name.namespace.",
        Name.Function: "entity.name.function.", Name.Constant: "variable.other.constant.",
        Name.Variable: "variable.other.definition.", Name: "variable.other.",
        Number: "constant.numeric.", Punctuation: "punctuation.", Comment: "comment.",
    }
    text = decode(path.read_bytes(), str(path))
    keywords = 0
    for offset, ttype, value in StlLexer().get_tokens_unprocessed(text):
        if ttype is Whitespace:
            continue
        want = ttype
        while want not in class_scope:
            want = want.parent
        got = stack_at(text, offset)
        where = f"{path.name}: `{value}` at {offset} is {ttype}, scopes {got}"
        assert any(scope.startswith(class_scope[want]) for scope in got), where
        keywords += ttype in Keyword or ttype in Operator.Word
    assert keywords > 0


# --- extension.js under Node -------------------------------------------------------------------

FAKE_VSCODE = """
const state = globalThis.__state;
module.exports = {
  workspace: {
    getConfiguration: (section) => ({
      get: (key) => {
        const full = `${section}.${key}`;
        return full in state.settings ? state.settings[full] : state.defaults[full];
      },
    }),
    createFileSystemWatcher: (glob) => ({ glob }),
    onDidChangeConfiguration: (listener) => { state.onConfig = listener; return {}; },
  },
  commands: {
    registerCommand: (name, fn) => { state.commands[name] = fn; return {}; },
  },
  window: {
    showErrorMessage: (message) => { state.errors.push(message); },
  },
};
"""

FAKE_CLIENT = """
const state = globalThis.__state;
class LanguageClient {
  constructor(id, name, serverOptions, clientOptions) {
    this.record = { id, name, serverOptions, clientOptions, started: false, stopped: false };
    state.clients.push(this.record);
  }
  async start() {
    if (state.failStart) throw new Error("spawn stlc ENOENT");
    this.record.started = true;
  }
  async stop() { this.record.stopped = true; }
}
module.exports = { LanguageClient };
"""

DRIVER = """
const defaults = JSON.parse(process.argv[2]);
globalThis.__state = { settings: {}, defaults, clients: [], commands: {}, errors: [],
                       failStart: false, onConfig: null };
const state = globalThis.__state;
const ext = require("./extension.js");
const context = { subscriptions: [] };
(async () => {
  const report = {};
  await ext.activate(context);
  report.first = state.clients[0];
  report.commands = Object.keys(state.commands);
  state.settings["stlc.server.path"] = "/venv/bin/stlc";
  state.settings["stlc.server.args"] = ["lsp", "--verbose"];
  state.onConfig({ affectsConfiguration: (s) => s === "stlc.server" || s === "stlc" });
  await new Promise((r) => setTimeout(r, 50));
  report.afterChange = state.clients.slice(1);
  report.firstStopped = state.clients[0].stopped;
  state.onConfig({ affectsConfiguration: (s) => s === "editor" });
  await new Promise((r) => setTimeout(r, 50));
  report.clientsAfterUnrelatedChange = state.clients.length;
  state.failStart = true;
  await state.commands["stlc.restartServer"]();
  report.errors = state.errors;
  await ext.deactivate();
  console.log(JSON.stringify(report));
})().catch((e) => { console.error(e); process.exit(1); });
"""


def test_the_client_starts_the_configured_server(tmp_path: Path) -> None:
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed")
    shutil.copy(EXT / "extension.js", tmp_path / "extension.js")
    (tmp_path / "node_modules" / "vscode").mkdir(parents=True)
    (tmp_path / "node_modules" / "vscode" / "index.js").write_text(FAKE_VSCODE)
    (tmp_path / "node_modules" / "vscode-languageclient").mkdir()
    (tmp_path / "node_modules" / "vscode-languageclient" / "node.js").write_text(FAKE_CLIENT)
    (tmp_path / "driver.js").write_text(DRIVER)
    settings = PACKAGE["contributes"]["configuration"]["properties"]
    defaults = {key: value["default"] for key, value in settings.items()}
    result = subprocess.run([node, "driver.js", json.dumps(defaults)], cwd=tmp_path,
                            capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)

    first = report["first"]
    assert first["id"] == "stlc" and first["started"]
    assert first["serverOptions"] == {"command": "stlc", "args": ["lsp"]}
    selector = first["clientOptions"]["documentSelector"]
    assert {d["language"] for d in selector} == {"stl"}
    assert "synchronize" not in first["clientOptions"]  # the server registers its watcher
    assert report["commands"] == [c["command"] for c in PACKAGE["contributes"]["commands"]]

    [second] = report["afterChange"]
    assert report["firstStopped"]
    assert second["serverOptions"] == {"command": "/venv/bin/stlc", "args": ["lsp", "--verbose"]}
    assert second["started"]
    assert report["clientsAfterUnrelatedChange"] == 2

    [error] = report["errors"]
    assert "/venv/bin/stlc lsp --verbose" in error and "stlc.server.path" in error
    assert "ENOENT" in error
