"""The layers, as a test: who may import whom (docs/architecture.md, "Layers").

Every `import` and `from ... import` in the packages' source is read from the AST, at module
level and inside functions alike (a lazy import is still a dependency: it only moves the cost
to the first call), and under `if TYPE_CHECKING:` too. `from package import name` is an edge to
`package.name` when that is a module, else to `package`. Each rule is one test, named after
it, and fails with the rule's name and every offending import as `file:line`.

Rules:

- `stlc-imports-no-mbrl-or-benchmarks`: the language and its kernels never import the planner
  package, the benchmarks or the tests (`mbrl` uses `stlc`'s public API, never the reverse).
- `backends-import-no-language-front`: `stlc/backends/*` (op tables, window primitives, fast
  paths, the registry) never import the parser, the checker, the CLI or its commands, nor the
  package root `stlc` (whose `__init__` imports the parser and checker): they see IR only.
- `backends-import-the-plan-not-the-renderer`: nor `stlc.codegen` (the renderer) or
  `stlc.kernel`, which sit above them: backends take `stlc.plan`'s plans.
- `operator-table-is-the-ground-floor`: `stlc/operators.py` imports nothing from `stlc`, so
  every pass that names an operator (the AST, the grammar's generator, the parser, fmt, the
  error table, the editors' support, lower, explain, plot) can read it without a circle.
- `op-table-imports-no-array-library`: `stlc/ir.py` (the IR and its op table, `ROWS`) imports
  no numpy, torch or numba: each backend's column lives in the backend's own module.
- `optimiser-knows-no-model`: `mbrl/optim/` never imports the dynamics model, the planner,
  the environment adapters or an environment library (mbrl-lib's `Optimizer.optimize(obj_fun,
  x0)` seam).
- `mbrl-uses-stlc-public-api`: `mbrl` imports from `stlc` only the package root (its
  `__all__`: `import stlc`, `from stlc import Schema`), `stlc.exitcodes` and `stlc.cli_parser`
  (the exit codes and the argument parser both command lines share); never `stlc.schema`,
  `stlc.diagnostics`, `stlc.files`, ...
- `checker-imports-no-parser-or-reader`: the checker's modules (`stlc/checker.py` and its
  passes, `stlc/checker_*.py`) never import the parser, the source reader, the loader, the
  CLI, the language server or a file or TOML reader, nor the package root: the checker sees a
  tree, and a `schema NAME` line is read by `stlc.schema` (`SchemaSearch`).
- `checker-passes-import-downward`: each checker module imports only the checker modules
  before it in `CHECKER_PASSES` (the report, then the passes in the order they run, then the
  entry point); every `stlc/checker_*.py` is in that table.
- `checker-reads-no-file`: no checker module calls `open` or a path's reading methods.
- `no-import-cycles`: no circle among the modules of `stlc` and `mbrl`.

Known exceptions are listed in `KNOWN`, each with its reason; a rule fails as well when an
exception is no longer needed, so the list shrinks with the code.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("stlc", "mbrl")


@dataclass(frozen=True)
class Edge:
    """`importer` imports `imported` at `file:line`."""

    importer: str
    imported: str
    file: str
    line: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.importer} imports {self.imported}"


# (rule, importer, imported) -> why it is allowed for now. An entry no longer needed fails
# `test_known_exceptions_are_still_needed`.
KNOWN: dict[tuple[str, str, str], str] = {}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _sources() -> dict[str, Path]:
    """Every module of the packages, by dotted name."""
    found: dict[str, Path] = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            found[_module_name(path)] = path
    return found


MODULES = _sources()


def _resolve(importer: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute module a `from` import names (`from . import x` and friends included)."""
    if not node.level:
        return node.module or ""
    base = importer.split(".")
    if not is_package:
        base.pop()  # a module's relative imports start from its package
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def _edges(importer: str, file: str, source: str, *, is_package: bool) -> Iterator[Edge]:
    """The imports in `source` (the text of module `importer`, at `file`), in AST order."""
    for node in ast.walk(ast.parse(source, file)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Edge(importer, alias.name, file, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            module = _resolve(importer, is_package, node)
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                yield Edge(importer, sub if sub in MODULES else module, file, node.lineno)


EDGES = [edge for name, path in MODULES.items()
         for edge in _edges(name, path.relative_to(ROOT).as_posix(),
                            path.read_text(encoding="utf-8"),
                            is_package=path.name == "__init__.py")]


def _within(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def _report(rule: str, offending: list[Edge]) -> str:
    lines = dict.fromkeys(f"  {edge}" for edge in offending)  # one line per import statement
    return f"rule `{rule}` broken by:\n" + "\n".join(lines)


def _unexcused(rule: str, offending: list[Edge]) -> list[Edge]:
    return [e for e in offending if (rule, e.importer, e.imported) not in KNOWN]


# --------------------------------------------------------------------------------------------
# The rules
# --------------------------------------------------------------------------------------------

CHECKER_PASSES = (
    "stlc.checker_report",     # what every pass shares: the diagnostics, how messages quote
    "stlc.checker_schema",     # (1) settle the schema
    "stlc.checker_names",      # (2) bind the names, (3) order the definitions, find cycles
    "stlc.checker_fold",       # what (4) uses: constant folding,
    "stlc.checker_units",      #   units,
    "stlc.checker_intervals",  #   intervals in steps
    "stlc.checker_params",     #   parameters' ranges and uses, then (5) their polarity
    "stlc.checker_types",      # (4) type and resolve every body once
    "stlc.checker",            # the entry point, `check`: the passes in order
)
"""The checker's modules, lowest first: each may import only those before it."""

CHECKER = tuple(m for m in MODULES if m == "stlc.checker" or m.startswith("stlc.checker_"))

FORBIDDEN: dict[str, tuple[tuple[str, ...], tuple[str, ...], bool]] = {
    # rule: (importers, forbidden imports, whether the package root `stlc` is forbidden too)
    "stlc-imports-no-mbrl-or-benchmarks": (("stlc",), ("mbrl", "benchmarks", "tests"), False),
    "backends-import-no-language-front": (
        ("stlc.backends",), ("stlc.parser", *CHECKER, "stlc.cli", "stlc.commands"), True),
    "backends-import-the-plan-not-the-renderer": (
        ("stlc.backends",), ("stlc.codegen", "stlc.kernel"), False),
    "checker-imports-no-parser-or-reader": (
        CHECKER,
        ("stlc.parser", "stlc.syntax_errors", "stlc.source", "stlc.loader", "stlc.lsp",
         "stlc.lsp_transport", "stlc.reparse", "stlc.cli", "stlc.commands", "lark", "tomllib",
         "os", "io", "shutil", "glob", "importlib"),
        True,
    ),
    "lsp-wire-knows-no-language": (
        ("stlc.lsp_transport",),
        ("stlc.parser", "stlc.syntax", "stlc.reparse", *CHECKER, "stlc.loader", "stlc.lsp",
         "stlc.cli", "stlc.commands"),
        True,
    ),
    "reparse-knows-no-server": (
        ("stlc.reparse",), ("pygls", "lsprotocol", "stlc.lsp", "stlc.lsp_transport"), True),
    "operator-table-is-the-ground-floor": (("stlc.operators",), ("stlc",), True),
    "op-table-imports-no-array-library": (("stlc.ir",), ("numpy", "torch", "numba"), False),
    "optimiser-knows-no-model": (
        ("mbrl.optim",),
        ("mbrl.model", "mbrl.planner", "mbrl.envs", "gymnasium", "gymnasium_robotics",
         "highway_env", "mujoco"),
        False,
    ),
}


STLC_PUBLIC = ("stlc", "stlc.exitcodes", "stlc.cli_parser")
"""the modules of `stlc` that `mbrl` may import (`stlc/__init__.py`'s docstring): the API, and
what both command lines share (exit codes, the parser with its hints)"""


def _broken(rule: str) -> list[Edge]:
    if rule == "mbrl-uses-stlc-public-api":
        return [e for e in EDGES if _within(e.importer, "mbrl") and _within(e.imported, "stlc")
                and e.imported not in STLC_PUBLIC]
    importers, forbidden, no_root = FORBIDDEN[rule]
    return [e for e in EDGES
            if any(_within(e.importer, i) for i in importers)
            and (any(_within(e.imported, f) for f in forbidden)
                 or (no_root and e.imported == "stlc"))]


@pytest.mark.parametrize("rule", sorted(FORBIDDEN))
def test_forbidden_imports(rule: str) -> None:
    offending = _unexcused(rule, _broken(rule))
    assert not offending, _report(rule, offending)


def test_mbrl_uses_stlc_public_api() -> None:
    rule = "mbrl-uses-stlc-public-api"
    offending = _unexcused(rule, _broken(rule))
    assert not offending, _report(rule, offending)


def test_checker_passes_import_downward() -> None:
    rule = "checker-passes-import-downward"
    assert sorted(CHECKER) == sorted(CHECKER_PASSES), \
        "place each `stlc/checker_*.py` in CHECKER_PASSES (lowest first)"
    rank = {m: i for i, m in enumerate(CHECKER_PASSES)}
    offending = _unexcused(rule, [
        e for e in EDGES if e.importer in rank and e.imported in rank
        and rank[e.imported] >= rank[e.importer]])
    assert not offending, _report(rule, offending)


READERS = {"open", "read_text", "read_bytes", "glob", "rglob", "iterdir", "is_file", "is_dir",
           "exists", "stat", "listdir", "scandir", "walk"}
"""Calls that read a file or a folder: `open(...)`, `path.read_text()`, `folder.glob(...)`."""


def test_checker_reads_no_file() -> None:
    calls = []
    for module in CHECKER:
        path = MODULES[module]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.Call):
                continue
            func = node.func
            called = func.id if isinstance(func, ast.Name) else \
                func.attr if isinstance(func, ast.Attribute) else ""
            if called in READERS:
                calls.append(f"  {path.relative_to(ROOT).as_posix()}:{node.lineno}: {called}()")
    assert not calls, "rule `checker-reads-no-file` broken by:\n" + "\n".join(calls)


def _cycles(edges: list[Edge]) -> list[list[str]]:
    """The strongly connected components with more than one module (or a self-import), by
    Tarjan's algorithm: each holds at least one circle."""
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for e in edges:
        if e.imported in graph:
            graph[e.importer].add(e.imported)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:  # recursion depth is bounded by the number of modules (~60)
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph[v]:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles() -> None:
    rule = "no-import-cycles"
    edges = _unexcused(rule, EDGES)
    offending = []
    for component in _cycles(edges):
        inside = set(component)
        offending += [e for e in edges if e.importer in inside and e.imported in inside]
    assert not offending, _report(rule, offending)


def test_known_exceptions_are_still_needed() -> None:
    """An exception whose import is gone (or no longer closes a circle) is removed here."""
    stale = []
    for rule, importer, imported in KNOWN:
        edges = [e for e in EDGES if (e.importer, e.imported) == (importer, imported)]
        if rule == "no-import-cycles":
            needed = bool(edges) and any(
                importer in c and imported in c for c in _cycles(EDGES))
        else:
            needed = any(e in _broken(rule) for e in edges)
        if not needed:
            stale.append(f"{rule}: {importer} -> {imported}")
    assert not stale, "known exceptions no longer needed (remove them from KNOWN):\n" + \
        "\n".join(stale)


# --------------------------------------------------------------------------------------------
# The reader itself
# --------------------------------------------------------------------------------------------


def test_the_reader_sees_every_kind_of_import() -> None:
    """Module-level, lazy, relative and `from package import module` imports are all edges."""
    source = (
        "import mbrl.model\n"
        "from stlc import ir, compile\n"
        "from . import plan\n"
        "from .scalar import literal\n"
        "def f():\n"
        "    from stlc.parser import parse\n"
    )
    edges = list(_edges("stlc.backends.probe", "probe.py", source, is_package=False))
    assert [(e.imported, e.line) for e in edges] == [
        ("mbrl.model", 1), ("stlc.ir", 2), ("stlc", 2), ("stlc.backends", 3),
        ("stlc.backends.scalar", 4), ("stlc.parser", 6)]
    assert str(edges[-1]) == "probe.py:6: stlc.backends.probe imports stlc.parser"


def test_the_cycle_finder_finds_a_circle() -> None:
    a, b = "stlc.kernel", "stlc.codegen"
    edges = [Edge(a, b, "x.py", 1), Edge(b, a, "y.py", 2)]
    assert _cycles(edges) == [sorted([a, b])]
    assert _cycles(edges[:1]) == []
