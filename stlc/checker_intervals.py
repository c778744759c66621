"""Intervals, from what the user wrote to integer steps: `[0, 5]`, `[0s, 2.5s]`, none at all.

What goes in: each temporal operator's `ast.Interval` (None when none is written), the file's
`SettledSchema` (its `dt` turns seconds into steps) and the `Report` (whose source gives each
bound's own span).
What comes out: `Interval(lo: int, hi: int | math.inf, seconds=False)`, an unwritten interval
being `[0, inf]`; or the interval as written, with E0301-E0307 reported, when it starts at
infinity, has a negative, inverted, fractional or too large bound, or is in seconds with no
`dt` (or not a whole number of steps of it).
In dense time (`dense=True`, `stlc.check(..., dense=True)`) it is
`Interval(lo_s: float, hi_s: float | math.inf, seconds=True)` instead: seconds as written, with
no `dt` needed, and steps times `dt` (E0309 when there is no `dt`).
"""

from __future__ import annotations

import math
from decimal import Decimal
from fractions import Fraction

from stlc import ast
from stlc.ast import Span
from stlc.checker_report import Report
from stlc.checker_report import as_written as _num
from stlc.checker_schema import SettledSchema
from stlc.operators import PAST, quoted

MAX_STEPS = 2**53
"""Largest finite interval bound, in steps: every count up to it is exact as a float (the IR's
window widths) and as a 64-bit integer (the compiled loops' shifts), even summed over nested
windows. About 2.9 million years at 100 Hz; anything longer is written `inf`."""


class Intervals:
    """Turns one file's intervals into steps, reporting what cannot be."""

    def __init__(self, settled: SettledSchema, report: Report, *, dense: bool = False) -> None:
        self.dense = dense
        """Resolve to seconds (`Interval(lo_s, hi_s, seconds=True)`) for dense time."""
        self.report = report
        self.error = report.error
        self.snippet = report.snippet
        self.source = report.source
        self.schema = settled.schema
        self.named = settled.named
        self.schema_failed = settled.failed

    def interval(self, interval: ast.Interval | None) -> ast.Interval:
        """The interval in integer steps (in dense time, in seconds); an unwritten interval
        is `[0, inf]`."""
        if interval is None:
            return ast.Interval(0.0, math.inf, True) if self.dense else ast.UNBOUNDED
        # float(): trees built by code may hold ints (`ast.UNBOUNDED` is `Interval(0, inf)`).
        lo, hi, span = float(interval.lo), float(interval.hi), interval.span
        lo_span, hi_span = self.bound_spans(interval)
        s = "s" if interval.seconds else ""
        written = f"[{_num(lo)}{s}, {_num(hi)}{s if math.isfinite(hi) else ''}]"
        if math.isinf(lo):
            self.error("E0306", f"interval `{written}` starts at infinity", lo_span,
                       label="lower bound is `inf`",
                       help=f"the lower bound must be a finite number: e.g. `[0, {_num(hi)}]`",
                       fixes=self.report.replace(span, f"[0, {_num(hi)}]"))
            return interval
        if lo < 0 or hi < 0:
            fixed = f"[{_num(max(lo, 0))}{s}, {_num(max(hi, 0))}{s if math.isfinite(hi) else ''}]"
            self.error("E0302", f"interval `{written}` has a negative bound",
                       lo_span if lo < 0 else hi_span,
                       label="bounds count steps from now and cannot be negative",
                       help=f"use `{fixed}`; past-time operators ({quoted(PAST)}) look backwards "
                            "with non-negative bounds", fixes=self.report.replace(span, fixed))
            return interval
        if lo > hi:
            self.error("E0301", f"interval `{written}` is inverted: {_num(lo)} > {_num(hi)}",
                       span, label="lower bound is above the upper bound",
                       help=f"write the smaller bound first: `[{_num(hi)}{s}, {_num(lo)}{s}]`",
                       fixes=self.report.swapped(span))
            return interval
        if interval.seconds:
            if self.dense:  # used as written: no `dt` needed
                return ast.Interval(lo, hi, True, span)
            return self.seconds(interval, written, (lo_span, hi_span))
        bad = [(b, where) for b, where in ((lo, lo_span), (hi, hi_span))
               if math.isfinite(b) and not b.is_integer()]
        for b, where in bad:
            self.error("E0303", f"interval bound `{_num(b)}` is not a whole number of steps",
                       where, label="steps must be integers",
                       help=f"use `{math.floor(b)}` or `{math.ceil(b)}`, or write seconds "
                            f"(`{_num(b)}s`) when the schema gives `dt`",
                       fixes=[*self.report.replace(where, str(math.floor(b))),
                              *self.report.replace(where, str(math.ceil(b)))]
                       if where != span else [])
        if bad:
            return interval
        huge = [(b, where) for b, where in ((lo, lo_span), (hi, hi_span))
                if math.isfinite(b) and b > MAX_STEPS]
        for b, where in huge:
            self.too_many_steps(f"`{self.snippet(where) or _num(b)}`", where, None)
        if huge:
            return interval
        if self.dense:
            return self.steps_to_seconds(interval, written, lo, hi)
        return ast.Interval(int(lo), int(hi) if math.isfinite(hi) else math.inf, False, span)

    def steps_to_seconds(self, interval: ast.Interval, written: str, lo: float,
                         hi: float) -> ast.Interval:
        """Dense time: a bound in steps is `steps * dt` seconds; E0309 without `dt` (a bound
        of 0 or `inf` means the same in both, so `[0, inf]` needs none)."""
        dt = self.schema.dt
        if dt is not None:
            return ast.Interval(lo * dt, hi * dt if math.isfinite(hi) else math.inf, True,
                                interval.span)
        if lo == 0 and hi in (0, math.inf):
            return ast.Interval(0.0, hi, True, interval.span)
        if not self.schema_failed:
            named = self.named is not None
            self.error("E0309", f"interval `{written}` counts steps, but "
                       + (f"schema `{self.schema.name}` gives no sampling period `dt`"
                          if named else "no sampling period `dt` is known")
                       + " to turn them into seconds", interval.span,
                       label="steps need `dt` in dense time",
                       help="write the interval in seconds, which need no `dt` (such as "
                            "`[0s, 2.5s]`)" + (
                           f", or add `dt = ...` (seconds per step) to schema "
                           f"`{self.schema.name}`" if named else ""))
        return interval

    def too_many_steps(self, bound: str, where: Span, steps: Fraction | None) -> None:
        label = ("more than 2**53 steps" if steps is None
                 else f"about {float(steps):.3g} steps" if steps < 1e300
                 else "over 1e300 steps")
        self.error("E0307", f"interval bound {bound} is too large", where, label=label,
                   help=f"a bound may be at most {MAX_STEPS:,} steps (2**53); for a window "
                        "that runs to the end of the trace write `inf`")

    def bound_spans(self, interval: ast.Interval) -> tuple[Span, Span]:
        """The spans of the two bounds, found in the source; the interval's own without it."""
        span = interval.span
        text = self.source.text[span.start : span.end] if self.source and span.line else ""
        if "\n" in text or text.count(",") != 1 or (text[:1], text[-1:]) != ("[", "]"):
            return span, span

        def part(start: int, end: int) -> Span:
            while start < end and text[start].isspace():
                start += 1
            while end > start and text[end - 1].isspace():
                end -= 1
            return Span(span.start + start, span.start + end, span.line, span.column + start,
                        span.line, span.column + end)

        comma = text.index(",")
        return part(1, comma), part(comma + 1, len(text) - 1)

    def seconds(self, interval: ast.Interval, written: str,
                spans: tuple[Span, Span]) -> ast.Interval:
        dt = self.schema.dt
        if dt is None:
            if self.schema_failed:
                return interval
            named = self.named is not None
            self.error("E0304", f"interval `{written}` is in seconds, but schema "
                       f"`{self.schema.name}` gives no sampling period `dt`"
                       if named else f"interval `{written}` is in seconds, but no sampling "
                       "period `dt` is known", interval.span,
                       label="seconds need `dt`",
                       help=f"add `dt = ...` (seconds per step) to schema `{self.schema.name}`, "
                            "or write the interval in steps" if named else
                            "name a schema that sets `dt` (`schema NAME`), or write the "
                            "interval in steps")
            return interval
        step = Fraction(repr(dt))
        bounds: list[float] = []
        for b, where in zip((float(interval.lo), float(interval.hi)), spans, strict=True):
            if math.isinf(b):
                bounds.append(math.inf)
                continue
            steps = Fraction(repr(b)) / step
            if steps > MAX_STEPS:
                written_bound = self.snippet(where) or f"{_num(b)}s"
                self.too_many_steps(f"`{written_bound}` (with `dt = {_num(dt)}s`)", where, steps)
                bounds.append(math.nan)
                continue
            if steps.denominator != 1:
                below, above = math.floor(steps), math.ceil(steps)
                self.error(
                    "E0305", f"`{_num(b)}s` is not a whole number of steps of "
                    f"`dt = {_num(dt)}s`", where,
                    label=f"{_num(b)}s is {_decimal(steps)} steps",
                    help=f"use `{_decimal(below * step)}s` ({_steps(below)}) or "
                         f"`{_decimal(above * step)}s` ({_steps(above)})",
                    fixes=[*self.report.replace(where, f"{_decimal(below * step)}s"),
                           *self.report.replace(where, f"{_decimal(above * step)}s")]
                    if where != interval.span else [])
                bounds.append(math.nan)
                continue
            bounds.append(int(steps))
        if any(math.isnan(b) for b in bounds):
            return interval
        lo, hi = bounds
        return ast.Interval(int(lo), hi, False, interval.span)


def _decimal(value: Fraction | int) -> str:
    """An exact decimal for a fraction whose denominator divides a power of ten, else ~3 places."""
    frac = Fraction(value)
    text = format(Decimal(frac.numerator) / Decimal(frac.denominator), "f")
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    if Fraction(text) != frac:
        return f"{float(frac):.3g}"
    return text


def _steps(n: int) -> str:
    return f"{n} step" if n == 1 else f"{n} steps"
