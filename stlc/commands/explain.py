"""`stlc explain CODE`: print the long explanation of an error code.

What goes in: a code such as `E0101` (case-insensitive).
What comes out: the page `docs/errors/<CODE>.md` on stdout (shipped as the package data
`stlc.errors`), exit 0; an unknown code gets a did-you-mean on stderr and exit 2.
"""

from __future__ import annotations

import argparse
import difflib
import re
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from stlc.commands.common import IOStreams
from stlc.diagnostics import printable
from stlc.docs_links import doc_page
from stlc.exitcodes import EXIT_OK, EXIT_USAGE

CODE = re.compile(r"E\d{4}\Z")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("code", metavar="CODE", help="an error code, e.g. E0101")


def run(args: argparse.Namespace, io: IOStreams) -> int:
    code = str(args.code).strip().upper()
    page = error_page(code)
    if page is None:
        codes = known_codes()
        # A transposed pair of digits (E0110 for E0101) is the likeliest slip; then similarity.
        swapped = [c for c in codes if sorted(c) == sorted(code)]
        close = (swapped + [c for c in difflib.get_close_matches(code, codes, n=3)
                            if c not in swapped])[:3]
        io.err.write(f"error: unknown error code `{printable(str(args.code))}`\n")
        if close:
            io.err.write(f"help: did you mean {' or '.join(f'`{c}`' for c in close)}?\n")
        else:
            io.err.write(f"help: codes run from {codes[0]} to {codes[-1]}; see "
                         f"{doc_page('errors')}\n" if codes
                         else "help: no error pages are installed\n")
        return EXIT_USAGE
    io.out.write(page if page.endswith("\n") else page + "\n")
    return EXIT_OK


def _pages() -> Traversable:
    """The folder of pages: package data when installed, `docs/errors` in a checkout."""
    try:
        folder = resources.files("stlc.errors")
        if folder.is_dir():
            return folder
    except ModuleNotFoundError:  # an editable install made before the folder existed
        pass
    return Path(__file__).resolve().parents[2] / "docs" / "errors"


def known_codes() -> list[str]:
    """Every code with a page, sorted."""
    folder = _pages()
    if not folder.is_dir():
        return []
    return sorted(p.name.removesuffix(".md") for p in folder.iterdir()
                  if p.name.endswith(".md") and CODE.match(p.name.removesuffix(".md")))


def error_page(code: str) -> str | None:
    """The text of `code`'s page, or None when there is none (or `code` is malformed)."""
    if not CODE.match(code):
        return None
    page = _pages() / f"{code}.md"
    if not page.is_file():
        return None
    return page.read_text(encoding="utf-8")
