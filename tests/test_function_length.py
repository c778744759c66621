"""No function in `stlc/` is longer than a screen: 80 lines (issue 24).

A generator that grows past that is a template with named holes plus a table of what fills
them (STYLE.md, "Long generators are templates"); any other function is split by idea. The
test reads every function and method of `stlc/` from the AST, nested ones included, and
names each one over the limit as `file:line name (length)`.
"""

from __future__ import annotations

import ast
from pathlib import Path

LIMIT = 80
ROOT = Path(__file__).parent.parent


def long_functions(package: Path) -> list[str]:
    found = []
    for path in sorted(package.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                if length > LIMIT:
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({length})")
    return found


def test_no_function_in_stlc_is_over_80_lines() -> None:
    assert long_functions(ROOT / "stlc") == []


def test_the_rule_sees_a_long_function(tmp_path: Path) -> None:
    package = tmp_path / "pkg"
    package.mkdir()
    body = "\n".join(f"    x{i} = {i}" for i in range(LIMIT))
    (package / "m.py").write_text(f"def short():\n    return 1\n\n\ndef long():\n{body}\n")
    global ROOT
    saved, ROOT = ROOT, tmp_path
    try:
        assert long_functions(package) == [f"pkg/m.py:5 long ({LIMIT + 1})"]
    finally:
        ROOT = saved
