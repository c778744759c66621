"""Requirement mining: the tightest parameter values every trace satisfies (`stlc.mine`).

What goes in: a checked parametric `Spec` (`Spec.params`, each with its polarity) and traces:
each an array `(T, S)` with its columns in the schema's order or a mapping `name -> (T,)`;
traces may differ in length. For dense time, each trace's sample times (`time=`, seconds) and
an interpolation.
What comes out: a `Mined`: for one parameter, its tightest value (`values`) and the trace that
sets it; for several, `front`, points on the boundary of the validity domain (each the
tightest value of the last parameter with the others held at a grid of their ranges, as
S-TaLiRo's Pareto mining). "Tightest" is the value where satisfaction (robustness >= 0 on
every trace) starts: the smallest value of a parameter robustness rises with (`x < p`,
`eventually[0, tau]`), the largest of one it falls with (`x > p`, `always[0, tau]`).
`NoValue` is raised when no value in the range works, naming the trace that rules them out.

How, exactly and fast: robustness is monotone in each parameter (the checker's polarity),
so `R(v) = min over traces of rho(trace, v)` is monotone and it is enough to find where it
crosses 0. A value parameter is a constant column of one kernel (`stlc.params.as_signals`),
so each evaluation is one batch over all traces; R is piecewise linear in it, so a secant
step on a bracket lands on the root once the bracket is inside one linear piece, with
bisection as the fallback; the result is certified by evaluation: `R(value) >= 0` and
`R` one float away (or 1e-9 of the range away) below 0. A time parameter is a whole number of
steps: bisection over the integers, one kernel per value tried. In dense time a time
parameter is a real number of seconds: with signals joined by straight lines robustness is
piecewise linear in it too (the secant search); with sample-and-hold ones it is piecewise
constant: bisection to 1e-9 of the range, then the exact bound among the differences of two
sample times.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stlc.kernel import Kernel
from stlc.params import ParamError, as_signals, bind
from stlc.program import Param, Spec

__all__ = ["Mined", "NoValue", "mine"]

TOLERANCE = 1e-9
"""How close a mined value parameter is to the exact one, relative to its range's width."""
FRONT_POINTS = 11
"""Points per parameter on the grid a Pareto front is mined over (the last one is exact)."""


class NoValue(ValueError):
    """No value of the parameters' ranges makes every trace satisfy the spec.

    Examples:
        >>> import numpy as np, stlc
        >>> program = stlc.check(stlc.parse(
        ...     "signal x: float\\nparam p in [0, 1]\\nspec low = always (x < p)"))
        >>> try:
        ...     stlc.mine(program.spec("low"), [np.array([[0.5], [2.5]])])
        ... except stlc.NoValue as error:
        ...     print(error.param.name, error.value, error.robustness)
        p 1.0 -1.5
    """

    def __init__(self, message: str, trace: int, param: Param, value: float,
                 robustness: float) -> None:
        super().__init__(message)
        self.trace = trace
        """The index of the trace that rules out every value."""
        self.param = param
        self.value = value
        """The loosest value of `param`, which still fails on that trace."""
        self.robustness = robustness
        """That trace's robustness there."""


@dataclass(frozen=True, slots=True)
class Mined:
    """What `mine` found (see the module docstring).

    Examples:
        >>> import numpy as np, stlc
        >>> program = stlc.check(stlc.parse(
        ...     "signal x: float\\nparam p in [0, 10]\\nspec low = always (x < p)"))
        >>> mined = stlc.mine(program.spec("low"), [np.array([[0.5], [2.5]])])
        >>> mined.values, mined.robustness
        ({'p': 2.5}, 0.0)
    """

    spec: Spec
    values: dict[str, float]
    """One parameter: its tightest value. Several: the front's point at the grid's start."""
    polarity: dict[str, int]
    tightest: int | None
    """The index of the trace that sets the value (the one that fails just beyond it); None
    when the value is the tight end of the range, which every trace satisfies."""
    robustness: float
    """min over the traces of the robustness at `values` (>= 0)."""
    front: list[dict[str, float]] = field(default_factory=list)
    """Several parameters: the boundary of the validity domain, a point per grid setting."""
    evaluations: int = 0
    """How many times every trace was evaluated."""


def mine(spec: Spec, traces: Sequence[Any], *, time: Sequence[Any] | None = None,
         interpolation: str | None = None, points: int = FRONT_POINTS) -> Mined:
    """The tightest values of `spec`'s parameters that every trace satisfies.

    >>> import numpy as np, stlc
    >>> program = stlc.check(stlc.parse("signal x: float\\nparam p in [0, 10]\\n"
    ...                                 "spec s = always (x < p)"))
    >>> stlc.mine(program.spec("s"), [np.array([[1.0], [3.5], [2.0]])]).values
    {'p': 3.5}
    """
    if not spec.params:
        raise ParamError(f"spec `{spec.name}` has no parameters to mine: declare one with "
                         "`param NAME in [LO, HI]` and use it in the spec")
    if not traces:
        raise ParamError("mining needs at least one trace")
    if time is not None and len(time) != len(traces):
        raise ParamError(f"{len(time)} time arrays for {len(traces)} traces")
    evaluate = _Evaluator(spec, traces, time, interpolation)
    # the parameter mined exactly: the last value parameter (the others on a grid), else the
    # last one
    values = [p for p in spec.params if p.kind == "value"]
    last = values[-1] if values else spec.params[-1]
    grid = tuple(p for p in spec.params if p is not last)
    polarity: dict[str, int] = {p.name: p.polarity for p in spec.params}
    if not grid:
        value, trace, rho = _tightest(evaluate, {}, last)
        return Mined(spec, {last.name: value}, polarity, trace if trace >= 0 else None, rho,
                     evaluations=evaluate.count)
    front: list[dict[str, float]] = []
    first: tuple[dict[str, float], int, float] | None = None
    blocked: NoValue | None = None
    for setting in itertools.product(*(_grid(p, points) for p in grid)):
        fixed = dict(zip((p.name for p in grid), setting, strict=True))
        try:
            value, trace, rho = _tightest(evaluate, fixed, last)
        except NoValue as exc:
            blocked = blocked or exc
            continue
        point = {**fixed, last.name: value}
        front.append(point)
        first = first or (point, trace, rho)
    if first is None:
        assert blocked is not None
        raise blocked
    return Mined(spec, first[0], polarity, first[1] if first[1] >= 0 else None, first[2], front,
                 evaluate.count)


def _grid(param: Param, points: int) -> list[float]:
    """`points` values over the range, ends included; whole steps for a time in steps."""
    values = np.linspace(param.lo, param.hi, max(points, 2))
    if param.kind == "time" and not param.seconds:
        return sorted({float(round(v)) for v in values})
    return [float(v) for v in values]


# --------------------------------------------------------------------------------------------
# Evaluating every trace at a setting
# --------------------------------------------------------------------------------------------


class _Evaluator:
    """min over the traces of the robustness at t = 0, and the trace that has it, for a
    setting of the parameters; traces of one length are one batch."""

    def __init__(self, spec: Spec, traces: Sequence[Any], time: Sequence[Any] | None,
                 interpolation: str | None) -> None:
        self.spec = spec
        self.dense = time is not None
        self.interpolation = interpolation
        names = spec.schema.names
        columns = [_columns(trace, names) for trace in traces]
        lengths = [_length(c, i) for i, c in enumerate(columns)]
        self.groups: list[tuple[np.ndarray, dict[str, np.ndarray], Any]] = []
        if self.dense:
            assert time is not None
            for i, c in enumerate(columns):
                self.groups.append((np.array([i]), {n: v[None] for n, v in c.items()},
                                    np.asarray(time[i], dtype=np.float64)))
        else:
            for length in sorted(set(lengths)):
                where = np.flatnonzero(np.asarray(lengths) == length)
                batch = {n: np.stack([columns[i][n] for i in where]) for n in columns[0]}
                self.groups.append((where, batch, None))
        self.kernels: dict[tuple[tuple[str, float], ...], Callable[..., Any]] = {}
        self.count = 0

    def rho(self, fixed: Mapping[str, float], free: str | None = None,
            value: float = 0.0) -> tuple[float, int]:
        """(min over traces of rho, the trace index having it) at `fixed`, with the value
        parameter `free` (if any) at `value` as a kernel column."""
        kernel = self._kernel(fixed, free)
        self.count += 1
        worst, which = math.inf, -1
        with np.errstate(all="ignore"):
            for where, batch, times in self.groups:
                inputs = dict(batch)
                if free is not None:
                    shape = next(iter(batch.values())).shape
                    inputs[free] = np.broadcast_to(np.float64(value), shape)
                out = np.asarray(kernel(inputs) if times is None else
                                 kernel(inputs, times, self.interpolation), dtype=np.float64)
                out = np.where(np.isnan(out), -math.inf, out)  # NaN never satisfies
                k = int(np.argmin(out))
                if which < 0 or out[k] < worst:
                    worst, which = float(out[k]), int(where[k])
        return worst, which

    def _kernel(self, fixed: Mapping[str, float], free: str | None) -> Callable[..., Any]:
        key = (*sorted(fixed.items()), ("", 0.0) if free is None else (free, math.nan))
        kernel = self.kernels.get(key)
        if kernel is None:
            spec = bind(self.spec, fixed)
            if free is not None:
                spec = as_signals(spec, [free])
            kernel = Kernel(spec, "numpy")
            self.kernels[key] = kernel
        return kernel


def _columns(trace: Any, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    if hasattr(trace, "keys"):
        return {n: np.asarray(trace[n], dtype=np.float64) for n in names if n in trace}
    array = np.asarray(trace, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != len(names):
        raise ParamError(f"a trace needs shape (T, {len(names)}) with the columns "
                         f"{', '.join(names)}, not {array.shape}")
    return {n: array[:, i] for i, n in enumerate(names)}


def _length(columns: Mapping[str, np.ndarray], index: int) -> int:
    lengths = {v.shape for v in columns.values()}
    if len(lengths) != 1 or len(next(iter(lengths))) != 1 or next(iter(lengths))[0] == 0:
        raise ParamError(f"trace {index}: every column needs the same length T >= 1, 1-D "
                         f"(got shapes {sorted(lengths)})")
    return int(next(iter(lengths))[0])


# --------------------------------------------------------------------------------------------
# One parameter, exactly
# --------------------------------------------------------------------------------------------


def _tightest(evaluate: _Evaluator, fixed: Mapping[str, float],
              param: Param) -> tuple[float, int, float]:
    """(the tightest value of `param` with the others at `fixed`, the trace that sets it,
    the robustness there)."""
    # `good` is the end of the range where robustness is highest, `bad` the other one
    good, bad = (param.hi, param.lo) if param.polarity > 0 else (param.lo, param.hi)
    if param.kind == "value":
        def at(v: float) -> tuple[float, int]:
            return evaluate.rho(fixed, param.name, v)
    else:
        def at(v: float) -> tuple[float, int]:
            return evaluate.rho({**fixed, param.name: v})
    rho_good, trace = at(good)
    if not rho_good >= 0:
        setting = "".join(f", `{n}` = {_shown(v)}" for n, v in fixed.items())
        raise NoValue(f"no value of `{param.name}` in [{_shown(param.lo)}, "
                      f"{_shown(param.hi)}]{' ' + param.unit if param.unit else ''}{setting} "
                      f"satisfies trace {trace}: its robustness is {rho_good!r} even at "
                      f"`{param.name}` = {_shown(good)}", trace, param, good, rho_good)
    rho_bad, bad_trace = at(bad)
    if rho_bad >= 0:  # the end of the range holds everywhere: no trace sets the value
        return bad, -1, rho_bad
    if param.kind == "time" and not evaluate.dense:
        return _integers(at, good, bad, rho_good, bad_trace)
    if param.kind == "time" and evaluate.interpolation != "linear":
        return _seconds(evaluate, at, good, bad, rho_good, rho_bad, bad_trace)
    # a value, or a time in seconds over straight lines: piecewise linear in either
    return _secant(at, good, bad, rho_good, rho_bad, bad_trace, param)


def _integers(at: Callable[[float], tuple[float, int]], good: float, bad: float,
              rho_good: float, trace: int) -> tuple[float, int, float]:
    """Bisection over whole steps: `good` satisfies, `bad` does not."""
    while abs(good - bad) > 1:
        middle = float(math.floor((good + bad) / 2))
        rho, which = at(middle)
        if rho >= 0:
            good, rho_good = middle, rho
        else:
            bad, trace = middle, which
    return good, trace, rho_good


def _secant(at: Callable[[float], tuple[float, int]], good: float, bad: float,
            rho_good: float, rho_bad: float, trace: int,
            param: Param) -> tuple[float, int, float]:
    """The crossing of a monotone piecewise-linear R, kept in the bracket [bad, good]: a
    secant step through the last two points evaluated (on one linear piece it lands on the
    root), bisection when it leaves the bracket or two steps did not halve it; once the
    bracket is `TOLERANCE` of the range wide, a few secant steps through its ends polish the
    value down to the float where R crosses."""
    width = TOLERANCE * max(param.hi - param.lo, 0.0)
    last = [(bad, rho_bad), (good, rho_good)]
    checkpoint, steps, halve, polish, edged = abs(good - bad), 0, False, 0, False
    while np.nextafter(bad, good) != good and polish < 3:
        if abs(good - bad) <= width:
            polish += 1
            last = [(bad, rho_bad), (good, rho_good)]
        (p0, r0), (p1, r1) = last
        guess = p1 - r1 * (p1 - p0) / (r1 - r0) if math.isfinite(r0 + r1) and r1 != r0 \
            else math.nan
        if not halve and not edged and math.isfinite(guess) \
                and not min(bad, good) < guess < max(bad, good):
            # the line crosses at (or past) an end of the bracket: one float inside it
            end = bad if abs(guess - bad) <= abs(guess - good) else good
            guess, edged = float(np.nextafter(end, good if end == bad else bad)), True
        elif halve or not min(bad, good) < guess < max(bad, good):
            if polish:
                break
            guess, edged = bad + (good - bad) / 2, False
        else:
            edged = False
        rho, which = at(guess)
        if rho == 0:  # on the root, or on a flat piece at 0: test the float below it
            below = float(np.nextafter(guess, bad))
            rho_below, which_below = at(below)
            if rho_below < 0:
                return guess, which_below, rho
        if rho >= 0:
            good, rho_good = guess, rho
        else:
            bad, rho_bad, trace = guess, rho, which
        last = [last[1], (guess, rho)]
        steps += 1
        halve = False
        if steps % 2 == 0:
            halve = abs(good - bad) > checkpoint / 2
            checkpoint = abs(good - bad)
    return good, trace, rho_good


def _seconds(evaluate: _Evaluator, at: Callable[[float], tuple[float, int]], good: float,
             bad: float, rho_good: float, rho_bad: float,
             trace: int) -> tuple[float, int, float]:
    """A time parameter in dense time: bisection to `TOLERANCE` of the range, then with
    sample-and-hold signals the exact bound: the candidate (a difference of two sample times
    of the trace that fails) in the bracket nearest the failing end that satisfies."""
    width = TOLERANCE * abs(good - bad)
    while abs(good - bad) > width:
        middle = bad + (good - bad) / 2
        rho, which = at(middle)
        if rho >= 0:
            good, rho_good = middle, rho
        else:
            bad, trace = middle, which
    if evaluate.interpolation == "linear":
        return good, trace, rho_good
    times = evaluate.groups[trace][2]
    low, high = min(good, bad) - width, max(good, bad) + width
    first = np.searchsorted(times, times + low, side="left")
    last = np.searchsorted(times, times + high, side="right")
    candidates = np.unique(np.concatenate(
        [times[a:b] - t for a, b, t in zip(first, last, times, strict=True) if b > a]
        or [np.empty(0)]))
    order = candidates if good > bad else candidates[::-1]
    for value in order:
        rho, _ = at(float(value))
        if rho >= 0:
            return float(value), trace, rho
    return good, trace, rho_good


def _shown(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else repr(float(value))
