"""How a help line names a page of the documentation, so that it is right where it is read.

What goes in: a guide page's name (`"schemas"`, for `docs/schemas.md`).
What comes out: `doc_page(name)`, the text a help line says: `docs/schemas.md` in a checkout
(where that file is: the repository's own paths, which the goldens hold); in an installed
wheel, which has no `docs/` folder, the published page under `DOCS_URL` once the project has
one, else `the stlc documentation's `schemas` page` (no repository path that is not there).
Whether this is a checkout is decided once, at import: the `docs/` folder beside the package.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["CHECKOUT", "DOCS_URL", "doc_page"]

DOCS_URL: str | None = None
"""The published documentation's root URL, once the project has a public home;
None until then (issue 28: no invented URL), when an installed wheel names the page only."""

_DOCS = Path(__file__).resolve().parent.parent / "docs"
CHECKOUT: bool = (_DOCS / "schemas.md").is_file()
"""Whether stlc runs from a checkout (its `docs/` folder beside the package)."""


def doc_page(name: str, *, checkout: bool | None = None) -> str:
    """The page `docs/NAME.md` as a help line names it (see the module docstring)::

        >>> doc_page("schemas", checkout=True)
        'docs/schemas.md'
        >>> doc_page("schemas", checkout=False)
        "the stlc documentation's `schemas` page"
    """
    if CHECKOUT if checkout is None else checkout:
        return f"docs/{name}.md"
    if DOCS_URL:
        return f"{DOCS_URL.rstrip('/')}/{name}/"
    return f"the stlc documentation's `{name}` page"
