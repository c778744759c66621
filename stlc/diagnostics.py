"""One diagnostic type and one renderer, for every error `stlc` reports about user input.

What goes in: `Diagnostic` values produced by the parser, the checker, the schema loader and
the trace reader, plus the `Source` they point into.
What comes out: rustc-style text (`error[E0101]: ...`, `--> file:line:col`, the source line,
a caret span with a label, `help: ...`) or JSON for tools.

Conventions for messages: lowercase, no trailing period, names in backticks, the smallest
span, one diagnostic per cause, a concrete `help`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import IO, Any, Literal

from stlc.ast import NO_SPAN, Span

Severity = Literal["error", "warning"]


@dataclass(frozen=True, slots=True)
class Source:
    """A text that diagnostics point into, with the name to show for it."""

    path: str
    text: str

    def line_text(self, line: int) -> str:
        lines = self.text.splitlines()
        return lines[line - 1] if 0 < line <= len(lines) else ""


@dataclass(frozen=True, slots=True)
class Diagnostic:
    """A located problem in the user's input."""

    code: str
    message: str
    span: Span = NO_SPAN
    label: str = ""
    help: str = ""
    notes: tuple[str, ...] = ()
    severity: Severity = "error"
    path: str = ""
    """The file the span points into; filled in by whoever knows it (usually the loader)."""

    def at(self, path: str) -> Diagnostic:
        """This diagnostic, located in `path`."""
        return Diagnostic(
            self.code, self.message, self.span, self.label, self.help, self.notes,
            self.severity, path,
        )


class StlError(Exception):
    """Raised with every diagnostic of a failed pass; the CLI renders them and exits 1."""

    def __init__(self, diagnostics: Sequence[Diagnostic], sources: Sequence[Source] = ()):
        self.diagnostics = tuple(diagnostics)
        self.sources = tuple(sources)
        super().__init__(
            "\n".join(f"{d.path or '<input>'}:{d.span.line}:{d.span.column}: "
                      f"error[{d.code}]: {d.message}" for d in self.diagnostics)
        )


@dataclass
class _Style:
    enabled: bool
    codes: dict[str, str] = field(default_factory=lambda: {
        "error": "\x1b[1;31m", "warning": "\x1b[1;33m", "bold": "\x1b[1m",
        "blue": "\x1b[1;34m", "help": "\x1b[1;36m", "reset": "\x1b[0m",
    })

    def __call__(self, kind: str, text: str) -> str:
        if not self.enabled:
            return text
        return f"{self.codes[kind]}{text}{self.codes['reset']}"


def use_colour(stream: IO[str]) -> bool:
    """Colour only on a terminal, and never when `NO_COLOR` is set (https://no-color.org)."""
    if os.environ.get("NO_COLOR"):
        return False
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def render_text(
    diagnostics: Iterable[Diagnostic], sources: Iterable[Source] = (), *, colour: bool = False
) -> str:
    """Render diagnostics as a compiler would print them."""
    by_path = {s.path: s for s in sources}
    style = _Style(colour)
    out: list[str] = []
    for d in diagnostics:
        out.append(
            style(d.severity, f"{d.severity}[{d.code}]") + style("bold", f": {d.message}")
        )
        src = by_path.get(d.path)
        if d.span.line > 0:
            location = f"{d.path or '<input>'}:{d.span.line}:{d.span.column}"
        else:
            location = d.path or "<input>"
        if src is not None and d.span.line > 0:
            line_no = str(d.span.line)
            pad = " " * len(line_no)
            line = src.line_text(d.span.line).expandtabs(1)
            start = d.span.column - 1
            if d.span.end_line == d.span.line:
                width = max(1, d.span.end_column - d.span.column)
            else:
                width = max(1, len(line) - start)
            line, start, width = _window(line, start, width)
            out.append(f"{pad}{style('blue', '-->')} {location}")
            out.append(f"{pad} {style('blue', '|')}")
            out.append(f"{style('blue', line_no)} {style('blue', '|')} {line}")
            carets = " " * start + "^" * width
            label = f" {d.label}" if d.label else ""
            out.append(f"{pad} {style('blue', '|')} {style(d.severity, carets + label)}")
            if d.help or d.notes:
                out.append(f"{pad} {style('blue', '|')}")
            for note in d.notes:
                out.append(f"{pad} {style('blue', '=')} note: {note}")
            if d.help:
                out.append(f"{pad} {style('blue', '=')} {style('help', 'help')}: {d.help}")
        else:
            out.append(f" {style('blue', '-->')} {location}")
            for note in d.notes:
                out.append(f"  = note: {note}")
            if d.help:
                out.append(f"  = {style('help', 'help')}: {d.help}")
        out.append("")
    return "\n".join(out)


MAX_SHOWN = 120
"""Longest source excerpt shown under a diagnostic; longer lines are cut around the span."""


def _window(line: str, start: int, width: int) -> tuple[str, int, int]:
    """Cut a long source line to at most about `MAX_SHOWN` characters around the span."""
    if len(line) <= MAX_SHOWN:
        return line, start, width
    width = min(width, MAX_SHOWN // 2)
    left = max(0, start - MAX_SHOWN // 4)
    right = min(len(line), left + MAX_SHOWN)
    prefix = "..." if left > 0 else ""
    suffix = "..." if right < len(line) else ""
    return prefix + line[left:right] + suffix, start - left + len(prefix), width


def to_json(d: Diagnostic) -> dict[str, Any]:
    """A diagnostic as plain JSON data (what `--format json` prints, one list per run)."""
    return {
        "severity": d.severity,
        "code": d.code,
        "message": d.message,
        "path": d.path,
        "span": {
            "start": d.span.start, "end": d.span.end,
            "line": d.span.line, "column": d.span.column,
            "end_line": d.span.end_line, "end_column": d.span.end_column,
        },
        "label": d.label,
        "help": d.help,
        "notes": list(d.notes),
    }


def render_json(diagnostics: Iterable[Diagnostic]) -> str:
    return json.dumps([to_json(d) for d in diagnostics], indent=2)
