"""Dense-time agreement with each peer (issue 23): rtamt's dense-time offline monitor, argus
and reelay, on small random irregular traces, against `stlc.dense` and against a small exact
evaluator written here for constant interpolation (`Held`, transcribing the issue's
definitions; docs/semantics.md "Dense time").

Equal (|difference| <= 1e-12, the traces hold values and times on a dyadic grid so that
every sum t + a is exact and the jumps that fall exactly on a window's edge, where
definitions part, are exercised) wherever the peer's documented semantics match. Every
disagreement is a test of its own that pins what the peer computes instead, with its cause:

- rtamt: G/F (bounded and not), nesting and the boolean connectives equal. Its dense `until`
  takes the inner range closed ([t, t'], the non-strict until), unlike stlc and unlike its
  own discrete monitor: at a jump exactly at the witness it is negative where the strict
  until is positive, nickovic/rtamt#210. It does equal the exact non-strict until
  (stlc's `f U[a,b] (f and g)`) on these traces.
- argus 0.1.4: a bounded `always`/`eventually`/`until` ignores its upper bound (it computes
  `[a, inf]`; a bug, no issue filed upstream that we found); its `until` is the non-strict
  one. Unbounded operators equal, both interpolations.
- reelay 25.0.0 (constant only, past time; the adapter monitors bounded future G/F with
  delay as H/O): its historically/once and the delayed G/F, nested and with the boolean
  connectives, equal the definition and stlc.dense at every sample it answers (t + delay <=
  t_end). Differences: its `since` asks phi only from the change after the witness piece
  (unbounded, the discrete since over the samples; >= the dense since); it reports output
  changes only from an implicit 0, one update late (the adapter compensates); a `[0:0]`
  window is read as `[0:]` (a bug; the adapter avoids writing one). `until` and future
  windows to infinity are refused (Unsupported), and so is linear interpolation.
- metric-temporal-logic 0.4.1 is not compared: it pins `attrs < 23`, which would downgrade
  the language server's dependencies in the shared environment (its known dense bugs,
  mvcisback/py-metric-temporal-logic#215, #217 and #107, are not checked here).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from stlc import ast, operators
from stlc.parser import parse_formula

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks import bench_dense, dense_peers

PEERS = {p.name: p for p in dense_peers.DENSE_PEERS}
TOL = 1e-12
HAVE_DENSE = importlib.util.find_spec("stlc.dense") is not None


def needs(module: str) -> pytest.MarkDecorator:
    found = importlib.util.find_spec(module) is not None
    return pytest.mark.skipif(not found, reason=f"{module} is not installed")


needs_dense = pytest.mark.skipif(not HAVE_DENSE, reason="stlc.dense has not landed yet")


# --------------------------------------------------------------------------------------------
# An exact evaluator for constant interpolation (small traces only; quadratic and worse)
# --------------------------------------------------------------------------------------------


class Held:
    """rho(phi, t) for every t in D = [t_0, t_end] under sample-and-hold, by the definitions.

    Every robustness signal here is piecewise constant and right-continuous, with its pieces
    starting at `breaks(node)`; an inf or sup over a closed window [lo, hi] is the extremum of
    the values at lo and at every piece start in (lo, hi]. `strict=False` gives the
    non-strict until (inner range [t, t'], argus's and rtamt's)."""

    def __init__(self, times: np.ndarray, columns: dict[str, np.ndarray],
                 strict: bool = True) -> None:
        self.t = [float(v) for v in times]
        self.cols = columns
        self.strict = strict
        self.t0, self.end = self.t[0], self.t[-1]

    def _clip(self, points: set[float]) -> tuple[float, ...]:
        return tuple(sorted({p for p in points if self.t0 <= p <= self.end} | {self.t0}))

    @cache  # noqa: B019 - one evaluator per small trace, discarded with it
    def breaks(self, node: ast.Node) -> tuple[float, ...]:
        if isinstance(node, ast.Name | ast.Num):
            return tuple(self.t)
        if isinstance(node, ast.Temporal | ast.BinaryTemporal):
            lo, hi = dense_peers.seconds(node)
            inner = set().union(*(self.breaks(c) for c in ast.children(node)))
            shifted = {p - lo for p in inner} | {p - hi for p in inner if not math.isinf(hi)}
            return self._clip(shifted | inner)
        return self._clip(set().union(*(self.breaks(c) for c in ast.children(node))))

    def _starts(self, node: ast.Node, lo: float, hi: float) -> list[float]:
        return [lo] + [p for p in self.breaks(node) if lo < p <= hi]

    @cache  # noqa: B019
    def rho(self, node: ast.Node, t: float) -> float:
        match node:
            case ast.Num(value=v):
                return float(v)
            case ast.Name(id=name):
                k = max(0, int(np.searchsorted(self.t, t, side="right")) - 1)
                return float(self.cols[name][k])
            case ast.BinOp(op="+", left=a, right=b):
                return self.rho(a, t) + self.rho(b, t)
            case ast.BinOp(op="-", left=a, right=b):
                return self.rho(a, t) - self.rho(b, t)
            case ast.Compare(op=op, left=a, right=b):
                diff = self.rho(a, t) - self.rho(b, t)
                return -diff if op in ("<", "<=") else diff
            case ast.Not(operand=o):
                return -self.rho(o, t)
            case ast.And(left=a, right=b):
                return min(self.rho(a, t), self.rho(b, t))
            case ast.Or(left=a, right=b):
                return max(self.rho(a, t), self.rho(b, t))
            case ast.Temporal(op=op, operand=o):
                lo, hi = dense_peers.seconds(node)
                lo, hi = t + lo, min(t + hi, self.end)
                if lo > self.end:
                    return math.inf if op == operators.ALWAYS else -math.inf
                vals = [self.rho(o, s) for s in self._starts(o, lo, hi)]
                return min(vals) if op == operators.ALWAYS else max(vals)
            case ast.BinaryTemporal(left=f, right=g):
                lo, hi = dense_peers.seconds(node)
                lo, hi = t + lo, min(t + hi, self.end)
                best = -math.inf
                if lo > self.end:
                    return best
                for w in self._starts(g, lo, hi) + [p for p in self.breaks(f) if lo < p <= hi]:
                    inner = [self.rho(f, s) for s in self._starts(f, t, w) if s < w]
                    if not self.strict:
                        inner.append(self.rho(f, w))
                    best = max(best, min(self.rho(g, w), min(inner, default=math.inf)))
                return best
        raise NotImplementedError(type(node).__name__)

    def signal(self, node: ast.Node) -> np.ndarray:
        return np.array([self.rho(node, t) for t in self.t])


def dyadic_trace(seed: int, n: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Irregular times with gaps k/8 s (k = 1..6) from t_0 = 0, values in quarters."""
    rng = np.random.default_rng(seed)
    times = np.concatenate([[0.0], np.cumsum(rng.integers(1, 7, n - 1) / 8.0)])
    values = rng.integers(-8, 9, (n, 2)) / 4.0
    return values, times


def held(values: np.ndarray, times: np.ndarray, strict: bool = True) -> Held:
    return Held(times, {"x": values[:, 0], "y": values[:, 1]}, strict)


def reach(node: ast.Node) -> float:
    """The largest sum of lower bounds along a path: past `t_end - reach`, some window of the
    formula lies wholly after the trace end (empty: +-inf by the definition)."""
    own = dense_peers.seconds(node)[0] if isinstance(node, ast.Temporal | ast.BinaryTemporal) else 0
    return own + max((reach(c) for c in ast.children(node)), default=0.0)


def inside(text: str, times: np.ndarray) -> np.ndarray:
    """The samples whose every window meets the trace."""
    return np.asarray(times + reach(parse_formula(text)) <= times[-1])


def peer_signal(peer: str, text: str, values: np.ndarray, times: np.ndarray,
                interpolation: str = "constant") -> np.ndarray:
    run = PEERS[peer].prepare(parse_formula(text), ["x", "y"], values, times, interpolation)
    return run.values(run.run())


def stlc_signal(text: str, values: np.ndarray, times: np.ndarray,
                interpolation: str = "constant") -> np.ndarray:
    from stlc import dense  # type: ignore[attr-defined]

    spec = bench_dense.dense_spec(text)
    data = {"x": values[:, 0], "y": values[:, 1]}
    return np.asarray(dense.signal(spec, data, times, interpolation=interpolation))


SHARED = [  # what rtamt and stlc define alike (constant interpolation)
    "G[0s, 0.5s](x > 0)",
    "F[0.25s, 1s](x > 0.5)",
    "G[0s, 0.75s](F[0s, 0.375s](x > 0))",
    "F[0s, 1s](x > 0 and not (y > 0.25))",
    "G(x > -1 or y < 0)",
    "F(x > 1)",
]
UNTIL = ["(x > 0) until[0s, 1s] (y > 0)", "(x > 0) until[0.25s, 1s] (y > 0)",
         "(x > 0) until (y > 0)"]
NONSTRICT = {  # each until in UNTIL as stlc writes the non-strict one
    UNTIL[0]: "(x > 0) until[0s, 1s] ((x > 0) and (y > 0))",
    UNTIL[1]: "(x > 0) until[0.25s, 1s] ((x > 0) and (y > 0))",
    UNTIL[2]: "(x > 0) until ((x > 0) and (y > 0))",
}
UNBOUNDED = ["G(x > 0)", "F(x > 0.5)", "G(F(x > 0) and y < 1)", "F(x > 0 or not (y > 0))"]
SEEDS = range(8)


def test_held_reference_on_a_worked_trace() -> None:
    times = np.array([0.0, 0.5, 1.25, 2.0])
    values = np.array([[1.0, 0.0], [-0.5, 1.0], [2.0, -1.0], [0.25, 0.5]])
    ref = held(values, times)
    # G[0,1] x > 0 at 0: x on [0, 1] is 1 then -0.5; at 1.25: x(1.25..2) = 2, x(2) = 0.25
    assert ref.signal(parse_formula("G[0s, 1s](x > 0)")).tolist() == [-0.5, -0.5, 0.25, 0.25]
    # strict until at 0: witness t' = 0.5 (y = 1), x on [0, 0.5) = 1 -> 1; non-strict: -0.5
    until = parse_formula("(x > 0) until[0s, 1s] (y > 0)")
    assert ref.rho(until, 0.0) == 1.0
    assert held(values, times, strict=False).rho(until, 0.0) == 0.0  # t' = 0: min(y, x) = 0


# --------------------------------------------------------------------------------------------
# rtamt (constant interpolation only)
# --------------------------------------------------------------------------------------------


@needs("rtamt")
@pytest.mark.parametrize("text", SHARED)
def test_rtamt_equals_the_definition(text: str) -> None:
    for seed in SEEDS:
        values, times = dyadic_trace(seed)
        want = held(values, times).signal(parse_formula(text))
        keep = inside(text, times)
        np.testing.assert_allclose(peer_signal("rtamt", text, values, times)[keep], want[keep],
                                   atol=TOL, err_msg=f"seed {seed}")


@needs("rtamt")
@pytest.mark.parametrize("text", UNTIL)
def test_rtamt_until_is_the_nonstrict_until(text: str) -> None:
    """A definition that differs: rtamt's dense until takes f on [t, t'] (rtamt#210)."""
    for seed in SEEDS:
        values, times = dyadic_trace(seed)
        formula, keep = parse_formula(text), inside(text, times)
        np.testing.assert_allclose(peer_signal("rtamt", text, values, times)[keep],
                                   held(values, times, strict=False).signal(formula)[keep],
                                   atol=TOL, err_msg=f"seed {seed}")


@needs("rtamt")
def test_rtamt_holds_the_last_value_past_the_end() -> None:
    """A definition that differs: a window wholly after t_end is empty (F: -inf) by the
    definition; rtamt holds the last sample forever, so F[0.25,1] x > 0.5 at t_end is
    x(t_end) - 0.5. Only samples within `reach` of the end differ."""
    values, times = dyadic_trace(0)
    got = peer_signal("rtamt", "F[0.25s, 1s](x > 0.5)", values, times)
    assert got[-1] == values[-1, 0] - 0.5
    assert held(values, times).signal(parse_formula("F[0.25s, 1s](x > 0.5)"))[-1] == -math.inf


@needs("rtamt")
def test_rtamt_210_until_at_a_jump() -> None:
    """nickovic/rtamt#210: x steps 0 -> 1 at t = 0.5; `(x < 0.5) until[0,1] (x >= 0.5)` at 0.
    Strict (stlc, rtamt's discrete monitor): witness 0.5, x < 0.5 on [0, 0.5) -> +0.5.
    rtamt dense: -0.5 (it also asks x < 0.5 at the witness itself)."""
    times, values = np.array([0.0, 0.5]), np.array([[0.0, 0.0], [1.0, 0.0]])
    text = "(x < 0.5) until[0s, 1s] (x >= 0.5)"
    assert held(values, times).rho(parse_formula(text), 0.0) == 0.5
    assert peer_signal("rtamt", text, values, times)[0] == -0.5
    if HAVE_DENSE:
        assert stlc_signal(text, values, times)[0] == 0.5


@needs("rtamt")
def test_rtamt_output_starts_before_a_late_trace() -> None:
    """Not a value difference at the samples: fed a trace starting at t = 5 (the adapter
    shifts to 0, so this calls rtamt directly), rtamt's G[0,1] output starts at t = 4."""
    import rtamt

    spec = rtamt.StlDenseTimeOfflineSpecification()
    spec.declare_var("x", "float")
    spec.spec = "always[0:1](x > 0)"
    spec.parse()
    out = spec.evaluate(["x", [[5.0, 1.0], [5.5, -0.5], [6.2, 2.0], [7.0, 0.3]]])
    assert out[0][0] == 4.0
    lookup = dense_peers.step_lookup(np.array([p[0] for p in out]), np.array([p[1] for p in out]),
                                     np.array([5.0, 5.5, 6.2, 7.0]))
    assert lookup.tolist() == [-0.5, -0.5, 0.3, 0.3]


# --------------------------------------------------------------------------------------------
# argus (constant and linear)
# --------------------------------------------------------------------------------------------


def unbounded(node: ast.Node) -> ast.Node:
    """`node` with every window's upper bound replaced by inf (what argus 0.1.4 computes)."""
    kids: dict[str, object] = {f: unbounded(getattr(node, f)) for f in ("operand", "left", "right")
                               if hasattr(node, f)}
    if isinstance(node, ast.Temporal | ast.BinaryTemporal):
        lo, _ = dense_peers.seconds(node)
        kids["interval"] = ast.Interval(lo, math.inf, seconds=True)
    return dataclasses.replace(node, **kids) if kids else node  # type: ignore[type-var]


@needs("argus")
@pytest.mark.parametrize("text", UNBOUNDED)
def test_argus_constant_equals_the_definition(text: str) -> None:
    for seed in SEEDS:
        values, times = dyadic_trace(seed)
        want = held(values, times).signal(parse_formula(text))
        np.testing.assert_allclose(peer_signal("argus", text, values, times), want,
                                   atol=TOL, err_msg=f"seed {seed}")


@needs("argus")
@pytest.mark.parametrize("text", SHARED[:4] + UNTIL[:1])
def test_argus_ignores_upper_bounds(text: str) -> None:
    """A bug in argus 0.1.4: a bounded window [a, b] is evaluated as [a, inf]; its until is
    the non-strict one. Pinned: argus equals the definition of the unbounded formula."""
    differs = False
    for seed in SEEDS:
        values, times = dyadic_trace(seed)
        formula = parse_formula(text)
        got = peer_signal("argus", text, values, times)
        want = held(values, times, strict=False).signal(unbounded(formula))
        keep = inside(text, times)
        np.testing.assert_allclose(got[keep], want[keep], atol=TOL, err_msg=f"seed {seed}")
        differs |= not np.allclose(got, held(values, times).signal(formula), atol=TOL)
    assert differs


@needs("argus")
def test_argus_until_with_a_lower_bound() -> None:
    """argus 0.1.4 on `x > 0 until[0.25, 1] y > 0` answers a value that matches neither
    until (on seed 0: the minimum of x over the whole trace, at every sample): pinned as differing
    from both definitions."""
    text = UNTIL[1]
    for seed in SEEDS:
        values, times = dyadic_trace(seed)
        got = peer_signal("argus", text, values, times)
        keep = inside(text, times)
        for strict in (True, False):
            want = held(values, times, strict).signal(parse_formula(text))
            assert not np.allclose(got[keep], want[keep], atol=TOL)


@needs("argus")
def test_argus_until_is_nonstrict() -> None:
    """x = 1 then -1 from t = 0.5, y = -1 then 2 from 0.5: `x > 0 U y > 0` at 0 is 1 with
    the strict inner range [0, 0.5), -1 with argus's closed one [0, 0.5]."""
    times = np.array([0.0, 0.5, 1.0])
    values = np.array([[1.0, -1.0], [-1.0, 2.0], [-1.0, 2.0]])
    text = "(x > 0) until (y > 0)"
    assert held(values, times).rho(parse_formula(text), 0.0) == 1.0
    assert peer_signal("argus", text, values, times)[0] == -1.0
    # linear: x = 1 - 4t, y = -1 + 6t on [0, 0.5] are continuous, where the two inner ranges
    # give the same inf: both untils are max_t' min(y(t'), x(t')) = 0.2 (t' = 0.2)
    assert peer_signal("argus", text, values, times, "linear")[0] == pytest.approx(0.2)


@needs("argus")
def test_argus_bounded_eventually_repro() -> None:
    """The smallest repro of the bound bug: F[1,2](x > 0) at t = 0 on x = 0,0,0,5,0 at
    t = 0..4 is 0 (x = 0 on [1, 2]); argus answers 5 (x at t = 3)."""
    times = np.arange(5.0)
    values = np.array([[0.0, 0], [0, 0], [0, 0], [5, 0], [0, 0]])
    assert peer_signal("argus", "F[1s, 2s](x > 0)", values, times)[0] == 5.0


@needs("argus")
@pytest.mark.parametrize("text", ["G(x > 0)", "F(x > 0.5)"])
def test_argus_linear_unbounded_at_samples(text: str) -> None:
    """With linear interpolation a window's extremum of a predicate linear in x lies at a
    sample or at its ends, so G/F to the end are suffix minima/maxima of the samples."""
    for seed in SEEDS:
        values, times = dyadic_trace(seed)
        x = values[:, 0]
        want = (np.minimum.accumulate(x[::-1])[::-1] if text.startswith("G")
                else np.maximum.accumulate(x[::-1])[::-1] - 0.5)
        np.testing.assert_allclose(peer_signal("argus", text, values, times, "linear"), want,
                                   atol=TOL)


# --------------------------------------------------------------------------------------------
# stlc.dense against each peer and against the evaluator above
# --------------------------------------------------------------------------------------------


@needs_dense
@pytest.mark.parametrize("text", SHARED + UNTIL + UNBOUNDED)
def test_stlc_dense_equals_the_definition(text: str) -> None:
    for seed in SEEDS:
        values, times = dyadic_trace(seed)
        np.testing.assert_allclose(stlc_signal(text, values, times),
                                   held(values, times).signal(parse_formula(text)), atol=TOL)


@needs_dense
@needs("rtamt")
@pytest.mark.parametrize("text", SHARED)
def test_stlc_dense_equals_rtamt(text: str) -> None:
    for seed in [*SEEDS, 100, 101]:
        values, times = dyadic_trace(seed)
        if seed >= 100:  # non-dyadic times too: no edge ties, still equal
            times = np.cumsum(np.random.default_rng(seed).uniform(0.05, 0.4, times.size))
        keep = inside(text, times)  # rtamt holds the last value past the end
        np.testing.assert_allclose(stlc_signal(text, values, times)[keep],
                                   peer_signal("rtamt", text, values, times)[keep], atol=TOL)


@needs_dense
@needs("rtamt")
@pytest.mark.parametrize("text", UNTIL)
def test_stlc_nonstrict_until_equals_rtamt(text: str) -> None:
    """rtamt's until is the non-strict one: stlc's `f U (f and g)` is that until."""
    rewritten = NONSTRICT[text]
    for seed in SEEDS:
        values, times = dyadic_trace(seed)
        keep = inside(text, times)
        np.testing.assert_allclose(stlc_signal(rewritten, values, times)[keep],
                                   peer_signal("rtamt", text, values, times)[keep], atol=TOL)


@needs_dense
@needs("argus")
@pytest.mark.parametrize("interpolation", dense_peers.INTERPOLATIONS)
@pytest.mark.parametrize("text", [*UNBOUNDED, "(x > 0) until ((x > 0) and (y > 0))"])
def test_stlc_dense_equals_argus(text: str, interpolation: str) -> None:
    """Unbounded operators (argus ignores upper bounds); argus's non-strict `x U y` is
    stlc's `x U (x and y)`, so argus gets `x U y` and stlc the rewritten formula."""
    peer_text = "(x > 0) until (y > 0)" if "until" in text else text
    if interpolation == "linear" and "until" in text:
        pytest.skip("argus's linear until is below a bound every until meets: "
                    "test_argus_linear_until_below_its_own_witness")
    for seed in SEEDS:
        values, times = dyadic_trace(seed)
        got = stlc_signal(text, values, times, interpolation)
        want = peer_signal("argus", peer_text, values, times, interpolation)
        np.testing.assert_allclose(got, want, atol=1e-9, err_msg=f"seed {seed}")


@needs("argus")
def test_argus_linear_until_below_its_own_witness() -> None:
    """A bug in argus 0.1.4's linear until: any until at t is at least min(y(t), x(t)) (take
    the witness t' = t; with the strict inner range it is at least y(t)). Seed 0, sample 5
    (t = 2.25): x = 1.25, y = 0.75, so `x > 0 U y > 0` >= 0.75; stlc's `x U (x and y)` gives
    0.75 (checked by test_stlc_dense_equals_argus for constant; here by the bound alone);
    argus linear answers 17/36 = 0.4722. Its constant until is right on the same trace."""
    values, times = dyadic_trace(0)
    text = "(x > 0) until (y > 0)"
    got = peer_signal("argus", text, values, times, "linear")
    floor = np.minimum(values[:, 0], values[:, 1])
    assert times[5] == 2.25 and floor[5] == 0.75
    assert got[5] == pytest.approx(17 / 36)
    assert (got < floor - 1e-9).any()
    if HAVE_DENSE:
        assert stlc_signal(NONSTRICT[text], values, times, "linear")[5] == 0.75


# --------------------------------------------------------------------------------------------
# reelay (dense-timed robustness monitor: constant, past time; future G/F with delay)
# --------------------------------------------------------------------------------------------

REELAY_FUTURE = [*SHARED[:4], "G[0s, 1s](x > 0) and F[0s, 0.5s](y < 0)"]
"""Bounded future formulas: the adapter monitors them with delay as past ones."""
REELAY_PAST = ["H[0s, 1s](x > 0)", "O[0.25s, 1s](x > 0.5)", "H(x > -1 or y < 0)", "O(x > 1)",
               "H[0s, 0.75s](O[0s, 0.375s](x > 0) and not (y > 0.25))"]
REELAY_SINCE = ["(x > 0) since (y > 0)", "(x > 0) since[0s, 1s] (y > 0)",
                "(x > 0) since[0.25s, 1s] (y > 0)"]


def some_times(seed: int, size: int) -> np.ndarray:
    """Dyadic times for seeds < 100, else non-dyadic ones (no edge ties)."""
    if seed < 100:
        return dyadic_trace(seed)[1]
    return np.cumsum(np.random.default_rng(seed).uniform(0.05, 0.4, size))


def answered(text: str, times: np.ndarray) -> np.ndarray:
    """The samples reelay answers: t + horizon <= t_end (a delayed monitor's output)."""
    return np.asarray(times + dense_peers.horizon(parse_formula(text)) <= times[-1])


@needs("reelay")
@pytest.mark.parametrize("text", REELAY_FUTURE)
def test_reelay_future_equals_the_definition(text: str) -> None:
    """G[a,b] f at t is reelay's H[0,b-a] f' at t + b + d(f): equal to the definition at every
    sample whose delayed time is within the trace, and no value (NaN) after."""
    for seed in [*SEEDS, 100, 101]:
        values, _ = dyadic_trace(seed)
        times = some_times(seed, values.shape[0])
        got = peer_signal("reelay", text, values, times)
        keep = answered(text, times)
        assert keep[:3].all() and np.isnan(got[~keep]).all() and not np.isnan(got[keep]).any()
        np.testing.assert_allclose(got[keep], held(values, times).signal(parse_formula(text))[keep],
                                   atol=TOL, err_msg=f"seed {seed}")


@needs_dense
@needs("reelay")
@pytest.mark.parametrize("text", REELAY_FUTURE + REELAY_PAST)
def test_stlc_dense_equals_reelay(text: str) -> None:
    """Past operators (windows clipped at t_0, empty ones +-inf: reelay's too) and the delayed
    future ones equal stlc.dense at every sample reelay answers."""
    for seed in [*SEEDS, 100, 101]:
        values, _ = dyadic_trace(seed)
        times = some_times(seed, values.shape[0])
        keep = answered(text, times)
        np.testing.assert_allclose(peer_signal("reelay", text, values, times)[keep],
                                   stlc_signal(text, values, times)[keep], atol=TOL,
                                   err_msg=f"seed {seed}")


def discrete_since(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """max over j <= k of min(y_j, x_{j+1..k}): the discrete `x > 0 since y > 0`."""
    return np.array([max(min([y[j], *x[j + 1:k + 1]]) for j in range(k + 1))
                     for k in range(x.size)])


@needs("reelay")
@pytest.mark.parametrize("text", REELAY_SINCE)
def test_reelay_since_is_the_sample_since(text: str) -> None:
    """A definition that differs: reelay's since takes a witness piece of psi and asks phi
    only from the next change on, so the rest of the witness's piece (where phi = x_j, which
    the dense inner range (t', t] contains) is left out. Unbounded, that is the discrete
    since over the samples; bounded, it is >= stlc's dense since (docs/semantics.md: the
    dense value is <= the discrete one), and the two differ on these traces."""
    differs = False
    for seed in [*SEEDS, 100, 101]:
        values, _ = dyadic_trace(seed)
        times = some_times(seed, values.shape[0])
        got = peer_signal("reelay", text, values, times)
        if "[" not in text:
            np.testing.assert_allclose(got, discrete_since(values[:, 0], values[:, 1]),
                                       atol=TOL)
        if HAVE_DENSE:
            want = stlc_signal(text, values, times)
            assert (got >= want - TOL).all()
            differs |= not np.allclose(got, want, atol=TOL)
    assert differs or not HAVE_DENSE


@needs("reelay")
def test_reelay_since_worked_example() -> None:
    """x = -1 then 1 at t = 1, y = 1 then -1: `x > 0 since y > 0` at t = 1 is -1 by the
    definition (a witness t' < 1 has x = -1 on (t', 1)); reelay answers 1 = min(y_0, x_1)."""
    times, values = np.array([0.0, 1.0]), np.array([[-1.0, 1.0], [1.0, -1.0]])
    got = peer_signal("reelay", "(x > 0) since (y > 0)", values, times)
    assert got.tolist() == [1.0, 1.0]
    if HAVE_DENSE:
        assert stlc_signal("(x > 0) since (y > 0)", values, times).tolist() == [1.0, -1.0]


@needs("reelay")
def test_reelay_reports_changes_from_zero() -> None:
    """Not a value difference: reelay reports an output change point only once the next update
    arrives, and only changes from an implicit 0, so a first piece equal to 0 is never
    reported and the piece holding at the last update is not reported until one more comes.
    The adapter reads 0 before the first report and sends one update after t_end."""
    import reelay

    monitor = reelay.dense_timed_monitor("{x > 0}", semantics="robustness")
    out = [monitor.update({"time": float(t), "x": x}) for t, x in enumerate([0.0, 0.0, 1.0])]
    assert out == [[], [], []]  # x > 0 is 0 on [0, 2): nothing; the change at 2: not yet
    assert monitor.update({"time": 3.0, "x": 1.0}) == [{"time": 2.0, "value": 1.0}]
    values = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    got = peer_signal("reelay", "F[0.5s, 1s](x > 0)", values, np.array([0.0, 1.0, 2.0]))
    assert got.tolist()[:2] == [0.0, 1.0]  # 0 at t = 0 is read, not reported


@needs("reelay")
def test_reelay_zero_length_window_is_unbounded() -> None:
    """A bug in reelay 25.0.0 (no upstream issue found): `historically[0:0]` and `once[0:0]`
    compute the unbounded operator (H[0,0] f must be f). On x = 0, 0, 1, 1, -1, -1 at
    t = 0..5: `{x > 0}` changes at 2 and 4, `historically[0:0]` only at 4 (to -1: the running
    minimum), `once[0:0]` only at 2 (the running maximum). The adapter writes a window of
    length 0 as its operand, delayed (G[a,a] f at t is f at t + a)."""
    import reelay

    def run(pattern: str) -> list[dict[str, float]]:
        monitor = reelay.dense_timed_monitor(pattern, semantics="robustness")
        out: list[dict[str, float]] = []
        for t, x in enumerate([0.0, 0.0, 1.0, 1.0, -1.0, -1.0]):
            out += monitor.update({"time": float(t), "x": x})
        return out

    assert run("{x > 0.0}") == [{"time": 2.0, "value": 1.0}, {"time": 4.0, "value": -1.0}]
    assert run("historically[0.0:0.0]{x > 0.0}") == [{"time": 4.0, "value": -1.0}]
    assert run("once[0.0:0.0]{x > 0.0}") == [{"time": 2.0, "value": 1.0}]
    assert run("historically[0.0:inf]{x > 0.0}") == [{"time": 4.0, "value": -1.0}]
    for seed in SEEDS:
        values, times = dyadic_trace(seed)
        for text in ("H[0s, 0s](x > 0)", "G[0.25s, 0.25s](x > 0)", "(y > 0) since[0s, 0s] (x > 0)"):
            keep = answered(text, times)
            want = held(values, times).signal(parse_formula("G[0.25s, 0.25s](x > 0)"
                                                            if "G" in text else "x > 0"))
            np.testing.assert_allclose(peer_signal("reelay", text, values, times)[keep],
                                       want[keep], atol=TOL)


@needs("reelay")
@pytest.mark.parametrize(("text", "why"), [
    (UNTIL[0], "`until` has no past-time form"),
    (UNTIL[2], "`until` has no past-time form"),
    ("G(x > 0)", "no finite delay"),
    ("F(x > 0.5)", "no finite delay"),
    ("G[0s, 1s](x > y)", "one signal with a constant"),
    ("H[0s, 1s](F[0s, 0.5s](x > 0))", "past operators only at the top"),
])
def test_reelay_unsupported(text: str, why: str) -> None:
    values, times = dyadic_trace(0)
    with pytest.raises(dense_peers.Unsupported, match=why):
        peer_signal("reelay", text, values, times)


@needs("reelay")
def test_reelay_is_constant_only() -> None:
    """reelay refuses robustness with linear interpolation (its own AttributeError)."""
    import reelay

    values, times = dyadic_trace(0)
    with pytest.raises(dense_peers.Unsupported, match="piecewise constant"):
        peer_signal("reelay", SHARED[0], values, times, "linear")
    with pytest.raises(AttributeError, match=r"piecewise\s+linear"):
        reelay.dense_timed_monitor("{x > 0}", semantics="robustness", piecewise="linear")
