"""What the checker's passes share: the diagnostics they collect and the words they quote.

What goes in: the `Source` the file was parsed from (None for a tree built by code), then each
pass's diagnostics as it finds them (`error`), and a schema file's own (`extend`).
What comes out: `raise_if_any` raises one `StlError` carrying every diagnostic, a schema file's
problems first (they explain what follows) and then the file's in source order; `snippet`,
`listing` and `as_written` word the messages.

No pass raises on its own: each reports and goes on, so one run finds every error.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from stlc.ast import NO_SPAN, Span
from stlc.diagnostics import Diagnostic, Fix, Source, StlError


class Report:
    """The diagnostics of one `check`, and the source they point into."""

    def __init__(self, source: Source | None) -> None:
        self.source = source
        self.path = source.path if source is not None else ""
        self.diagnostics: list[Diagnostic] = []
        self.sources: list[Source] = [source] if source is not None else []

    def error(
        self, code: str, message: str, span: Span = NO_SPAN, label: str = "", help: str = "",
        notes: Sequence[str] = (), fixes: Sequence[Fix] = (),
    ) -> None:
        self.diagnostics.append(Diagnostic(code, message, span, label, help, tuple(notes),
                                           path=self.path, fixes=tuple(fixes)))

    def extend(self, exc: StlError) -> None:
        """Take another file's diagnostics (a schema's), with the text they quote."""
        self.diagnostics.extend(exc.diagnostics)
        self.sources.extend(exc.sources)

    def snippet(self, span: Span, limit: int = 40) -> str | None:
        """The source text under `span` when it is short and on one line."""
        if self.source is None or span.line == 0:
            return None
        text = self.source.text[span.start : span.end]
        if "\n" in text or len(text) > limit:
            return None
        return text

    def replace(self, span: Span, text: str) -> list[Fix]:
        """The fix that writes `text` over `span`, when the span is in the source."""
        return [Fix(span, text)] if self.source is not None and span.line else []

    def swapped(self, span: Span) -> list[Fix]:
        """The fix that swaps the two bounds of the `[a, b]` under `span`, as written."""
        text = self.snippet(span, limit=200)
        if text is None or text.count(",") != 1 or (text[:1], text[-1:]) != ("[", "]"):
            return []
        lo, hi = (part.strip() for part in text[1:-1].split(","))
        return [Fix(span, f"[{hi}, {lo}]")]

    def raise_if_any(self) -> None:
        if self.diagnostics:
            ours = self.path

            def position(d: Diagnostic) -> tuple[int, float]:
                # Schema-file problems first (they explain what follows), then source order.
                return (d.path == ours, d.span.start if d.span.line else math.inf)

            raise StlError(sorted(self.diagnostics, key=position), self.sources)


def listing(names: Sequence[str], limit: int = 10) -> str:
    shown = ", ".join(f"`{n}`" for n in names[:limit])
    more = f" and {len(names) - limit} more" if len(names) > limit else ""
    return f"{shown}{more}" if names else "no signals"


def as_written(value: float) -> str:
    """A number as the user would write it: `5`, `2.5`, `inf`."""
    value = float(value)
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value.is_integer() and abs(value) < 1e16:
        return str(int(value))
    return repr(value)
