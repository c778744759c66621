"""Units, as far as the checker knows them: enough to catch `x < 12 deg` with `x` in metres.

What goes in: the `Dim` of each side of `+ - min max` or a comparison (from a literal written
with `deg`/`rad`, or from a signal's `unit` in the schema), and the `Report`.
What comes out: the `Dim` of the result (`mix`, `scale`), and E0204 where an angle literal
meets a signal measured in degrees or in a unit that is not an angle. Only angle literals are
checked: schema units are free text (`"100 m"`, `"m/s per step"`), so two signals are never
compared with each other.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from stlc.ast import NO_SPAN, Span
from stlc.checker_report import Report
from stlc.diagnostics import Fix
from stlc.schema import Signal

_ANGLE_UNITS = {"rad": "rad", "radian": "rad", "radians": "rad",
                "deg": "deg", "degree": "deg", "degrees": "deg", "°": "deg"}


@dataclass(frozen=True, slots=True)
class Dim:
    """What is known of a number's unit: enough to catch `x < 12 deg` with `x` in metres.

    `angle` is a literal written with `deg`/`rad` (converted to radians); `rad`, `deg` and
    `other` are signals measured in radians, degrees or anything else.
    """

    kind: Literal["angle", "rad", "deg", "other"]
    who: str
    unit: str = ""
    span: Span = NO_SPAN


def signal_dim(signal: Signal, span: Span) -> Dim | None:
    unit = signal.unit.strip()
    if not unit:
        return None
    kind = _ANGLE_UNITS.get(unit.lower(), "other")
    return Dim("rad" if kind == "rad" else "deg" if kind == "deg" else "other",
               f"`{signal.name}`", unit, span)


def scale(a: Dim | None, b: Dim | None) -> Dim | None:
    """The unit of `a * b` or `a / b`: kept when one side is a plain number, else unknown."""
    if a is None or b is None:
        return a or b
    return None


def mix(report: Report, schema: str, a: Dim | None, b: Dim | None, op: str) -> Dim | None:
    """The unit of `a op b` for + - min max and comparisons; E0204 on an angle mismatch
    (`schema` names the schema the signal's unit comes from).

    Only angle literals are checked against signals: schema units are free text
    (`"100 m"`, `"m/s per step"`), so two signals are never compared with each other.
    """
    if a is None or b is None:
        return a or b
    if a.kind != "angle":
        a, b = b, a
    if a.kind != "angle":
        return b
    if b.kind in ("angle", "rad"):
        return b
    # `a` is an angle literal; `b` a signal measured in degrees or in a non-angle unit.
    fixes = _without_unit(report, a.span)
    if b.kind == "deg":
        report.error("E0204", f"{a.who} is converted to radians, but {b.who} is measured in "
                     "degrees", a.span, label="an angle, converted to radians",
                     help=f"write the number of degrees without a unit (compare {b.who} "
                          "with a plain number)", fixes=fixes)
    else:
        report.error("E0204", f"{a.who} is an angle, but {b.who} is measured in `{b.unit}`",
                     a.span, label=f"an angle, used with `{op}`",
                     notes=[f"{b.who} has unit `{b.unit}` in schema `{schema}`"],
                     help=f"write the bound in `{b.unit}`, without `deg` or `rad`", fixes=fixes)
    return None


def _without_unit(report: Report, span: Span) -> list[Fix]:
    """The fix that drops the unit of the literal under `span` (`12 deg` -> `12`)."""
    m = re.fullmatch(r"(.*?)\s*(?:deg|rad)", report.snippet(span) or "")
    return report.replace(span, m[1]) if m else []
