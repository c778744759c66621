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
- reelay (dense-timed monitors) is past-time only and `metric-temporal-logic` is not
  installed in this project's environment; `import_error` says so and the benchmark and tests
  skip them (no adapter is shipped that could not be run here).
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


def rtamt_dense_text(node: ast.Node) -> str:
    """The formula in rtamt's STL syntax with bounds in seconds, fully parenthesised."""
    match node:
        case ast.Num(value=v):
            return repr(float(v))
        case ast.Name(id=name):
            return name
        case ast.Neg(operand=o):
            return f"(-{rtamt_dense_text(o)})"
        case ast.BinOp(op=op, left=a, right=b):
            return f"({rtamt_dense_text(a)} {op} {rtamt_dense_text(b)})"
        case ast.Call(func="abs", args=(a,)):
            return f"abs({rtamt_dense_text(a)})"
        case ast.Compare(op=op, left=a, right=b):
            return f"({rtamt_dense_text(a)} {op} {rtamt_dense_text(b)})"
        case ast.Not(operand=o):
            return f"(not {rtamt_dense_text(o)})"
        case ast.And(left=a, right=b):
            return f"({rtamt_dense_text(a)} and {rtamt_dense_text(b)})"
        case ast.Or(left=a, right=b):
            return f"({rtamt_dense_text(a)} or {rtamt_dense_text(b)})"
        case ast.Temporal() | ast.BinaryTemporal() if peers.is_window_op(node):
            lo, hi = seconds(node)
            if math.isinf(hi) and lo != 0:
                raise Unsupported(f"rtamt has no `[{lo}, inf]` interval")
            window = "" if math.isinf(hi) else f"[{lo!r}:{hi!r}]"
            if isinstance(node, ast.BinaryTemporal):
                return (f"({rtamt_dense_text(node.left)} until{window} "
                        f"{rtamt_dense_text(node.right)})")
            return f"({node.op.keyword}{window}{rtamt_dense_text(node.operand)})"
    raise Unsupported(f"rtamt adapter does not translate `{peers.kind(node)}`")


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
        text = rtamt_dense_text(formula)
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


DENSE_PEERS: tuple[DensePeer, ...] = (RtamtDense(), ArgusDense())
"""Every dense-time peer with an adapter, in table order."""

NOT_INSTALLED = {
    "reelay": "reelay (dense-timed monitors; past-time operators only)",
    "mtl": "metric-temporal-logic (piecewise constant)",
}
"""Peers the issue names that this project's environment does not have."""


def import_error(module: str) -> str | None:
    """Why `module` cannot be imported, or None when it can."""
    try:
        __import__(module)
    except ImportError as exc:
        return f"not installed ({exc.name})"
    return None
