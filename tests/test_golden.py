"""Golden diagnostics, and the error index kept honest against them.

Each bad input `tests/golden/<CODE>-<slug>.stl` sits beside `<CODE>-<slug>.out`, the exact
stderr of `stlc check tests/golden/<CODE>-<slug>.stl` run from the repository root with
`NO_COLOR=1` (with `--dense` when the file's first line is `# stlc check --dense`). The CLI
runs in-process (`stlc.cli.main` with `StringIO` streams).

Regenerate after an intended change of wording, then review the diff:

    STLC_UPDATE_GOLDEN=1 .venv/bin/python -m pytest -q -p no:xdist tests/test_golden.py

Besides the outputs themselves this checks that every code a page in `docs/errors/` mentions
has a golden file that emits it, that every code a golden run emits (and every code the
parser, checker and schema loader can raise) has a page, that `docs/errors.md` links every
page, and that each page's `stl` examples do what the page says: the wrong one fails with
the page's code, the fixed one checks clean.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest
from cli_run import run_cli

from stlc import StlError, parse
from stlc.checker import check

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden"
PAGES = ROOT / "docs" / "errors"
CASES = sorted(GOLDEN.glob("*.stl"))
NAME = re.compile(r"(?P<code>E\d{4})-[a-z0-9]+(-[a-z0-9]+)*\.stl\Z")
CODE = re.compile(r"\bE\d{4}\b")
EMITTED = re.compile(r"^(?:error|warning)\[(E\d{4})\]", re.MULTILINE)
UPDATE = os.environ.get("STLC_UPDATE_GOLDEN") == "1"


@pytest.fixture(autouse=True)
def no_forced_colour(monkeypatch: pytest.MonkeyPatch) -> None:
    """A CI runner's FORCE_COLOR would win over the `NO_COLOR=1` the goldens are made with."""
    monkeypatch.delenv("FORCE_COLOR", raising=False)


@pytest.mark.parametrize("case", CASES, ids=lambda p: p.stem)
def test_golden_output(case: Path, at_root: None) -> None:
    m = NAME.match(case.name)
    assert m, f"{case.name}: golden inputs are named <CODE>-<slug>.stl (lowercase slug)"
    relative = case.relative_to(ROOT).as_posix()
    status, out, err = run_cli("check", *_options(case.read_bytes().decode("utf-8", "replace")),
                                 relative)
    expected = case.with_suffix(".out")
    if UPDATE:
        expected.write_text(err, encoding="utf-8")
    assert expected.is_file(), f"missing {expected.name}; run with STLC_UPDATE_GOLDEN=1"
    assert err == expected.read_text(encoding="utf-8")
    assert status == 1, f"`stlc check {relative}` should find errors (exit 1), got {status}"
    assert out == "", "a file with errors prints no `ok` line"
    assert m["code"] in EMITTED.findall(err), f"{case.name} does not emit {m['code']}"


def _options(text: str) -> list[str]:
    """A first line `# stlc check --dense` runs the golden (or checks a page's example) with
    those options: the dense-time codes (E0308, E0309) exist only in dense mode."""
    first = text.split("\n", 1)[0]
    return first.removeprefix("# stlc check ").split() if first.startswith("# stlc check ") \
        else []


def test_every_output_has_an_input() -> None:
    orphans = [p.name for p in GOLDEN.glob("*.out") if not p.with_suffix(".stl").is_file()]
    assert not orphans


def _page_codes() -> dict[str, set[str]]:
    """Code -> the pages mentioning it (a page always mentions its own code)."""
    found: dict[str, set[str]] = {}
    for page in sorted(PAGES.glob("*.md")):
        for code in {page.stem, *CODE.findall(page.read_text(encoding="utf-8"))}:
            found.setdefault(code, set()).add(page.name)
    return found


def _golden_emitted() -> dict[str, set[str]]:
    """Code -> the golden outputs that emit it (trace codes: tests/golden_eval, run by
    tests/test_eval_cli.py; monitor codes: tests/golden_monitor, run by
    tests/test_hostile_monitor.py; the language server's: tests/golden_lsp, run by
    tests/test_lsp_protocol_hostile.py)."""
    found: dict[str, set[str]] = {}
    for out in sorted([*GOLDEN.glob("*.out"), *(ROOT / "tests" / "golden_eval").glob("*.out"),
                       *(ROOT / "tests" / "golden_monitor").glob("*.out"),
                       *(ROOT / "tests" / "golden_lsp").glob("*.out")]):
        for code in EMITTED.findall(out.read_text(encoding="utf-8")):
            found.setdefault(code, set()).add(out.name)
    return found


def test_every_documented_code_has_a_golden_file() -> None:
    emitted = _golden_emitted()
    missing = {code: pages for code, pages in _page_codes().items() if code not in emitted}
    assert not missing, f"codes documented (in these pages) without a golden test: {missing}"


def test_every_emitted_code_has_a_page() -> None:
    pages = {p.stem for p in PAGES.glob("*.md")}
    missing = {code: outs for code, outs in _golden_emitted().items() if code not in pages}
    assert not missing, f"codes emitted by golden runs without docs/errors/<CODE>.md: {missing}"


@pytest.mark.parametrize(
    "module", ["source.py", "parser.py", "syntax_errors.py", "checker.py", "checker_schema.py",
               "checker_names.py", "checker_types.py", "checker_units.py",
               "checker_intervals.py", "schema.py"])
def test_every_code_raised_has_a_page(module: str) -> None:
    source = (ROOT / "stlc" / module).read_text(encoding="utf-8")
    raised = set(re.findall(r"\"(E\d{4})\"", source))
    pages = {p.stem for p in PAGES.glob("*.md")}
    assert raised, f"stlc/{module} raises no coded diagnostics?"
    assert raised <= pages, f"stlc/{module} raises codes without a page: {raised - pages}"


def test_pages_folder_holds_only_code_pages() -> None:
    # It ships as the package data `stlc.errors`, read by `stlc explain`.
    strays = [p.name for p in PAGES.iterdir() if not re.fullmatch(r"E\d{4}\.md", p.name)]
    assert not strays


def test_index_links_every_page() -> None:
    index = (ROOT / "docs" / "errors.md").read_text(encoding="utf-8")
    for page in sorted(PAGES.glob("*.md")):
        assert f"(errors/{page.name})" in index, f"docs/errors.md does not link {page.name}"


def _section(text: str, heading: str) -> tuple[str, str] | None:
    """The first fenced block under `## heading`: (language, body)."""
    m = re.search(rf"^## {heading}\s*$(.*?)(?=^## |\Z)", text, re.MULTILINE | re.DOTALL)
    if not m:
        return None
    block = re.search(r"^```(\w*)\n(.*?)^```", m[1], re.MULTILINE | re.DOTALL)
    return (block[1], block[2]) if block else None


def _codes_of(text: str) -> list[str]:
    try:
        check(parse(text, "example.stl"), search=(ROOT / "specs",),
              dense="--dense" in _options(text))
    except StlError as exc:
        return [d.code for d in exc.diagnostics]
    return []


@pytest.mark.parametrize("page", sorted(PAGES.glob("*.md")), ids=lambda p: p.stem)
def test_page_shape_and_examples(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    first = text.splitlines()[0]
    assert re.fullmatch(rf"# {page.stem}: \S.*", first), f"title line: {first!r}"
    wrong, fixed = _section(text, "Wrong"), _section(text, "Fixed")
    assert wrong is not None and fixed is not None, "a page has `## Wrong` and `## Fixed`"
    if wrong[0] == "stl":
        assert page.stem in _codes_of(wrong[1]), "the wrong example must fail with this code"
    if fixed[0] == "stl":
        assert _codes_of(fixed[1]) == [], "the fixed example must check clean"
