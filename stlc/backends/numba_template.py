"""The template engine of the numba loops' generated source: named holes, indented blocks, and
the per-lane and renamed copies of statements that the loops repeat.

What goes in: a template (Python source text with `{name}` holes, written from column 0) and
what fills each hole. A hole inside a line takes a string or a number. A hole that is a line
of its own takes a block, a list of statements: each statement (which may span lines, as
`"if bad0:\\n    VH_MIN_NAN(...)"` does) goes in indented as the hole is, and an empty block
leaves no line. What comes out: the lines of source (`render`), which fill a block of an
enclosing template in turn, or the text of a module (`source`).

Every hole must be filled and every fill must have its hole (a typo fails right away, not in the
compiled loop). Templates hold no braces besides their holes: the loops' source has none.

Who uses it: the t = 0 loop (`stlc.backends.numba_backend.fused_source`), the tiled
whole-signal loop (`stlc.backends.numba_signal.signal_source`) and the staged one
(`stlc.backends.numba_staged.staged_source`). Each states its templates and what fills them;
what they share is here: the kernel's head (`HEAD`: the infinities and NaN of the trace's
dtype, then the constants, `constants`), the trace rows' loop of the whole-signal loops
(`ROWS`, `row_reads`), the lanes of the t = 0 loop (`lanes`) and the renamed copies of
statements computed at another step (`suffixed`).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

Fill = str | int | Sequence[str]
"""What fills a hole: text or a number inside a line, a list of statements for a block."""

_HOLE = re.compile(r"\{(\w+)\}")


def render(template: str, **holes: Fill) -> list[str]:
    """The lines of `template` with its holes filled (module docstring)."""
    used: set[str] = set()

    def fill(match: re.Match[str]) -> str:
        used.add(match[1])
        value = holes[match[1]]
        if not isinstance(value, str | int):
            raise TypeError(f"block hole {{{match[1]}}} inside a line")
        return str(value)

    lines: list[str] = []
    for line in template.splitlines():
        whole = _HOLE.fullmatch(line.lstrip())
        if whole is not None and not isinstance(holes[whole[1]], str | int):
            used.add(whole[1])
            lines += block(holes[whole[1]], line[: len(line) - len(line.lstrip())])
        else:
            lines.append(_HOLE.sub(fill, line))
    if used != holes.keys():
        raise TypeError(f"fills without a hole: {sorted(holes.keys() - used)}")
    return lines


def block(statements: Fill, indent: str) -> list[str]:
    """`statements` as lines, each indented by `indent` (a statement may span lines)."""
    assert not isinstance(statements, str | int)
    return [indent + part for statement in statements for part in statement.split("\n")]


def source(lines: Iterable[str]) -> str:
    """The text of a module made of `lines`."""
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# What the loops share
# --------------------------------------------------------------------------------------------

HEAD = """\
def {entry}({params}):
    PINF = k[0]
    NINF = k[1]
    NAN = k[2]
    {body}
"""
"""Every loop's head: `k` holds +inf, -inf and NaN in the trace's dtype, then the constants."""

ROWS = """\
rows = {shape}[0]
T = {shape}[1]
TU = U(T)
S = {stride}
{constants}
for b in range(rows):
    {row}
    {body}
"""
"""The whole-signal loops, after `HEAD`: one trace row at a time (`row_reads`)."""


def constants(count: int) -> list[str]:
    """The plan's constants, read from `k` before the loops (hoisted: no reloads)."""
    return [f"c{i} = k[{i + 3}]" for i in range(count)]


def row_reads(by_column: bool, n_signals: int) -> list[str]:
    """Trace row `b`: one array a column (`by_column`), else the row's steps flattened."""
    if by_column:
        return [f"x{j} = tr[{j}][b]" for j in range(n_signals)]
    return ["flat = tr[b].reshape(-1)"]


def trace_shape(by_column: bool) -> str:
    """Where the loops read `(B, T)`: the first column's array, or the trace's own shape."""
    return "tr[0].shape" if by_column else "tr.shape"


def lanes(statements: Iterable[str], count: int, row: str = "b") -> list[str]:
    """Each statement copied for every lane, lane after lane: `@` is the lane's suffix (`_0`,
    `_1`, ...) and `ROW` its trace index (`b`, `b + 1`, ...)."""
    return [statement.replace("@", f"_{lane}").replace("ROW", f"{row} + {lane}" if lane else row)
            for statement in statements for lane in range(count)]


_NAMES = {letters: re.compile(rf"\b([{letters}])(\d+)\b") for letters in ("v", "vw")}
_STEP = re.compile(r"\br\b")


def suffixed(statement: str, suffix: str, *, names: str = "vw", step: str = "r") -> str:
    """`statement` computed as a copy of itself: the plan values it names (`v3`, and `w0` where
    `names` is "vw") suffixed with `suffix`, and the step it reads at, `r`, renamed `step`."""
    statement = _NAMES[names].sub(lambda m: m[0] + suffix, statement)
    return statement if step == "r" else _STEP.sub(step, statement)


__all__ = ["HEAD", "ROWS", "Fill", "block", "constants", "lanes", "render", "row_reads",
           "source", "suffixed", "trace_shape"]
