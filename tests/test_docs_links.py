"""`stlc.docs_links`: help lines name a repository path only in a checkout; in an installed
wheel (no `docs/` beside the package) the published page, or the page by name."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

import stlc.docs_links
from stlc import Schema, StlError
from stlc.cli import build_parser
from stlc.docs_links import doc_page


def test_a_checkout_names_its_files() -> None:
    assert stlc.docs_links.CHECKOUT  # the tests run from one
    assert doc_page("schemas") == "docs/schemas.md"


def test_an_installed_wheel_names_the_documentation(monkeypatch: pytest.MonkeyPatch,
                                                    tmp_path: Path) -> None:
    monkeypatch.setattr(stlc.docs_links, "CHECKOUT", False)
    path = tmp_path / "s.schema.toml"
    path.write_text('name = "s"\nunits = 1\n[[signals]]\nname = "x"\n', encoding="utf-8")
    with pytest.raises(StlError) as info:
        Schema.load(path)
    assert info.value.diagnostics[0].help == (
        "see the stlc documentation's `schemas` page for the schema format")
    monkeypatch.setattr(stlc.docs_links, "DOCS_URL", "file:///srv/stlc-site/")  # a built site
    assert doc_page("schemas") == "file:///srv/stlc-site/schemas/"
    monkeypatch.setattr(stlc.docs_links, "DOCS_URL", None)
    from mbrl.cli import build_parser as mbrl_parser

    for parser in (build_parser(), mbrl_parser()):
        for sub in parser._subparsers._group_actions[0].choices.values():  # type: ignore[union-attr]
            out = io.StringIO()
            sub.print_help(out)
            # `mbrl reproduce --results-md`'s default is the file it edits, not a page to read
            text = out.getvalue().replace("[docs/results.md]", "")
            assert "docs/" not in text, sub.prog
