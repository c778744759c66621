"""A naive dense-time robustness evaluator written straight from docs/semantics.md ("Dense
time"), for tests only; it shares no code with the engines (`stlc/dense*.py`).

What goes in: a resolved formula (`stlc.ast` nodes), one trace as `columns` (name -> T floats)
with each signal's type in `kinds` (name -> "float" | "bool"), the T strictly increasing sample
times `time`, `bounds` (an interval -> its (lo, hi) in seconds, hi may be inf) and the
interpolation, "constant" or "linear".
What comes out: rho(formula, t_k) at every sample time, a (T,) float64 array.

How: every sub-formula's robustness is an explicit function on the whole domain
D = [t_0, t_end], a `Pieces`: breakpoints p_0 = t_0 < ... < p_m = t_end, the value at each
breakpoint, and on each open gap (p_i, p_i+1) an affine function given by its two one-sided
limits. Times are exact rationals (`Fraction`), so windows [t + a, t + b] are compared exactly.
Values are floats under constant interpolation (the discrete-time IEEE arithmetic, applied
pointwise: nothing is interpolated) and exact rationals under linear interpolation (with
+-inf and NaN as floats), so the only rounding there is the final conversion to float.

Each operator is its definition, evaluated at one time t by brute force over the pieces
(`window_at`, `until_at`, `since_at`), then tabulated into a `Pieces` over a set of
breakpoints that contains every point where the result can stop being affine. That set is
the one thing argued rather than transcribed (see `_temporal`); `_tabulate` checks the
argument on every gap (three interior values must be collinear) and fails loudly otherwise.
O(n^2) and worse: meant for traces of a dozen samples.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from itertools import pairwise
from typing import Literal, TypeAlias

import numpy as np

from stlc import ast

INF = math.inf
NAN = math.nan
Value: TypeAlias = Fraction | float
"""A robustness value: a float (constant interpolation, or +-inf / NaN), or an exact
rational (a finite value under linear interpolation)."""
Time: TypeAlias = Fraction
Bounds: TypeAlias = Callable[[ast.Interval], tuple[float, float]]
Interpolation: TypeAlias = Literal["constant", "linear"]


def isnan(v: Value) -> bool:
    return isinstance(v, float) and v != v


def finite(v: Value) -> bool:
    return isinstance(v, Fraction) or math.isfinite(v)


def nmin(values: Iterable[Value]) -> Value:
    """min with NaN propagation; +inf for no values (an empty inf)."""
    out: Value = INF
    for v in values:
        if isnan(v):
            return NAN
        out = min(out, v)
    return out


def nmax(values: Iterable[Value]) -> Value:
    """max with NaN propagation; -inf for no values (an empty sup)."""
    out: Value = -INF
    for v in values:
        if isnan(v):
            return NAN
        out = max(out, v)
    return out


def between(left: Value, right: Value, frac: Fraction) -> Value:
    """The affine function from `left` (frac 0) to `right` (frac 1) at `frac` in [0, 1]."""
    if isnan(left) or isnan(right):
        return NAN
    if left == right:
        return left
    if frac == 0:
        return left
    if frac == 1:
        return right
    if not (finite(left) and finite(right)):
        raise AssertionError(f"reference: no affine function from {left} to {right}")
    return left + frac * (right - left)


def crossing(d_left: Value, d_right: Value) -> Fraction | None:
    """Where (as a fraction of the gap) an affine difference going from d_left to d_right
    changes sign strictly inside the gap; None when it does not."""
    if not (finite(d_left) and finite(d_right)):
        return None
    if (d_left < 0 < d_right) or (d_right < 0 < d_left):
        return Fraction(d_left) / (Fraction(d_left) - Fraction(d_right))
    return None


@dataclass(frozen=True)
class Pieces:
    """A function on D: `at[i]` at `times[i]`; on (times[i], times[i+1]) the affine function
    from `gaps[i][0]` (the limit at times[i] from the right) to `gaps[i][1]` (the limit at
    times[i+1] from the left)."""

    times: tuple[Time, ...]
    at: tuple[Value, ...]
    gaps: tuple[tuple[Value, Value], ...]

    def gap_of(self, lo: Time, hi: Time) -> int:
        """The gap whose closure holds [lo, hi] (lo < hi, no breakpoint strictly between)."""
        i = bisect.bisect_right(self.times, lo) - 1
        assert 0 <= i < len(self.gaps) and hi <= self.times[i + 1], (lo, hi)
        return i

    def on(self, lo: Time, hi: Time) -> tuple[Value, Value]:
        """The affine piece holding (lo, hi), evaluated at lo and hi (as limits)."""
        i = self.gap_of(lo, hi)
        u, v = self.times[i], self.times[i + 1]
        left, right = self.gaps[i]
        return between(left, right, (lo - u) / (v - u)), between(left, right, (hi - u) / (v - u))

    def __call__(self, s: Time) -> Value:
        """The value at s in D."""
        i = bisect.bisect_left(self.times, s)
        if i < len(self.times) and self.times[i] == s:
            return self.at[i]
        u, v = self.times[i - 1], self.times[i]
        left, right = self.gaps[i - 1]
        return between(left, right, (s - u) / (v - u))


def refine(f: Pieces, times: Sequence[Time]) -> Pieces:
    """The same function over more breakpoints (`times` sorted, a superset of f.times)."""
    return Pieces(tuple(times), tuple(f(s) for s in times),
                  tuple(f.on(c, d) for c, d in pairwise(times)))


def lift(op: Callable[..., Value], operands: Sequence[Pieces], *, kinks: bool = False) -> Pieces:
    """`op` applied pointwise: at every breakpoint of every operand, and to the limits on each
    gap. With `kinks` (min, max, abs), the points inside a gap where two operands cross (one
    operand: where it crosses 0) become breakpoints first, so that op of the limits is op of
    the functions on the whole gap. Without (+, -, negation, scaling: affine of affine), op
    of the limits is op of the functions; for a product or quotient of two non-constant
    signals it is, by definition, the interpolant through the values at the breakpoints."""
    times = sorted(set().union(*(f.times for f in operands)))
    fs = [refine(f, times) for f in operands]
    if kinks:
        extra: set[Time] = set()
        for i, (c, d) in enumerate(pairwise(times)):
            pairs = [(f.gaps[i], (0, 0)) for f in fs] if len(fs) == 1 else \
                [(f.gaps[i], g.gaps[i]) for j, f in enumerate(fs) for g in fs[j + 1:]]
            for (l1, r1), (l2, r2) in pairs:
                if finite(l1) and finite(r1) and finite(l2) and finite(r2):
                    frac = crossing(l1 - l2, r1 - r2)
                    if frac is not None:
                        extra.add(c + frac * (d - c))
        times = sorted(set(times) | extra)
        fs = [refine(f, times) for f in fs]
    return Pieces(tuple(times), tuple(op(*(f.at[k] for f in fs)) for k in range(len(times))),
                  tuple((op(*(f.gaps[k][0] for f in fs)), op(*(f.gaps[k][1] for f in fs)))
                        for k in range(len(times) - 1)))


def _tabulate(times: Sequence[Time], rho_at: Callable[[Time], Value]) -> Pieces:
    """The function `rho_at`, known to be affine on each gap of `times`, as Pieces: its value
    at each breakpoint, and on each gap the affine function through its values at a quarter,
    half and three quarters of the gap (checked collinear), extended to the gap's ends."""
    gaps = []
    for c, d in pairwise(times):
        q = (d - c) / 4
        v1, v2, v3 = rho_at(c + q), rho_at(c + 2 * q), rho_at(c + 3 * q)
        if isnan(v1) or isnan(v2) or isnan(v3):
            gaps.append((NAN, NAN))
        elif v1 == v2 == v3:
            gaps.append((v1, v1))
        else:
            if not (finite(v1) and finite(v2) and finite(v3) and v2 - v1 == v3 - v2):
                raise AssertionError(f"reference: not affine on ({c}, {d}): {v1}, {v2}, {v3}")
            gaps.append((v1 - (v2 - v1), v3 + (v3 - v2)))
    return _simplify(Pieces(tuple(times), tuple(rho_at(s) for s in times), tuple(gaps)))


def _simplify(f: Pieces) -> Pieces:
    """Drop the interior breakpoints across which f is one affine function (same function,
    fewer pieces, so nested operators stay small)."""
    times, at, gaps = [f.times[0]], [f.at[0]], list(f.gaps[:1])
    for i in range(1, len(f.times) - 1):
        (l1, r1), (l2, r2) = gaps[-1], f.gaps[i]
        u, p, v = times[-1], f.times[i], f.times[i + 1]
        same = not isnan(f.at[i]) and r1 == f.at[i] == l2 and (
            (l1 == r1 and l2 == r2) or (
                isinstance(l1, Fraction) and isinstance(r1, Fraction)
                and isinstance(r2, Fraction) and isinstance(l2, Fraction)
                and (r1 - l1) / (p - u) == (r2 - l2) / (v - p)))
        if same:
            gaps[-1] = (l1, r2)
        else:
            times.append(p)
            at.append(f.at[i])
            gaps.append(f.gaps[i])
    if len(f.times) > 1:
        times.append(f.times[-1])
        at.append(f.at[-1])
    return Pieces(tuple(times), tuple(at), tuple(gaps))


# --------------------------------------------------------------------------------------------
# The temporal operators at one time t, each its definition over the pieces
# --------------------------------------------------------------------------------------------


def window_at(f: Pieces, lo: Value, hi: Value, lattice: str) -> Value:
    """inf (lattice "min") or sup ("max") of f over [lo, hi] ∩ D: over the pieces meeting the
    window, each piece's inf on the intersection (a point: its value; an open gap: its affine
    function at the two ends of the intersection's closure). Empty: +inf / -inf."""
    values: list[Value] = [v for p, v in zip(f.times, f.at, strict=True) if lo <= p <= hi]
    for u, v in zip(f.times, f.times[1:], strict=False):
        start, end = max(u, lo), min(v, hi)
        if start < end:
            values.extend(f.on(start, end))  # type: ignore[arg-type]
        elif start == end and u < start < v:
            values.append(f(start))  # type: ignore[arg-type]
    return nmin(values) if lattice == "min" else nmax(values)


def _best_on_gap(pl: Value, pr: Value, gl: Value, gr: Value, cap: Value) -> list[Value]:
    """Candidates for sup over an open gap of min(psi, phi, cap) with psi, phi affine (limits
    pl..pr, gl..gr): a concave function, so its sup is at an end or where psi and phi cross."""
    out = [nmin([pl, gl, cap]), nmin([pr, gr, cap])]
    if finite(pl) and finite(pr) and finite(gl) and finite(gr):
        frac = crossing(pl - gl, pr - gr)
        if frac is not None:
            out.append(nmin([between(pl, pr, frac), cap]))
    return out


def until_at(phi: Pieces, psi: Pieces, t: Time, lo: Value, hi: Value) -> Value:
    """sup over t' in [lo, hi] ∩ D of min(psi(t'), inf over [t, t') of phi): walk t' from t to
    t_end over points and open gaps, with `inner` = inf of phi over [t, t') so far."""
    cuts = {s for s in (t, lo, hi) if finite(s) and t <= s <= phi.times[-1]}
    walk = sorted({s for s in phi.times + psi.times if s >= t} | cuts)
    inner: Value = INF
    best: list[Value] = []
    for k, q in enumerate(walk):
        if lo <= q <= hi:
            best.append(nmin([psi(q), inner]))  # inner range [t, q)
        inner = nmin([inner, phi(q)])  # now over [t, q]
        if k + 1 < len(walk):
            r = walk[k + 1]
            (gl, gr), (pl, pr) = phi.on(q, r), psi.on(q, r)
            if lo <= q and r <= hi:  # for t' in (q, r): inner = min(inner, gl, phi(t'))
                best += _best_on_gap(pl, pr, gl, gr, nmin([inner, gl]))
            inner = nmin([inner, gl, gr])  # over [t, r)
    return nmax(best)


def since_at(phi: Pieces, psi: Pieces, t: Time, lo: Value, hi: Value) -> Value:
    """sup over t' in [lo, hi] ∩ D of min(psi(t'), inf over (t', t] of phi): walk t' from t
    back to t_0, with `inner` = inf of phi over (t', t] so far."""
    cuts = {s for s in (t, lo, hi) if finite(s) and phi.times[0] <= s <= t}
    walk = sorted({s for s in phi.times + psi.times if s <= t} | cuts, reverse=True)
    inner: Value = INF
    best: list[Value] = []
    for k, q in enumerate(walk):
        if lo <= q <= hi:
            best.append(nmin([psi(q), inner]))  # inner range (q, t]
        inner = nmin([inner, phi(q)])  # now over [q, t]
        if k + 1 < len(walk):
            r = walk[k + 1]
            (gl, gr), (pl, pr) = phi.on(r, q), psi.on(r, q)
            if lo <= r and q <= hi:  # for t' in (r, q): inner = min(inner, gr, phi(t'))
                best += _best_on_gap(pl, pr, gl, gr, nmin([inner, gr]))
            inner = nmin([inner, gl, gr])  # over (r, t]
    return nmax(best)


def _temporal(operands: Sequence[Pieces], shifts: Sequence[Value],
              rho_at: Callable[[Time], Value]) -> Pieces:
    """The robustness signal t -> rho_at(t) of a temporal operator whose definition at t reads
    its operands at the moving points t + s (s in `shifts`) and over fixed pieces between.

    Breakpoints: (1) every p - s for p a breakpoint of an operand: between two of those, each
    moving point stays inside one gap of each operand, so which pieces the definition reads
    is fixed; (2) inside such a gap, the value is a max/min of the operands' affine functions
    at the moving points ("terms", affine in t) and of constants (the operands' values and
    limits at every breakpoint of any operand, and their values where two operands cross),
    or switches between such expressions
    exactly where a term meets a constant; so it is affine between the points where two terms,
    or a term and a constant, are equal. Those are added too; `_tabulate` checks the result."""
    t0, end = operands[0].times[0], operands[0].times[-1]
    moves = [Fraction(s) for s in shifts if finite(s)]
    cuts = sorted({p - s for f in operands for p in f.times for s in moves
                   if t0 <= p - s <= end} | {t0, end})
    common = sorted(set().union(*(f.times for f in operands)))
    refined = [refine(f, common) for f in operands]
    constants = sorted({v for f in refined for v in (*f.at, *(x for g in f.gaps for x in g))
                        if finite(v)} | _crossing_values(refined))
    extra: set[Time] = set()
    for c, d in pairwise(cuts):
        terms = [f.on(c + s, d + s) for f in operands for s in moves
                 if c + s >= t0 and d + s <= end]
        terms = [(vc, vd) for vc, vd in terms if vc != vd and finite(vc) and finite(vd)]
        for k, (vc, vd) in enumerate(terms):
            for wc, wd in terms[k + 1:]:
                frac = crossing(vc - wc, vd - wd)
                if frac is not None:
                    extra.add(c + frac * (d - c))
            low, high = min(vc, vd), max(vc, vd)
            for konst in constants[bisect.bisect_right(constants, low):
                                   bisect.bisect_left(constants, high)]:
                extra.add(c + (d - c) * (vc - konst) / (vc - vd))
    return _tabulate(sorted(set(cuts) | extra), rho_at)


def _crossing_values(operands: Sequence[Pieces]) -> set[Value]:
    """The values where two operands' affine pieces cross inside a common gap (the operands
    over the same breakpoints)."""
    if len(operands) < 2:
        return set()
    a, b = operands
    out: set[Value] = set()
    for (l1, r1), (l2, r2) in zip(a.gaps, b.gaps, strict=True):
        if finite(l1) and finite(r1) and finite(l2) and finite(r2):
            frac = crossing(l1 - l2, r1 - r2)
            if frac is not None:
                out.add(between(l1, r1, frac))
    return out


# --------------------------------------------------------------------------------------------
# The formula, node by node
# --------------------------------------------------------------------------------------------


def _divide(x: Value, y: Value) -> Value:
    if y == 0:  # IEEE division, as numpy does it (a rational 0 counts as +0)
        if x == 0 or isnan(x):
            return NAN
        return math.copysign(INF, x) * math.copysign(1.0, y)
    return x / y


ARITH: dict[str, Callable[[Value, Value], Value]] = {
    "+": lambda x, y: x + y, "-": lambda x, y: x - y, "*": lambda x, y: x * y, "/": _divide}


class _Evaluator:
    def __init__(self, columns: Mapping[str, Sequence[float]], kinds: Mapping[str, str],
                 time: Sequence[float], bounds: Bounds, interpolation: Interpolation) -> None:
        if interpolation not in ("constant", "linear"):
            raise ValueError(f"interpolation must be 'constant' or 'linear', not {interpolation!r}")
        self.columns, self.kinds, self.bounds = columns, kinds, bounds
        self.linear = interpolation == "linear"
        self.times = tuple(Fraction(float(t)) for t in time)
        assert self.times and all(a < b for a, b in pairwise(self.times))

    def number(self, v: float) -> Value:
        """A value as this interpolation's arithmetic holds it."""
        v = float(v)
        return Fraction(v) if self.linear and math.isfinite(v) else v

    def exact(self, v: Value) -> Value:
        return Fraction(v) if self.linear and isinstance(v, float) and math.isfinite(v) else v

    def constant(self, v: Value) -> Pieces:
        n = len(self.times)
        return Pieces(self.times, (v,) * n, ((v, v),) * (n - 1))

    def samples(self, name: str) -> Pieces:
        xs = [self.number(x) for x in self.columns[name]]
        if self.kinds[name] == "bool":  # always sample-and-hold, +inf true, -inf false
            xs = [x if isnan(x) else (INF if x != 0 else -INF) for x in xs]
            return Pieces(self.times, tuple(xs), tuple((x, x) for x in xs[:-1]))
        if self.linear:
            return Pieces(self.times, tuple(xs), tuple(pairwise(xs)))
        return Pieces(self.times, tuple(xs), tuple((x, x) for x in xs[:-1]))

    def arith(self, node: ast.Node) -> Pieces:
        match node:
            case ast.Num(value=v):
                return self.constant(self.number(v))
            case ast.Name(id=name):
                return self.samples(name)
            case ast.Neg(operand=o):
                return lift(lambda x: -x, [self.arith(o)])
            case ast.BinOp(op=op, left=a, right=b):
                fn = ARITH[op]
                return lift(lambda x, y: self.exact(fn(x, y)), [self.arith(a), self.arith(b)])
            case ast.Call(func="abs", args=(a,)):
                return lift(abs, [self.arith(a)], kinks=True)
            case ast.Call(func="min", args=args):
                return lift(lambda *xs: nmin(xs), [self.arith(a) for a in args], kinks=True)
            case ast.Call(func="max", args=args):
                return lift(lambda *xs: nmax(xs), [self.arith(a) for a in args], kinks=True)
        raise AssertionError(f"not arithmetic: {node}")

    def seconds(self, interval: ast.Interval | None) -> tuple[Value, Value]:
        lo, hi = (0.0, INF) if interval is None else self.bounds(interval)
        return (Fraction(lo) if math.isfinite(lo) else lo), (
            Fraction(hi) if math.isfinite(hi) else hi)

    def rho(self, node: ast.Node) -> Pieces:
        match node:
            case ast.BoolConst(value=v):
                return self.constant(INF if v else -INF)
            case ast.Name(id=name):
                return self.samples(name)
            case ast.Compare(op="<" | "<=", left=a, right=b):
                return lift(lambda x, y: x - y, [self.arith(b), self.arith(a)])
            case ast.Compare(op=">" | ">=", left=a, right=b):
                return lift(lambda x, y: x - y, [self.arith(a), self.arith(b)])
            case ast.Not(operand=o):
                return _negate(self.rho(o))
            case ast.And(left=a, right=b):
                return _conj(self.rho(a), self.rho(b))
            case ast.Or(left=a, right=b):
                return _disj(self.rho(a), self.rho(b))
            case ast.Implies(left=a, right=b):
                return _disj(_negate(self.rho(a)), self.rho(b))
            case ast.Iff(left=a, right=b):
                x, y = self.rho(a), self.rho(b)
                return _conj(_disj(_negate(x), y), _disj(_negate(y), x))
            case ast.Temporal(op=op, interval=i, operand=o):
                if op.interval == "none":
                    raise ValueError(f"`{op.keyword}` has no meaning in dense time")
                return self.unary(op.direction, op.lattice, i, self.rho(o))
            case ast.BinaryTemporal(op=op, interval=i, left=a, right=b):
                return self.binary(op.direction, op.lattice, i, self.rho(a), self.rho(b))
        raise AssertionError(f"not a formula: {node}")

    def unary(self, direction: str | None, lattice: str | None, interval: ast.Interval | None,
              f: Pieces) -> Pieces:
        a, b = self.seconds(interval)
        assert lattice is not None
        if direction == "future":  # G, F: over [t + a, t + b] ∩ D
            return _temporal([f], [a, b], lambda t: window_at(f, t + a, t + b, lattice))
        return _temporal([f], [-a, -b], lambda t: window_at(f, t - b, t - a, lattice))

    def binary(self, direction: str | None, lattice: str | None, interval: ast.Interval | None,
               phi: Pieces, psi: Pieces) -> Pieces:
        a, b = self.seconds(interval)
        if direction == "future" and lattice == "max":  # until
            return _temporal([phi, psi], [0, a, b],
                             lambda t: until_at(phi, psi, t, t + a, t + b))
        if direction == "future" and lattice == "min":  # release = not ((not f) U (not g))
            nphi, npsi = _negate(phi), _negate(psi)
            return _negate(_temporal([nphi, npsi], [0, a, b],
                                     lambda t: until_at(nphi, npsi, t, t + a, t + b)))
        assert direction == "past" and lattice == "max"  # since
        return _temporal([phi, psi], [0, -a, -b],
                         lambda t: since_at(phi, psi, t, t - b, t - a))


def _negate(f: Pieces) -> Pieces:
    return lift(lambda x: -x, [f])


def _conj(f: Pieces, g: Pieces) -> Pieces:
    return _simplify(lift(lambda x, y: nmin([x, y]), [f, g], kinks=True))


def _disj(f: Pieces, g: Pieces) -> Pieces:
    return _simplify(lift(lambda x, y: nmax([x, y]), [f, g], kinks=True))


def pieces(formula: ast.Node, columns: Mapping[str, Sequence[float]], kinds: Mapping[str, str],
           time: Sequence[float], bounds: Bounds,
           interpolation: Interpolation = "constant") -> Pieces:
    """rho(formula, t) for every t in D, as Pieces (exact times, exact values if linear)."""
    return _Evaluator(columns, kinds, time, bounds, interpolation).rho(formula)


def evaluate(formula: ast.Node, columns: Mapping[str, Sequence[float]], kinds: Mapping[str, str],
             time: Sequence[float], bounds: Bounds,
             interpolation: Interpolation = "constant") -> np.ndarray:
    """rho(formula, t_k) at every sample time t_k, (T,) float64."""
    f = pieces(formula, columns, kinds, time, bounds, interpolation)
    return np.array([float(f(Fraction(float(t)))) for t in time], dtype=np.float64)


def step_bounds(dt: float) -> Bounds:
    """`bounds` for intervals in steps (k steps = k * dt seconds) or already in seconds."""
    def convert(interval: ast.Interval) -> tuple[float, float]:
        if interval.seconds:
            return float(interval.lo), float(interval.hi)
        return float(interval.lo) * dt, float(interval.hi) * dt
    return convert


def seconds_bounds(interval: ast.Interval) -> tuple[float, float]:
    """`bounds` for intervals whose bounds are seconds as written."""
    return float(interval.lo), float(interval.hi)
