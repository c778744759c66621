"""Adapters that evaluate one stlc formula in each peer STL library, for the kernel benchmark.

What goes in: a *resolved* stlc formula (`stlc.ast` nodes, as `stlc.program.Spec.formula`
holds them: numbers in base units, integer-step intervals, every `Name` a signal), the
signal names in trace-column order, and a trace array `(B, T, S)` of float64.
What comes out: for each peer, a `Prepared` run whose `run()` is the thing timed and whose
`values(result)` turns the library's answer into a float64 array `(B, T)`: the robustness
signal at every step, as the peer computes it.

Each adapter translates the stlc AST into the library's own formula objects, so every
library evaluates the same formula (no hand-copied spec strings that could drift), and
`Unsupported` is raised for an operator the library lacks. Inputs are converted to the
library's native form in `prepare` (not timed), which is the favourable choice for peers.

Known semantic differences, recorded in `Peer.semantics` so the benchmark compares like with
like (see benchmarks/README.md):

- rtamt (discrete-time offline monitor, pure Python): the paper's strict until and windows
  clipped at the trace end, as stlc.
- argus (`argus-temporal-logic`, Rust): continuous time; fed piecewise-constant signals
  sampled at t = 0, 1, ... (1 step = 1 s), which matches discrete time. Its until is the
  non-strict one (`f` must also hold at the step where `g` is taken). Version 0.1.4 also
  ignores the upper bound of every bounded interval; that is a bug, not a semantic choice, so
  it is not modelled here and the benchmark reports it as a MISMATCH.
- stlcg++ (`stlcgpp`, torch): non-strict until; a *bounded* `always` pads the trace end with
  -1e9 instead of clipping the window, so only steps whose windows fit inside the trace are
  comparable. It builds T x T (until: W x T x T) masks, so `prepare` refuses workloads whose
  masks would not fit in `memory_cap` bytes (`NotRunnable("needs 37 GiB ...")`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from stlc import ast, operators

Window = ast.Temporal | ast.BinaryTemporal
"""The nodes the peers translate: `always`, `eventually` and `until` (`is_window_op`)."""
WINDOW_OPS = (operators.ALWAYS, operators.EVENTUALLY, operators.UNTIL)


def is_window_op(node: ast.Node) -> bool:
    """Whether `node` is one of the temporal operators every peer has (`WINDOW_OPS`)."""
    return isinstance(node, ast.Temporal | ast.BinaryTemporal) and node.op in WINDOW_OPS


def kind(node: ast.Node) -> str:
    """A node's kind for a message: its operator's name (`Next`), else its class's."""
    if isinstance(node, ast.Temporal | ast.BinaryTemporal):
        return node.op.keyword.capitalize()
    return type(node).__name__


class Unsupported(Exception):
    """The peer library has no equivalent of an operator in the formula."""


class NotRunnable(Exception):
    """The peer could evaluate the formula in principle but not on this workload (memory)."""


@dataclass(frozen=True)
class Semantics:
    """How a peer's answer differs from stlc's by design (not by bug)."""

    strict_until: bool
    """True: `f U g` needs `f` on [t, t'-1] (the paper's, stlc's); False: on [t, t']."""
    clips_bounded_always: bool
    """True: a bounded `always` window that runs past the trace end is clipped to T-1."""
    dtype: type[np.floating[Any]]
    """Precision the library computes in (sets the tolerance of the value check)."""


class Prepared(Protocol):
    def run(self) -> Any:
        """Evaluate the formula on the prepared inputs (the timed call)."""

    def values(self, result: Any) -> np.ndarray:
        """The answer of `run()` as a float64 `(B, T)` robustness signal."""


class Peer(Protocol):
    name: str
    semantics: Semantics

    def prepare(
        self, formula: ast.Node, names: Sequence[str], trace: np.ndarray, *, memory_cap: float,
    ) -> Prepared:
        """Translate `formula`, convert `trace` `(B, T, S)`; may raise Unsupported/NotRunnable."""


def _interval(node: Window) -> tuple[int, float]:
    iv = node.interval if node.interval is not None else ast.UNBOUNDED
    return int(iv.lo), (math.inf if math.isinf(iv.hi) else int(iv.hi))


# --------------------------------------------------------------------------------------------
# rtamt: discrete-time offline monitor, one trace at a time, from a spec string
# --------------------------------------------------------------------------------------------


def rtamt_text(node: ast.Node,
               bounds: Callable[[Window], tuple[float, float]] = _interval) -> str:
    """The formula in rtamt's STL syntax, fully parenthesised; `bounds` gives a window's
    `(lo, hi)`: steps here, seconds for rtamt's dense-time monitor (benchmarks/dense_peers.py)."""
    def text(child: ast.Node) -> str:
        return rtamt_text(child, bounds)

    match node:
        case ast.Num(value=v):
            return repr(float(v))
        case ast.Name(id=name):
            return name
        case ast.Neg(operand=o):
            return f"(-{text(o)})"
        case ast.BinOp(op=op, left=a, right=b):
            return f"({text(a)} {op} {text(b)})"
        case ast.Call(func="abs", args=(a,)):
            return f"abs({text(a)})"
        case ast.Compare(op=op, left=a, right=b):
            return f"({text(a)} {op} {text(b)})"
        case ast.Not(operand=o):
            return f"(not {text(o)})"
        case ast.And(left=a, right=b):
            return f"({text(a)} and {text(b)})"
        case ast.Or(left=a, right=b):
            return f"({text(a)} or {text(b)})"
        case ast.Implies(left=a, right=b):
            return f"({text(a)} implies {text(b)})"
        case ast.Temporal() | ast.BinaryTemporal() if is_window_op(node):
            lo, hi = bounds(node)
            if math.isinf(hi) and lo != 0:
                raise Unsupported(f"rtamt has no `[{lo}, inf]` interval")
            window = "" if math.isinf(hi) else f"[{lo!r}:{hi!r}]"
            if isinstance(node, ast.BinaryTemporal):
                return f"({text(node.left)} until{window} {text(node.right)})"
            return f"({node.op.keyword}{window}{text(node.operand)})"
    raise Unsupported(f"rtamt adapter does not translate `{kind(node)}`")


def _signal_names(node: ast.Node) -> set[str]:
    if isinstance(node, ast.Name):
        return {node.id}
    return set().union(*(_signal_names(c) for c in ast.children(node)))


@dataclass
class _RtamtRun:
    spec: Any
    datasets: list[dict[str, list[float]]]

    def run(self) -> list[list[list[float]]]:
        return [self.spec.evaluate(d) for d in self.datasets]

    def values(self, result: list[list[list[float]]]) -> np.ndarray:
        return np.array([[v for _, v in r] for r in result], dtype=np.float64)


class Rtamt:
    name = "rtamt"
    semantics = Semantics(strict_until=True, clips_bounded_always=True, dtype=np.float64)

    def prepare(
        self, formula: ast.Node, names: Sequence[str], trace: np.ndarray, *, memory_cap: float,
    ) -> Prepared:
        import rtamt

        text = rtamt_text(formula)
        used = sorted(_signal_names(formula))
        spec = rtamt.StlDiscreteTimeOfflineSpecification()
        for name in used:
            spec.declare_var(name, "float")
        spec.spec = text
        spec.parse()
        steps = list(range(trace.shape[1]))
        datasets = [
            {"time": steps, **{n: trace[b, :, names.index(n)].tolist() for n in used}}
            for b in range(trace.shape[0])
        ]
        return _RtamtRun(spec, datasets)


# --------------------------------------------------------------------------------------------
# argus: Rust core, continuous time; we feed piecewise-constant signals at integer times
# --------------------------------------------------------------------------------------------


def argus_expr(node: ast.Node) -> Any:
    """The formula as an argus expression object."""
    import argus

    match node:
        case ast.Num(value=v):
            return argus.ConstFloat(float(v))
        case ast.Name(id=name):
            return argus.VarFloat(name)
        case ast.Neg(operand=o):
            return argus.Negate(argus_expr(o))
        case ast.BinOp(op="+", left=a, right=b):
            return argus.Add([argus_expr(a), argus_expr(b)])
        case ast.BinOp(op="-", left=a, right=b):
            return argus.Add([argus_expr(a), argus.Negate(argus_expr(b))])
        case ast.BinOp(op="*", left=a, right=b):
            return argus.Mul([argus_expr(a), argus_expr(b)])
        case ast.BinOp(op="/", left=a, right=b):
            return argus.Div(argus_expr(a), argus_expr(b))
        case ast.Call(func="abs", args=(a,)):
            return argus.Abs(argus_expr(a))
        case ast.Compare(op=op, left=a, right=b):
            make = {"<": argus.Cmp.less_than, "<=": argus.Cmp.less_than_eq,
                    ">": argus.Cmp.greater_than, ">=": argus.Cmp.greater_than_eq}[op]
            return make(argus_expr(a), argus_expr(b))
        case ast.Not(operand=o):
            return argus.Not(argus_expr(o))
        case ast.And(left=a, right=b):
            return argus.And([argus_expr(a), argus_expr(b)])
        case ast.Or(left=a, right=b):
            return argus.Or([argus_expr(a), argus_expr(b)])
        case ast.Implies(left=a, right=b):
            return argus.Or([argus.Not(argus_expr(a)), argus_expr(b)])
        case ast.Temporal() | ast.BinaryTemporal() if is_window_op(node):
            lo, hi = _interval(node)
            window = (None if lo == 0 else lo, None if math.isinf(hi) else hi)
            if isinstance(node, ast.BinaryTemporal):
                return argus.Until(argus_expr(node.left), argus_expr(node.right),
                                   interval=window)
            if node.op == operators.ALWAYS:
                return argus.Always(argus_expr(node.operand), interval=window)
            return argus.Eventually(argus_expr(node.operand), interval=window)
    raise Unsupported(f"argus adapter does not translate `{kind(node)}`")


@dataclass
class _ArgusRun:
    expr: Any
    traces: list[Any]
    steps: int

    def run(self) -> list[Any]:
        import argus

        return [argus.eval_robust_semantics(self.expr, tr, interpolation_method="constant")
                for tr in self.traces]

    def values(self, result: list[Any]) -> np.ndarray:
        # `at` answers None where the output signal is undefined: that is a NaN here, which
        # the value check reports rather than hides.
        out = np.full((len(result), self.steps), np.nan)
        for b, signal in enumerate(result):
            for t in range(self.steps):
                v = signal.at(float(t))
                if v is not None:
                    out[b, t] = v
        return out


class Argus:
    name = "argus"
    semantics = Semantics(strict_until=False, clips_bounded_always=True, dtype=np.float64)

    def prepare(
        self, formula: ast.Node, names: Sequence[str], trace: np.ndarray, *, memory_cap: float,
    ) -> Prepared:
        import argus

        expr = argus_expr(formula)
        used = sorted(_signal_names(formula))
        times = [float(t) for t in range(trace.shape[1])]
        traces = [
            argus.Trace({
                n: argus.FloatSignal.from_samples(
                    list(zip(times, trace[b, :, names.index(n)].tolist(), strict=True)),
                    interpolation_method="constant")
                for n in used
            })
            for b in range(trace.shape[0])
        ]
        return _ArgusRun(expr, traces, trace.shape[1])


# --------------------------------------------------------------------------------------------
# stlcg++: torch modules over one trace `[T, S]`, batched here with torch.func.vmap
# --------------------------------------------------------------------------------------------

_Fn = Callable[[Any], Any]


def _stlcg_fn(node: ast.Node, names: Sequence[str]) -> _Fn:
    """A closure computing an arithmetic expression from a `[T, S]` signal tensor."""
    match node:
        case ast.Num(value=v):
            value = float(v)
            return lambda s: s[..., 0] * 0.0 + value
        case ast.Name(id=name):
            col = names.index(name)
            return lambda s: s[..., col]
        case ast.Neg(operand=o):
            f = _stlcg_fn(o, names)
            return lambda s: -f(s)
        case ast.BinOp(op=op, left=a, right=b):
            fa, fb = _stlcg_fn(a, names), _stlcg_fn(b, names)
            match op:
                case "+":
                    return lambda s: fa(s) + fb(s)
                case "-":
                    return lambda s: fa(s) - fb(s)
                case "*":
                    return lambda s: fa(s) * fb(s)
                case "/":
                    return lambda s: fa(s) / fb(s)
        case ast.Call(func="abs", args=(a,)):
            fa = _stlcg_fn(a, names)
            return lambda s: fa(s).abs()
    raise Unsupported(f"stlcg++ adapter does not translate `{type(node).__name__}`")


def stlcg_formula(node: ast.Node, names: Sequence[str]) -> Any:
    """The formula as an stlcg++ `STLFormula` over a `[T, S]` signal in `names` order."""
    import torch
    from stlcgpp import formula as sg

    def window(n: Window) -> list[float] | None:
        lo, hi = _interval(n)
        return None if (lo, hi) == (0, math.inf) else [lo, torch.inf if math.isinf(hi) else hi]

    match node:
        case ast.Compare(op=op, left=a, right=ast.Num(value=v)):
            lhs = sg.Predicate(rtamt_text(a), _stlcg_fn(a, names))
            return sg.LessThan(lhs, float(v)) if op in ("<", "<=") else sg.GreaterThan(
                lhs, float(v))
        case ast.Compare(op=op, left=a, right=b):
            fa, fb = _stlcg_fn(a, names), _stlcg_fn(b, names)
            margin = (lambda s: fb(s) - fa(s)) if op in ("<", "<=") else (
                lambda s: fa(s) - fb(s))
            return sg.GreaterThan(sg.Predicate(rtamt_text(node), margin), 0.0)
        case ast.Not(operand=o):
            return sg.Negation(stlcg_formula(o, names))
        case ast.And(left=a, right=b):
            return sg.And(stlcg_formula(a, names), stlcg_formula(b, names))
        case ast.Or(left=a, right=b):
            return sg.Or(stlcg_formula(a, names), stlcg_formula(b, names))
        case ast.Implies(left=a, right=b):
            return sg.Implies(stlcg_formula(a, names), stlcg_formula(b, names))
        case ast.Temporal(op=operators.ALWAYS, operand=o):
            return sg.Always(stlcg_formula(o, names), interval=window(node))
        case ast.Temporal(op=operators.EVENTUALLY, operand=o):
            return sg.Eventually(stlcg_formula(o, names), interval=window(node))
        case ast.BinaryTemporal(op=operators.UNTIL, left=a, right=b):
            return sg.Until(stlcg_formula(a, names), stlcg_formula(b, names),
                            interval=window(node))
    raise Unsupported(f"stlcg++ adapter does not translate `{kind(node)}`")


def stlcg_mask_bytes(node: ast.Node, batch: int, steps: int) -> float:
    """A lower bound on stlcg++'s peak memory: its largest float32 mask tensor.

    `Always`/`Eventually` materialise a `(T + b + 1, T)` matrix (b = T - 1 when unbounded);
    `Until` a stack of `b - a + 1` of them. Several such tensors are alive at once, so the
    true peak is a few times this.
    """
    own = 0.0
    if isinstance(node, ast.Temporal | ast.BinaryTemporal) and is_window_op(node):
        lo, hi = _interval(node)
        width = steps - 1 if math.isinf(hi) else hi
        own = float(batch) * (steps + width + 1) * steps * 4
        if isinstance(node, ast.BinaryTemporal):
            own *= width - lo + 1
    return max([own, *(stlcg_mask_bytes(c, batch, steps) for c in ast.children(node))])


@dataclass
class _StlcgRun:
    batched: Callable[[Any], Any]
    signal: Any

    def run(self) -> Any:
        return self.batched(self.signal)

    def values(self, result: Any) -> np.ndarray:
        return np.asarray(result.detach().cpu().numpy(), dtype=np.float64)


class Stlcg:
    name = "stlcg++"
    semantics = Semantics(strict_until=False, clips_bounded_always=False, dtype=np.float32)

    def prepare(
        self, formula: ast.Node, names: Sequence[str], trace: np.ndarray, *, memory_cap: float,
    ) -> Prepared:
        import torch

        need = stlcg_mask_bytes(formula, trace.shape[0], trace.shape[1])
        if need > memory_cap:
            raise NotRunnable(f"needs ≥ {format_bytes(need)} (T×T masks)")
        phi = stlcg_formula(formula, names)
        # stlcg++ builds its masks with torch.ones (float32): it cannot take float64 signals.
        signal = torch.from_numpy(np.ascontiguousarray(trace, dtype=np.float32))
        return _StlcgRun(torch.func.vmap(phi), signal)

    @staticmethod
    def batched(formula: ast.Node, names: Sequence[str]) -> Callable[[Any], Any]:
        """`(B, T, S)` float32 tensor -> `(B,)` robustness at t = 0, differentiable."""
        import torch

        phi = stlcg_formula(formula, names)
        return torch.func.vmap(lambda s: phi(s)[0])


def format_bytes(n: float) -> str:
    for unit, size in (("TiB", 2.0**40), ("GiB", 2.0**30), ("MiB", 2.0**20)):
        if n >= size:
            return f"{n / size:.0f} {unit}" if n / size >= 10 else f"{n / size:.1f} {unit}"
    return f"{n / 1024:.0f} KiB"


PEERS: tuple[Peer, ...] = (Rtamt(), Argus(), Stlcg())
"""Every peer, in table order."""


def import_error(peer: Peer) -> str | None:
    """Why `peer`'s library cannot be imported, or None when it can."""
    module = {"rtamt": "rtamt", "argus": "argus", "stlcg++": "stlcgpp"}[peer.name]
    try:
        __import__(module)
    except ImportError as exc:
        return f"not installed ({exc.name}); pip install 'stlc[bench]'"
    return None
