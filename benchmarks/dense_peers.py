"""Adapters that evaluate one stlc formula in each peer's dense-time (timestamped) monitor,
for the dense-time benchmark (benchmarks/bench_dense.py) and tests/test_dense_peers.py.

What goes in: a formula as stlc AST nodes whose intervals are in seconds (what
`stlc.check(..., dense=True)` resolves, or `stlc.parser.parse_formula` on `[0s, 1s]`
bounds), the signal names in column order, one trace `(T, S)` of float64, its sample times
`(T,)` (strictly increasing, seconds) and the interpolation, "constant" or "linear".
What comes out: a `DensePrepared` whose `run()` is the thing timed and whose
`values(result)` reads the peer's answer at the sample times, a float64 `(T,)` array (NaN
where the peer gives no value).

Each adapter translates the AST into the library's own formula objects (as benchmarks/peers.py
does for discrete time) and raises `peers.Unsupported` for what the library lacks; inputs are
converted to the library's native form in `prepare` (not timed). Every peer is handed the
trace shifted to start at t = 0 (robustness is shift-invariant, and rtamt's constants and
window clipping assume a start at 0); `values` reads it back at the shifted times.

What each peer shares with stlc.dense (docs/benchmarks.md, "Dense-time agreement", has the
measured result; `DenseSemantics` records it):

- rtamt 0.4.10, `StlDenseTimeOfflineSpecification` (pure Python): piecewise-constant signals
  only (a sample holds until the next), windows clipped at the trace end by holding the last
  value. Its `until` is computed as `G[0,a](f U g) and F[a,b] g` with an untimed until whose
  inner range is closed ([t, t']), so it is neither stlc's strict until nor exact for
  robustness: rtamt #210 (negative where it must be positive).
- argus 0.1.4 (`argus-temporal-logic`, Rust): constant and linear interpolation; `until` is
  the non-strict one. In 0.1.4 a bounded `always`/`eventually`/`until` ignores its upper
  bound (it computes the unbounded operator): a bug, measured and reported, not modelled.
- reelay 25.0.0, `dense_timed_monitor(..., semantics="robustness")` (C++ via pybind11):
  robustness for piecewise-constant signals only (an update `{time: t_k, x: x_k}` holds x_k
  from t_k on; linear is refused for robustness), past-time operators only (`historically`,
  `once`, `since`, bounds `[a:b]` in seconds), atoms `{x > c}` comparing one signal with a
  constant. It is an online monitor: it reports each change point of the output once the
  next update has arrived, and only changes from an implicit initial 0 (a first piece equal
  to 0 is not reported), so the adapter sends one extra update after t_end and reads the
  step signal back, 0 until the first reported change. Bounded future G/F are monitored
  with delay, as a past-time monitor does: rho(G[a,b] f, t) = rho(H[0,b-a] f', t + b +
  d(f)) (F: O), and `and`/`or` of unequal delays pad the earlier side with `once[d:d]`.
  The value at t_k is read at t_k + delay, NaN where that is after t_end (`horizon`).
  Past operators take past-only operands; an `until` (no past form by a shift) and future
  windows to infinity raise Unsupported. reelay reads a `[0:0]` window as `[0:]` (a bug,
  pinned in the tests): the adapter writes a window of length 0 as its operand, delayed.
- `metric-temporal-logic` 0.4.1 is not compared: it pins `attrs < 23`, which would
  downgrade the language server's dependencies in the shared environment.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from benchmarks import peers
from stlc import ast, operators

Unsupported = peers.Unsupported
INTERPOLATIONS = ("constant", "linear")


@dataclass(frozen=True)
class DenseSemantics:
    """What a peer computes, so that the benchmark and tests compare like with like."""

    interpolations: tuple[str, ...]
    """The interpolations the peer implements."""
    strict_until: bool
    """True: `f U[a,b] g` needs `f` on [t, t') (stlc's); False: on [t, t']."""
    bounded_windows: bool
    """False: the peer ignores the upper bound of a bounded window (a bug)."""
    delayed: bool = False
    """True: the peer gives rho(t) only once t + `horizon(formula)` <= t_end (NaN after)."""


class DensePrepared(Protocol):
    def run(self) -> Any:
        """Evaluate the formula on the prepared inputs (the timed call)."""

    def values(self, result: Any) -> np.ndarray:
        """The answer of `run()` at the sample times, float64 `(T,)`."""


class DensePeer(Protocol):
    name: str
    module: str
    semantics: DenseSemantics

    def prepare(self, formula: ast.Node, names: Sequence[str], trace: np.ndarray,
                time: np.ndarray, interpolation: str) -> DensePrepared:
        """Translate `formula`, convert the trace; may raise Unsupported."""


def seconds(node: peers.Window) -> tuple[float, float]:
    """A window's bounds in seconds (the formula's intervals are in seconds already)."""
    iv = node.interval if node.interval is not None else ast.UNBOUNDED
    return float(iv.lo), float(iv.hi)


def reach(node: ast.Node) -> float:
    """The largest sum of lower bounds along a path of the formula: from `t_end - reach` on,
    some window lies wholly after the trace (empty: +-inf by stlc's definition, where rtamt
    holds the last value), so a value check leaves those samples out."""
    own = seconds(node)[0] if isinstance(node, ast.Temporal | ast.BinaryTemporal) else 0.0
    return own + max((reach(c) for c in ast.children(node)), default=0.0)


def horizon(node: ast.Node) -> float:
    """The largest sum of future upper bounds along a path of the formula (inf for a future
    window to the end): how far past t a future formula's value at t looks."""
    own = 0.0
    if isinstance(node, ast.Temporal | ast.BinaryTemporal) and node.op.direction == "future":
        own = seconds(node)[1]
    return own + max((horizon(c) for c in ast.children(node)), default=0.0)


def _signal_names(node: ast.Node) -> list[str]:
    if isinstance(node, ast.Name):
        return [node.id]
    return sorted(set().union(*(_signal_names(c) for c in ast.children(node))))


def step_lookup(times: np.ndarray, vals: np.ndarray, at: np.ndarray) -> np.ndarray:
    """A right-continuous step signal (value `vals[i]` from `times[i]` on) read at `at`;
    NaN before its first time."""
    idx = np.searchsorted(times, at, side="right") - 1
    out = np.where(idx >= 0, vals[np.maximum(idx, 0)], np.nan)
    return np.asarray(out, dtype=np.float64)


# --------------------------------------------------------------------------------------------
# rtamt: dense-time offline monitor, from a spec string; lists of [t, v] pairs in and out
# --------------------------------------------------------------------------------------------


@dataclass
class _RtamtRun:
    spec: Any
    inputs: list[list[Any]]
    at: np.ndarray

    def run(self) -> list[list[float]]:
        out: list[list[float]] = self.spec.evaluate(*self.inputs)
        return out

    def values(self, result: list[list[float]]) -> np.ndarray:
        if not result:
            return np.full(self.at.shape, np.nan)
        pairs = np.asarray(result, dtype=np.float64)
        return step_lookup(pairs[:, 0], pairs[:, 1], self.at)


class RtamtDense:
    name = "rtamt"
    module = "rtamt"
    semantics = DenseSemantics(("constant",), strict_until=False, bounded_windows=True)

    def prepare(self, formula: ast.Node, names: Sequence[str], trace: np.ndarray,
                time: np.ndarray, interpolation: str) -> DensePrepared:
        import rtamt

        if interpolation not in self.semantics.interpolations:
            raise Unsupported("rtamt's dense-time monitor is piecewise constant only")
        text = peers.rtamt_text(formula, seconds)
        spec = rtamt.StlDenseTimeOfflineSpecification()
        used = _signal_names(formula)
        for name in used:
            spec.declare_var(name, "float")
        spec.spec = text
        spec.parse()
        at = np.asarray(time, dtype=np.float64) - float(time[0])
        stamps = at.tolist()
        inputs = [[n, [list(p) for p in zip(stamps, trace[:, names.index(n)].tolist(),
                                            strict=True)]] for n in used]
        return _RtamtRun(spec, inputs, at)


# --------------------------------------------------------------------------------------------
# argus: Rust core, per-signal interpolation; output read back with `Signal.at`
# --------------------------------------------------------------------------------------------


def argus_dense_expr(node: ast.Node) -> Any:
    """The formula as an argus expression object, bounds in seconds."""
    import argus

    if isinstance(node, ast.Temporal | ast.BinaryTemporal) and peers.is_window_op(node):
        lo, hi = seconds(node)
        window = (lo, None if math.isinf(hi) else hi)
        if isinstance(node, ast.BinaryTemporal):
            return argus.Until(argus_dense_expr(node.left), argus_dense_expr(node.right),
                               interval=window)
        make = argus.Always if node.op == operators.ALWAYS else argus.Eventually
        return make(argus_dense_expr(node.operand), interval=window)
    if isinstance(node, ast.Temporal | ast.BinaryTemporal):
        raise Unsupported(f"argus adapter does not translate `{peers.kind(node)}`")
    return peers.argus_expr(node)


@dataclass
class _ArgusRun:
    expr: Any
    trace: Any
    interpolation: str
    at: np.ndarray

    def run(self) -> Any:
        import argus

        return argus.eval_robust_semantics(self.expr, self.trace,
                                           interpolation_method=self.interpolation)

    def values(self, result: Any) -> np.ndarray:
        out = [result.at(float(t)) for t in self.at]
        return np.array([np.nan if v is None else v for v in out], dtype=np.float64)


class ArgusDense:
    name = "argus"
    module = "argus"
    semantics = DenseSemantics(INTERPOLATIONS, strict_until=False, bounded_windows=False)

    def prepare(self, formula: ast.Node, names: Sequence[str], trace: np.ndarray,
                time: np.ndarray, interpolation: str) -> DensePrepared:
        import argus

        expr = argus_dense_expr(formula)
        at = np.asarray(time, dtype=np.float64) - float(time[0])
        stamps = at.tolist()
        signals = {
            n: argus.FloatSignal.from_samples(
                list(zip(stamps, trace[:, names.index(n)].tolist(), strict=True)),
                interpolation_method=interpolation)  # type: ignore[arg-type]
            for n in _signal_names(formula)
        }
        return _ArgusRun(expr, argus.Trace(signals), interpolation, at)


# --------------------------------------------------------------------------------------------
# reelay: dense-timed robustness monitor (past time), one dict per update, change points out
# --------------------------------------------------------------------------------------------

_FLIP = {"<": ">", "<=": ">=", ">": "<", ">=": "<="}


def _reelay_num(v: float) -> str:
    text = repr(float(v))
    if "e" in text or "n" in text:  # reelay's grammar has plain decimals only
        raise Unsupported(f"reelay adapter does not write the constant {text}")
    return text


def _const(node: ast.Node) -> float | None:
    if isinstance(node, ast.Num):
        return float(node.value)
    if isinstance(node, ast.Neg) and isinstance(node.operand, ast.Num):
        return -float(node.operand.value)
    return None


def reelay_text(node: ast.Node) -> tuple[str, float]:
    """The formula in reelay's syntax, fully parenthesised, and its delay d: reelay's value at
    t + d is the formula's at t (d = 0 for a past-only formula)."""
    match node:
        case ast.Compare(op=op, left=a, right=b):
            if isinstance(a, ast.Name) and _const(b) is not None:
                return f"{{{a.id} {op} {_reelay_num(_const(b) or 0.0)}}}", 0.0
            if isinstance(b, ast.Name) and _const(a) is not None:
                return f"{{{b.id} {_FLIP[op]} {_reelay_num(_const(a) or 0.0)}}}", 0.0
            raise Unsupported("reelay's atoms compare one signal with a constant")
        case ast.Not(operand=o):
            text, d = reelay_text(o)
            return f"(not {text})", d
        case ast.And(left=a, right=b) | ast.Or(left=a, right=b):
            (ta, da), (tb, db) = reelay_text(a), reelay_text(b)
            d = max(da, db)
            if da < d:
                ta = f"(once[{_reelay_num(d - da)}:{_reelay_num(d - da)}]{ta})"
            if db < d:
                tb = f"(once[{_reelay_num(d - db)}:{_reelay_num(d - db)}]{tb})"
            word = "and" if isinstance(node, ast.And) else "or"
            return f"({ta} {word} {tb})", d
        case ast.BinaryTemporal(op=op) if op.direction == "future":
            raise Unsupported(f"reelay has past-time operators only and `{op.keyword}` has no "
                              "past-time form by a time shift")
        case ast.Temporal(op=op, operand=o) if op.interval == "window" and op.lattice:
            lo, hi = seconds(node)
            text, d = reelay_text(o)
            if op.direction == "future":
                if hi == lo:  # f at t + a; reelay reads a `[0:0]` window as `[0:]`
                    return text, d + hi
                if math.isinf(hi):
                    raise Unsupported("a future window to the end of the trace has no finite "
                                      "delay for reelay's past-time monitor")
                word = "historically" if op.lattice == "min" else "once"
                return f"({word}[0.0:{_reelay_num(hi - lo)}]{text})", d + hi
            if d != 0:
                raise Unsupported("reelay adapter delays future operands of past operators "
                                  "only at the top")
            if hi == 0:  # H[0,0] f = f; reelay reads a `[0:0]` window as `[0:]`
                return text, 0.0
            upper = "" if math.isinf(hi) else _reelay_num(hi)
            return f"({op.keyword}[{_reelay_num(lo)}:{upper}]{text})", 0.0
        case ast.BinaryTemporal(op=op, left=a, right=b) if op.keyword == "since":
            lo, hi = seconds(node)
            (ta, da), (tb, db) = reelay_text(a), reelay_text(b)
            if da or db:
                raise Unsupported("reelay adapter delays future operands of past operators "
                                  "only at the top")
            if hi == 0:  # f S[0,0] g = g; reelay reads a `[0:0]` window as `[0:]`
                return tb, 0.0
            upper = "" if math.isinf(hi) else _reelay_num(hi)
            return f"({ta} since[{_reelay_num(lo)}:{upper}] {tb})", 0.0
    raise Unsupported(f"reelay adapter does not translate `{peers.kind(node)}`")


@dataclass
class _ReelayRun:
    text: str
    updates: list[dict[str, float]]
    at: np.ndarray
    """The reading times: the shifted sample times plus the formula's delay."""
    end: float

    def run(self) -> list[dict[str, float]]:
        import reelay  # type: ignore[import-untyped]

        monitor = reelay.dense_timed_monitor(self.text, semantics="robustness")
        out: list[dict[str, float]] = []
        for update in self.updates:
            out += monitor.update(update)
        return out

    def values(self, result: list[dict[str, float]]) -> np.ndarray:
        # reelay reports changes only, from an implicit 0: a first piece whose value is 0 is
        # not reported (tests/test_dense_peers.py pins it), so the output starts with 0
        times = np.array([0.0] + [r["time"] for r in result], dtype=np.float64)
        vals = np.array([0.0] + [r["value"] for r in result], dtype=np.float64)
        if times.size > 1 and times[1] == 0.0:
            times, vals = times[1:], vals[1:]
        got = step_lookup(times, vals, self.at)
        return np.where(self.at <= self.end, got, np.nan)


class ReelayDense:
    name = "reelay"
    module = "reelay"
    semantics = DenseSemantics(("constant",), strict_until=True, bounded_windows=True,
                               delayed=True)

    def prepare(self, formula: ast.Node, names: Sequence[str], trace: np.ndarray,
                time: np.ndarray, interpolation: str) -> DensePrepared:
        if interpolation not in self.semantics.interpolations:
            raise Unsupported("reelay's robustness monitor is piecewise constant only")
        text, delay = reelay_text(formula)
        used = _signal_names(formula)
        at = np.asarray(time, dtype=np.float64) - float(time[0])
        columns = [trace[:, names.index(n)].tolist() for n in used]
        updates = [{"time": t, **dict(zip(used, row, strict=True))}
                   for t, *row in zip(at.tolist(), *columns, strict=True)]
        # one more update after t_end: reelay reports a change point when the next update
        # arrives, so without it the output piece holding at t_end would be missing
        updates.append({**updates[-1], "time": float(at[-1]) + 1.0})
        return _ReelayRun(text, updates, at + delay, float(at[-1]))


DENSE_PEERS: tuple[DensePeer, ...] = (RtamtDense(), ArgusDense(), ReelayDense())
"""Every dense-time peer with an adapter, in table order."""

NOT_INSTALLED = {
    "mtl": "metric-temporal-logic 0.4.1 (piecewise constant): not compared, it pins "
           "`attrs < 23`, which would downgrade the language server's dependencies in the "
           "shared environment",
}
"""Peers the issue names that this project's environment does not have."""


def import_error(module: str) -> str | None:
    """Why `module` cannot be imported, or None when it can."""
    try:
        __import__(module)
    except ImportError as exc:
        return f"not installed ({exc.name})"
    return None
