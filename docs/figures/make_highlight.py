"""Draw `docs/figures/highlight.png`: a spec as the Pygments lexer (`stlc.highlight`) colours it.

What goes in: the first `stl` example of `docs/language.md` (so the picture shows the file
the language reference opens with, every kind of token in it), and Pygments with Pillow
(`ImageFormatter`) and the DejaVu Sans Mono font.
What comes out: `docs/figures/highlight.png` (or `-o PATH`), replaced in one step through
`stlc.files.publish`.

    .venv/bin/python docs/figures/make_highlight.py
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from pygments import highlight
from pygments.formatters import ImageFormatter

from stlc.files import publish
from stlc.highlight import StlLexer

ROOT = Path(__file__).resolve().parents[2]
FONT = "DejaVu Sans Mono"


def first_stl_example(markdown: str) -> str:
    """The text of the first ```stl fenced block of `markdown`."""
    m = re.search(r"^```stl\n(.*?)^```", markdown, flags=re.S | re.M)
    if m is None:
        raise SystemExit("docs/language.md has no ```stl block")
    return m.group(1)


def render(source: str) -> bytes:
    formatter = ImageFormatter(font_name=FONT, font_size=16, line_numbers=False,
                               image_pad=14, line_pad=4, style="default")
    png: bytes = highlight(source, StlLexer(), formatter)
    return png


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", type=Path, default=ROOT / "docs/figures/highlight.png")
    args = parser.parse_args()
    source = first_stl_example((ROOT / "docs" / "language.md").read_text(encoding="utf-8"))
    png = render(source)
    publish(args.output, lambda tmp: tmp.write_bytes(png), overwrite=True)
    print(f"wrote {args.output} ({len(png)} bytes, {source.count(chr(10))} lines)")


if __name__ == "__main__":
    main()
