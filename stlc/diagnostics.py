"""One diagnostic type and one renderer, for every error `stlc` reports about user input.

What goes in: `Diagnostic` values produced by the parser, the checker, the schema loader and
the trace reader, plus the `Source` they point into.
What comes out: rustc-style text (`error[E0101]: ...`, `--> file:line:col`, the source line,
a caret span with a label, `help: ...`), JSON for tools, or GitHub Actions annotations.

Line numbers count `\\n` only: whoever reads a source normalises its line endings first
(`normalize_newlines`), so a lone `\\r`, `\\f`, `\\v`, `\\x85` or U+2028 never starts a line
here when the parser and the checker did not count one. Everything the text renderer prints
from user data (names inside messages, labels, paths, the quoted source line) goes through
`printable` first, so a name holding an ANSI escape or a newline cannot recolour the
terminal or forge a second diagnostic.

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
ColourChoice = Literal["auto", "always", "never"]


def normalize_newlines(text: str) -> str:
    """`text` with `\\r\\n` and lone `\\r` turned into `\\n`, the one line end spans count."""
    return text.replace("\r\n", "\n").replace("\r", "\n") if "\r" in text else text


_ESCAPES = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}


def printable(text: str) -> str:
    """`text` safe to print on a terminal: every non-printable character escaped.

    Control characters (ANSI `ESC` included), line and paragraph separators, format
    characters and unpaired surrogates become `\\n`, `\\t`, `\\x1b`, `\\u2028`, ...; printable
    text, spaces and non-ASCII letters are kept. A backslash is kept as it is, so names
    read back unchanged when nothing needed escaping.

    >>> printable("x\\nerror[E9999]: fake")
    'x\\\\nerror[E9999]: fake'
    >>> printable("\\x1b[31mred")
    '\\\\x1b[31mred'
    """
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else _escape(c) for c in text)


def _escape(c: str) -> str:
    if c in _ESCAPES:
        return _ESCAPES[c]
    n = ord(c)
    return f"\\x{n:02x}" if n < 0x100 else f"\\u{n:04x}" if n < 0x10000 else f"\\U{n:08x}"


def _shown_line(line: str) -> str:
    """A quoted source line with every non-printable character one space wide (so the
    carets under it stay aligned, as columns count characters)."""
    if line.isprintable():
        return line
    return "".join(c if c.isprintable() else " " if c.isspace() or c == "\t" else "\ufffd"
                   for c in line)


@dataclass(frozen=True, slots=True)
class Source:
    """A text that diagnostics point into, with the name to show for it.

    Examples:
        >>> import stlc
        >>> source = stlc.Source("a.stl", "spec s = x > 0\\n")
        >>> error = stlc.Diagnostic("E0101", "unknown signal `x`", stlc.Span(9, 10, 1, 10, 1, 11),
        ...                         label="not declared", path="a.stl")
        >>> print(stlc.render_text([error], [source]), end="")
        error[E0101]: unknown signal `x`
         --> a.stl:1:10
          |
        1 | spec s = x > 0
          |          ^ not declared
    """

    path: str
    text: str

    def __post_init__(self) -> None:
        # spans count `\n` only (see the module docstring), so the text they index must too
        object.__setattr__(self, "text", normalize_newlines(self.text))

    def line_text(self, line: int) -> str:
        """Line `line` (1-based) of the text, split on `\\n` only, as spans count lines."""
        lines = self.text.split("\n")
        return lines[line - 1] if 0 < line <= len(lines) else ""


@dataclass(frozen=True, slots=True)
class Fix:
    """A concrete replacement that a diagnostic's `help` suggests, for tools (the language
    server's quick fixes): the text under `span`, in the diagnostic's own file, becomes
    `text` (`""` deletes it; an empty span inserts). Renderers never show it: the `help`
    says the same in words."""

    span: Span
    text: str


@dataclass(frozen=True, slots=True)
class Diagnostic:
    """A located problem in the user's input.

    Examples:
        >>> import stlc
        >>> try:
        ...     stlc.parse("spec s = x >", "a.stl")
        ... except stlc.StlError as error:
        ...     (diagnostic,) = error.diagnostics
        >>> diagnostic.code, diagnostic.span.line, diagnostic.path
        ('E0004', 1, 'a.stl')
    """

    code: str
    message: str
    span: Span = NO_SPAN
    label: str = ""
    help: str = ""
    notes: tuple[str, ...] = ()
    severity: Severity = "error"
    path: str = ""
    """The file the span points into; filled in by whoever knows it (usually the loader)."""
    fixes: tuple[Fix, ...] = field(default=(), compare=False)
    """The replacements `help` suggests, each one alternative (most often one); not part of
    equality, nor of the text, JSON or GitHub output."""

    def at(self, path: str) -> Diagnostic:
        """This diagnostic, located in `path`."""
        return Diagnostic(
            self.code, self.message, self.span, self.label, self.help, self.notes,
            self.severity, path, self.fixes,
        )


class StlError(Exception):
    """Raised with every diagnostic of a failed pass; the CLI renders them and exits 1.

    Examples:
        >>> import stlc
        >>> try:
        ...     stlc.check(stlc.parse("signal x: float\\nspec s = always (y > 0 and z > 0)"))
        ... except stlc.StlError as error:
        ...     print([d.code for d in error.diagnostics])
        ['E0101', 'E0101']
    """

    def __init__(self, diagnostics: Sequence[Diagnostic], sources: Sequence[Source] = ()):
        self.diagnostics = tuple(diagnostics)
        self.sources = tuple(sources)
        super().__init__(  # one line per diagnostic, whatever the names hold
            "\n".join(f"{printable(d.path) or '<input>'}:{d.span.line}:{d.span.column}: "
                      f"error[{d.code}]: {printable(d.message)}" for d in self.diagnostics)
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


def use_colour(stream: IO[str], choice: ColourChoice = "auto") -> bool:
    """Whether to colour what goes to `stream`: the `--color` choice, else the environment.

    `always` and `never` win. With `auto`: on when `FORCE_COLOR` is set to anything but the
    empty string (https://force-color.org), else off when `NO_COLOR` is (https://no-color.org),
    else on exactly when `stream` is a terminal.

    Examples:
        >>> import io, stlc
        >>> stlc.use_colour(io.StringIO(), "always"), stlc.use_colour(io.StringIO(), "never")
        (True, False)
    """
    if choice != "auto":
        return choice == "always"
    if os.environ.get("FORCE_COLOR"):
        return True
    if os.environ.get("NO_COLOR"):
        return False
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except ValueError:  # a closed stream
        return False


def render_text(
    diagnostics: Iterable[Diagnostic], sources: Iterable[Source] = (), *, colour: bool = False
) -> str:
    """Render diagnostics as a compiler would print them.

    Examples:
        >>> import stlc
        >>> try:
        ...     stlc.parse("spec s = always (x > 0 && y > 0)", "a.stl")
        ... except stlc.StlError as error:
        ...     text = stlc.render_text(error.diagnostics, error.sources)
        >>> print(text.splitlines()[0])
        error[E0002]: `&&` is not an STL operator
    """
    by_path = {s.path: s for s in sources}
    style = _Style(colour)
    out: list[str] = []
    for d in diagnostics:
        message, help_text = printable(d.message), printable(d.help)
        notes = [printable(n) for n in d.notes]
        out.append(
            style(d.severity, f"{d.severity}[{printable(d.code)}]")
            + style("bold", f": {message}")
        )
        src = by_path.get(d.path)
        shown_path = printable(d.path) or "<input>"
        located = d.span.line > 0
        location = f"{shown_path}:{d.span.line}:{d.span.column}" if located else shown_path
        if src is not None and d.span.line > 0:
            line_no = str(d.span.line)
            pad = " " * len(line_no)
            line = _shown_line(src.line_text(d.span.line))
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
            label = f" {printable(d.label)}" if d.label else ""
            out.append(f"{pad} {style('blue', '|')} {style(d.severity, carets + label)}")
            if help_text or notes:
                out.append(f"{pad} {style('blue', '|')}")
            for note in notes:
                out.append(f"{pad} {style('blue', '=')} note: {note}")
            if help_text:
                out.append(f"{pad} {style('blue', '=')} {style('help', 'help')}: {help_text}")
        else:
            out.append(f" {style('blue', '-->')} {location}")
            for note in notes:
                out.append(f"  = note: {note}")
            if help_text:
                out.append(f"  = {style('help', 'help')}: {help_text}")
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


def render_github(diagnostics: Iterable[Diagnostic]) -> str:
    """Diagnostics as GitHub Actions workflow commands, one line each (`--format github`):

    `::error file=F,line=L,col=C,endLine=L2,endColumn=C2,title=E0101::message`

    Positions are 1-based, `endColumn` is just past the span as in the text output; the
    location keys a diagnostic has no span (or path) for are left out. The message is
    followed by the label and the help on lines of their own. Non-printable characters are
    escaped (`printable`), then `%`, CR and LF as the workflow-command format requires, and
    `,` and `:` too inside the properties, so a name from a file cannot end the annotation
    or start another command.

    >>> from stlc.ast import Span
    >>> print(render_github([Diagnostic("E0101", "unknown signal `y`", Span(9, 10, 2, 10, 2, 11),
    ...                                 path="a.stl")]), end="")
    ::error file=a.stl,line=2,col=10,endLine=2,endColumn=11,title=E0101::unknown signal `y`
    """
    lines = []
    for d in diagnostics:
        props: list[tuple[str, object]] = []
        if d.path:
            props.append(("file", d.path))
        if d.span.line > 0:
            props += [("line", d.span.line), ("col", d.span.column),
                      ("endLine", d.span.end_line), ("endColumn", d.span.end_column)]
        props.append(("title", d.code))
        body = [d.message]
        if d.label:
            body.append(f"{d.label}")
        body += [f"note: {n}" for n in d.notes]
        if d.help:
            body.append(f"help: {d.help}")
        kind = "warning" if d.severity == "warning" else "error"
        shown = ",".join(f"{k}={_github_property(str(v))}" for k, v in props)
        lines.append(f"::{kind} {shown}::" + "%0A".join(_github_data(b) for b in body) + "\n")
    return "".join(lines)


def _github_data(text: str) -> str:
    return printable(text).replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def _github_property(text: str) -> str:
    return _github_data(text).replace(":", "%3A").replace(",", "%2C")
