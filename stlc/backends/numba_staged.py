"""Whole robustness signals of any spec, one trace row at a time in one compiled loop (`numba`).

What goes in: a whole-signal plan (`stlc.plan.schedule(..., at_zero=False)`) of any IR op:
pointwise work, `winmin`/`winmax`, `until` (bounded and unbounded; `release` lowers to it
under `neg`), `shift` with any fill, and `rev` (the past operators `since`, `historically`,
`once` lower to reversals around future windows). `stlc.backends.numba_signal`'s tiled loop
takes the plans without until and reversal first; this loop takes the rest. Traces `(B, T, S)`
or their columns apart (`stlc.backends.loop_input`), float32 or float64.
What comes out: the robustness signal `(B, T)`, equal to the numpy backend's.

How. Each temporal instruction is a stage writing one buffer `T` long, reused for every row
(extra memory: one buffer a stage and four scratch buffers, `T` long each, whatever `B` is;
not independent of `T` as the tiled loop's is). A stage's operands are computed where it
reads them, from the trace row and the buffers of earlier stages (pointwise work is never
written out); the result's pointwise work runs in one last loop writing the output (or the
last stage writes the output row itself). Windows run van Herk/Gil-Werman
(`numba_signal._window_kernel`). A bounded until over windows of L = w + 1 steps is the
monoid of maps x -> max(g, min(f, x)) (`stlc.backends.window.until`) in van Herk's form: in
blocks of L steps from 0, the composite of each block's prefix (forward) and suffix
(backward), one composition a step, O(1) a step whatever L is; a window clipped at the end
of the trace, and every window of an unbounded until, is the recurrence
u(t) = max(g(t), min(f(t), u(t + 1))) from u(T) = -inf.

Why it is numpy's values: min and max are exact and the composite of the maps is the same
map however it is bracketed, so any order of composition gives the same value; with min/max
that propagate NaN, a result is NaN exactly when one of the values it reads is. Each window
reads what numpy's doubling reads: a whole until window [t, t + w] reads g over it and f over
[t, t + w - 1] (the prefix composite of the next block reads f up to its last step but one);
a clipped one is composed with a padding step (f = +inf, g = -inf) in numpy, and so reads f
at T - 1 too, as the recurrence from u(T) = -inf does. Reversal and shift copy values.

Measured (`runs/K1/`, see the module's commit message and the K1 report for the command):
W3, `(x > 0) U[0,20] (y > 0.5)` at T = 1e5, see the closing paragraph of
`stlc.backends.numba_backend`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from stlc import ir
from stlc.backends.loop_input import loop_input
from stlc.backends.numba_signal import KEEP_BYTES, _windows
from stlc.backends.numpy_backend import NumpyOps
from stlc.backends.scalar import JIT, column_index, helpers, require, template
from stlc.plan import Plan

STAGES = ("winmin", "winmax", "until", "shift", "rev")
"""The instructions that write a buffer; every other one is computed where it is read."""

_UNTIL: dict[str, Any] = {}


def _until_kernel(pick_min: Any, pick_max: Any) -> Any:
    """`until(f, g, n, L, out, pg, pad)`: out[t] = the until over [t, t + L - 1], t < n.

    Windows running past n - 1 are clipped there and composed with a padding step, as
    `stlc.backends.window.until` pads them; `pad` is -inf in the buffers' dtype. `pg` is
    scratch: each block's running prefix composite's g. Whole blocks run as two lanes side by
    side (two dependency chains), as `numba_signal._window_kernel` does.
    """
    nb = require()
    U = nb.uint64
    jit = nb.njit(**JIT)
    mn = nb.njit(inline="always", **JIT)(pick_min)
    mx = nb.njit(inline="always", **JIT)(pick_max)

    def prefix(f: Any, g: Any, pg: Any, s: int, e: int) -> None:
        af = f[s]
        ag = g[s]
        pg[s] = ag
        for i in range(U(s + 1), U(e)):
            ag = mx(ag, mn(af, g[i]))
            af = mn(af, f[i])
            pg[i] = ag

    def suffix(f: Any, g: Any, pg: Any, out: Any, s: int, L: int, whole: int) -> None:
        # (F1, G1) then (_, G2) is max(G1, min(F1, G2)): the suffix composite from t to the
        # block's end, then the next block's prefix to the window's last step
        e = s + L - 1
        sf = f[e]
        sg = g[e]
        if e < whole:
            out[e] = mx(sg, mn(sf, pg[e + L - 1])) if L > 1 else sg
        for k in range(1, L):
            t = e - k
            sg = mx(g[t], mn(f[t], sg))
            sf = mn(f[t], sf)
            if t < whole:  # a window that is one whole block is its suffix
                out[t] = sg if t == s else mx(sg, mn(sf, pg[t + L - 1]))

    def until(f: Any, g: Any, n: int, L: int, out: Any, pg: Any, pad: Any) -> None:
        whole = n - L + 1  # steps 0 .. whole - 1 have whole windows
        one = U(1)
        if whole > 0:
            # forward: each block's composite from its start (blocks of L from 0)
            Q = (n // L) // 2
            o = U(Q * L)
            for b in range(Q):
                i = U(b * L)
                a0f, a0g, a1f, a1g = f[i], g[i], f[o + i], g[o + i]
                pg[i] = a0g
                pg[o + i] = a1g
                i += one
                for _ in range(L - 1):
                    a0g = mx(a0g, mn(a0f, g[i]))
                    a0f = mn(a0f, f[i])
                    a1g = mx(a1g, mn(a1f, g[o + i]))
                    a1f = mn(a1f, f[o + i])
                    pg[i] = a0g
                    pg[o + i] = a1g
                    i += one
            for s in range(2 * Q * L, n, L):
                prefix(f, g, pg, s, min(s + L, n))
            # backward over the blocks whose every step has a whole window, two lanes
            Q = ((whole - L) // L + 1) // 2 if whole >= L and L > 1 else 0
            o = U(Q * L)
            d = U(L - 1)
            for b in range(Q):
                e = U(b * L + L - 1)
                s0f, s0g, s1f, s1g = f[e], g[e], f[o + e], g[o + e]
                out[e] = mx(s0g, mn(s0f, pg[e + d]))
                out[o + e] = mx(s1g, mn(s1f, pg[o + e + d]))
                t = e - one
                for _ in range(L - 2):
                    s0g = mx(g[t], mn(f[t], s0g))
                    s0f = mn(f[t], s0f)
                    s1g = mx(g[o + t], mn(f[o + t], s1g))
                    s1f = mn(f[o + t], s1f)
                    out[t] = mx(s0g, mn(s0f, pg[t + d]))
                    out[o + t] = mx(s1g, mn(s1f, pg[o + t + d]))
                    t -= one
                out[t] = mx(g[t], mn(f[t], s0g))
                out[o + t] = mx(g[o + t], mn(f[o + t], s1g))
            for b in range(2 * Q, (whole - 1) // L + 1):
                suffix(f, g, pg, out, b * L, L, whole)
        u = pad  # clipped windows: the recurrence from the padding step
        for k in range(n - max(whole, 0)):
            t = n - 1 - k
            u = mx(g[t], mn(f[t], u))
            out[t] = u

    prefix, suffix = jit(prefix), jit(suffix)  # what `until` calls
    return jit(until)


def _until() -> dict[str, Any]:
    """The until kernels: `UNTIL` (plain compares, for operands free of NaN) and `UNTIL_NAN`
    (NaN-propagating min/max)."""
    if not _UNTIL:
        nan_min, nan_max = helpers()["_mn"], helpers()["_mx"]
        _UNTIL.update(
            UNTIL=_until_kernel(lambda a, b: a if a < b else b, lambda a, b: a if a > b else b),
            UNTIL_NAN=_until_kernel(nan_min.py_func, nan_max.py_func))
    return _UNTIL


@dataclass(frozen=True, slots=True)
class Stage:
    """One temporal instruction of the plan, writing buffer `W{index}`."""

    kind: str
    dest: int
    params: tuple[ir.Param, ...]


@dataclass(frozen=True, slots=True)
class StagedLoop:
    """What `staged_source` makes of a plan: the loop's source and what its caller passes."""

    source: str
    """`staged_signal(tr, k, out, Ls, P, Q, G, W0, W1, ...)`."""
    consts: list[float]
    """Read from `k` after +inf, -inf and NaN."""
    stages: list[Stage]
    """Stage j writes `W{j}`; a window's or until's length is `Ls[j]`."""
    result_stage: int | None
    """The stage whose buffer is the result (it writes the output row), or None."""


def staged_source(plan: Plan, n_signals: int, *, by_column: bool = False) -> StagedLoop | None:
    """The row-by-row loop computing the whole-signal `plan`; None where it does not fit (a
    t = 0 plan, a column index out of range, an instruction no whole-signal plan holds).

    `tr` is the trace `(B, T, n_signals)`, or (`by_column`) a tuple of `n_signals` arrays
    `(B, T)`, column j of the plan in `tr[j]` (`stlc.backends.loop_input`).
    """
    if plan.at_zero:
        return None
    expr: dict[int, str] = {}  # pointwise: the statement defining v{dest}
    stage_of: dict[int, int] = {}  # dest -> stage index
    stages: list[Stage] = []
    consts: list[float] = []

    def name(a: int) -> str:
        return f"s{stage_of[a]}" if a in stage_of else f"v{a}"

    for ins in plan.instrs:
        d = ins.dest
        if ins.kind == "const":
            expr[d] = f"v{d} = c{len(consts)}"
            consts.append(float(ins.params[0]))
        elif ins.kind == "signal":
            column = column_index(ins, n_signals)
            if column is None:
                return None
            expr[d] = f"v{d} = x{column}[r]" if by_column else f"v{d} = flat[r * S + U({column})]"
        elif ins.kind in ir.POINTWISE:
            expr[d] = f"v{d} = {template(ins.kind).format(*(name(a) for a in ins.args))}"
        elif ins.kind in STAGES:
            params = ins.params
            if ins.kind == "shift":
                if not (isinstance(params[0], int) and params[0] >= 1):
                    return None
                params = (params[0], len(consts))  # the fill travels in `k`
                consts.append(float(ins.params[1]))
            stage_of[d] = len(stages)
            stages.append(Stage(ins.kind, d, params))
        else:
            return None

    def closure(value: int, pad: str) -> tuple[list[str], str]:
        """The statements computing plan value `value` at step `r` (reading earlier stages'
        buffers there), and the name holding it."""
        if value in stage_of:
            j = stage_of[value]
            return [f"{pad}s{j} = W{j}[r]"], f"s{j}"
        need: set[int] = set()
        stack = [value]
        while stack:
            d = stack.pop()
            if d not in need and d not in stage_of:
                need.add(d)
                stack.extend(plan.instrs[d].args)
        read = sorted({stage_of[a] for d in need for a in plan.instrs[d].args if a in stage_of})
        return ([f"{pad}s{j} = W{j}[r]" for j in read]
                + [pad + expr[d] for d in sorted(need)]), f"v{value}"

    result = plan.result
    result_stage = stage_of.get(result)
    ws = "".join(f", W{j}" for j in range(len(stages)))
    shape = "tr[0].shape" if by_column else "tr.shape"
    row = ([f"        x{j} = tr[{j}][b]" for j in range(n_signals)] if by_column
           else ["        flat = tr[b].reshape(-1)"])
    lines = [f"def staged_signal(tr, k, out, Ls, P, Q, G{ws}):",
             "    PINF = k[0]", "    NINF = k[1]", "    NAN = k[2]",
             f"    rows = {shape}[0]", f"    T = {shape}[1]", "    TU = U(T)",
             f"    S = U({n_signals})",
             *(f"    c{i} = k[{3 + i}]" for i in range(len(consts))),
             "    for b in range(rows):", *row]
    if result_stage is not None:
        lines.append(f"        W{result_stage} = out[b]")
    pad = "        "
    inner = pad + "    "
    for j, stage in enumerate(stages):
        args = plan.instrs[stage.dest].args
        if stage.kind in ("winmin", "winmax"):
            body, v = closure(args[0], inner)
            kind = stage.kind[3:].upper()
            lines += [f"{pad}bad = False", f"{pad}for r in range(U(0), TU):", *body,
                      f"{inner}P[r] = {v}", f"{inner}bad |= {v} != {v}",
                      f"{pad}if bad:", f"{pad}    VH_{kind}_NAN(P, T, Ls[{j}], W{j}, G)",
                      f"{pad}else:", f"{pad}    VH_{kind}(P, T, Ls[{j}], W{j}, G)"]
        elif stage.kind == "until":
            body_f, vf = closure(args[0], inner)
            body_g, vg = closure(args[1], inner)
            body = body_f + [x for x in body_g if x not in body_f]
            lines += [f"{pad}bad = False", f"{pad}for r in range(U(0), TU):", *body,
                      f"{inner}P[r] = {vf}", f"{inner}Q[r] = {vg}",
                      f"{inner}bad |= ({vf} != {vf}) | ({vg} != {vg})",
                      f"{pad}if bad:", f"{pad}    UNTIL_NAN(P, Q, T, Ls[{j}], W{j}, G, NINF)",
                      f"{pad}else:", f"{pad}    UNTIL(P, Q, T, Ls[{j}], W{j}, G, NINF)"]
        elif stage.kind == "shift":
            body, v = closure(args[0], inner + "    ")
            k, fill = stage.params
            lines += [f"{pad}K = U({int(k)})", f"{pad}fill = c{int(fill)}",
                      f"{pad}for t in range(U(0), TU):",
                      f"{inner}if t + K < TU:", f"{inner}    r = t + K", *body,
                      f"{inner}    W{j}[t] = {v}",
                      f"{inner}else:", f"{inner}    W{j}[t] = fill"]
        else:  # rev
            body, v = closure(args[0], inner)
            lines += [f"{pad}for t in range(U(0), TU):", f"{inner}r = TU - U(1) - t", *body,
                      f"{inner}W{j}[t] = {v}"]
    if result_stage is None:
        body, v = closure(result, inner)
        lines += [f"{pad}o = out[b]", f"{pad}for r in range(U(0), TU):", *body,
                  f"{inner}o[r] = {v}"]
    return StagedLoop("\n".join(lines) + "\n", consts, stages, result_stage)


class StagedSignal:
    """The staged whole-signal kernel of a plan, compiled for both layouts of
    `stlc.backends.loop_input` (the whole C-ordered trace; the plan's columns apart, for
    mappings and strided arrays: `by_column`, the same loop over the remapped plan), with
    the numpy kernel for whatever neither takes (mixed dtypes, inputs the generic path
    should diagnose)."""

    def __init__(self, loop: StagedLoop, n_signals: int, generic: Any, *,
                 by_column: StagedLoop | None = None,
                 reads: tuple[tuple[int, str], ...] = ()) -> None:
        nb = require()
        self.loop = loop
        self.source = loop.source
        self.by_column_source = None if by_column is None else by_column.source
        self._fn = self._compile(nb, loop.source)
        self._by_column: Any = None if by_column is None else self._compile(nb, by_column.source)
        self._k = {dt: np.array([math.inf, -math.inf, math.nan, *loop.consts], dtype=dt)
                   for dt in (np.float32, np.float64)}
        self._s = n_signals
        self._reads = reads
        self._generic = generic
        self._asarray = NumpyOps().asarray  # the generic kernel's conversion, exactly
        self._spare: dict[tuple[Any, int], list[list[np.ndarray]]] = {}

    @staticmethod
    def _compile(nb: Any, source: str) -> Any:
        namespace: dict[str, Any] = {**helpers(), **_windows(), **_until(),
                                     "U": nb.uint64}
        exec(compile(source, "<stlc staged signal>", "exec"), namespace)
        return nb.njit(**JIT)(namespace["staged_signal"])

    def lengths(self, steps: int) -> list[int]:
        """Per stage, its window's length in steps: w + 1, or for a window over the rest of
        the trace T (min/max) and T + 1 (until: every window clipped and padded, as numpy's);
        0 where the stage is no window."""
        out = []
        for stage in self.loop.stages:
            if stage.kind in ("winmin", "winmax", "until"):
                w = float(stage.params[0])
                if w <= steps - 1:
                    out.append(int(w) + 1)
                else:
                    out.append(steps + 1 if stage.kind == "until" else steps)
            else:
                out.append(0)
        return out

    def _buffers(self, dtype: Any, steps: int) -> list[np.ndarray]:
        stack = self._spare.get((dtype, steps))
        if stack:
            try:
                return stack.pop()
            except IndexError:  # another thread took the last set
                pass
        return [np.empty(steps, dtype=dtype) for _ in range(3 + len(self.loop.stages))]

    def _keep(self, dtype: Any, steps: int, buffers: list[np.ndarray]) -> None:
        if buffers[0].nbytes > KEEP_BYTES:
            return
        if (dtype, steps) not in self._spare and len(self._spare) >= 4:
            self._spare.clear()  # a new trace length: drop the old sizes' sets
        self._spare.setdefault((dtype, steps), []).append(buffers)

    def __call__(self, trace: Any) -> Any:
        got = loop_input(trace, self._asarray, self._s, self._reads)
        if got is None or (got.array is None and self._by_column is None):
            return self._generic(trace)
        tr, fn = (got.array, self._fn) if got.array is not None else (
            got.columns, self._by_column)
        steps = got.steps
        buffers = self._buffers(got.dtype, steps)
        out = np.empty((got.rows, steps), dtype=got.dtype)
        try:
            fn(tr, self._k[got.dtype], out, np.array(self.lengths(steps), dtype=np.int64),
               *buffers)
        finally:
            self._keep(got.dtype, steps, buffers)
        return out.reshape(*got.lead, steps)


__all__ = ["STAGES", "Stage", "StagedLoop", "StagedSignal", "staged_source"]
