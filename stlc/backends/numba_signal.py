"""Whole robustness signals of window specs, tile by tile in one compiled loop (`numba`).

What goes in: a whole-signal plan (`stlc.codegen.schedule(..., at_zero=False)`) whose windows
are bounded or unbounded `always`/`eventually` (`winmin`/`winmax`, also under a `shift`, as
an `[a, b]` interval lowers) over pointwise work on the trace columns, combined by pointwise
work: the shape of `G[0,100](x < 0.5) and F[0,50](y > 0.2)` and of most task specs. Traces
`(B, T, S)`, float32 or float64.
What comes out: the robustness signal `(B, T)`, equal to the numpy backend's.

How. Time is cut into tiles of `C` steps. For each tile, one loop over the trace rows computes
every window's operand over the tile and the window's reach beyond it; each window then runs
van Herk/Gil-Werman over that buffer (running min/max forward and backward inside blocks of
the window's length L, then one min/max of the two per step: O(1) a step whatever L is, two
blocks side by side so that two dependency chains overlap); and one loop over the tile's
steps does the root's pointwise work and writes the output. Nothing T long is written but the
output. The tile buffers are kept between calls: fresh pages cost more than the computation
(a fresh 8 MB array faults in at ~7 us a page on the team's machine, ~15 ms, against ~3 ms for
the whole W2 kernel).

Why it is numpy's values: a window over [t, t + w] clipped at T - 1 reads the operand only up
to min(t + w, T - 1), and the tile's buffer holds the operand exactly there (it ends at T
where the trace does); min and max are exact, so the order they are taken in cannot matter.
NaN: the chains use a plain `<` (one instruction, no NaN check); a tile whose operand holds a
NaN runs the NaN-propagating variant instead, so a NaN spreads to exactly the windows that
read it, as in numpy. Indices are unsigned where it matters: numba then drops its
negative-index checks and LLVM vectorises the pointwise loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from stlc import ir
from stlc.backends.numba_backend import BINARY, JIT, UNARY, helpers, require
from stlc.codegen import Plan

TILE = 65536
"""Steps per tile (measured on W2 at T = 1e6: 4096-step tiles were 15-35 % slower)."""
KEEP_BYTES = 4 << 20
"""Tile buffers up to this size (each) are kept for the next call; larger ones are freed."""


# --------------------------------------------------------------------------------------------
# van Herk/Gil-Werman windows over one buffer
# --------------------------------------------------------------------------------------------

_WINDOWS: dict[str, Any] = {}


def _window_kernel(pick: Any) -> Any:
    """`window(x, n, L, out, g)`: out[t] = pick over x[t .. min(t + L - 1, n - 1)], t < n.

    `g` is scratch (the running pick from each block's start). Blocks of L steps from 0; the
    first 2 * Q whole blocks run as two lanes of Q blocks each, side by side (two dependency
    chains; four lanes measured the same at L >= 51 and 1.5x slower at L = 11).
    """
    nb = require()
    U = nb.uint64
    pick = nb.njit(inline="always", **JIT)(pick)

    def block_prefix(x: Any, g: Any, s: int, e: int) -> None:
        a = x[s]
        for i in range(s, e):
            a = pick(a, x[i])
            g[i] = a

    def block_suffix(x: Any, g: Any, out: Any, s: int, e: int, whole: int, L: int) -> None:
        a = x[e - 1]
        for k in range(e - s):
            t = e - 1 - k
            a = pick(a, x[t])
            if t < whole:
                out[t] = pick(a, g[t + L - 1])

    def window(x: Any, n: int, L: int, out: Any, g: Any) -> None:
        if n <= L:  # every window runs to the end: one running pick from the end
            a = x[n - 1]
            for k in range(n):
                t = n - 1 - k
                a = pick(a, x[t])
                out[t] = a
            return
        Q = (n // L) // 2
        M = Q * L
        o1 = U(M)
        one = U(1)
        for b in range(Q):  # forward runs: g = pick from the block's start
            i = U(b * L)
            a0 = x[i]
            a1 = x[o1 + i]
            for _ in range(L):
                a0 = pick(a0, x[i])
                a1 = pick(a1, x[o1 + i])
                g[i] = a0
                g[o1 + i] = a1
                i += one
        for s in range(2 * M, n, L):
            block_prefix(x, g, s, min(s + L, n))
        # backward runs, each step finished at once: pick(run to the block's end, g at the
        # window's last step, which lies in the next block). Steps t < whole have whole windows.
        whole = n - L + 1
        q = Q if (n - 2 * M >= L - 1 or Q == 0) else Q - 1
        d = U(L - 1)
        for bb in range(q):
            i = U((q - 1 - bb) * L + L - 1)
            a0 = x[i]
            a1 = x[o1 + i]
            for _ in range(L):
                a0 = pick(a0, x[i])
                a1 = pick(a1, x[o1 + i])
                out[i] = pick(a0, g[i + d])
                out[o1 + i] = pick(a1, g[o1 + i + d])
                i -= one
        if q < Q:  # each lane's last block reaches past the lanes: one at a time
            for lane in range(2):
                s = lane * M + q * L
                block_suffix(x, g, out, s, s + L, whole, L)
        for s in range(2 * M, whole, L):
            block_suffix(x, g, out, s, min(s + L, n), whole, L)
        a = x[n - 1]  # the last L - 1 steps: windows clipped at the end, one running pick
        for k in range(n - max(whole, 0)):
            t = n - 1 - k
            a = pick(a, x[t])
            out[t] = a

    jit = nb.njit(**JIT)
    block_prefix, block_suffix = jit(block_prefix), jit(block_suffix)  # what `window` calls
    return jit(window)


def _windows() -> dict[str, Any]:
    if not _WINDOWS:
        nan_min, nan_max = helpers()["_mn"], helpers()["_mx"]
        _WINDOWS.update(
            VH_MIN=_window_kernel(lambda a, b: a if a < b else b),
            VH_MAX=_window_kernel(lambda a, b: a if a > b else b),
            VH_MIN_NAN=_window_kernel(nan_min.py_func),
            VH_MAX_NAN=_window_kernel(nan_max.py_func))
    return _WINDOWS


# --------------------------------------------------------------------------------------------
# The fused signal loop
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Window:  # hashable: equal windows are computed once
    """min (`kind="min"`) or max of the plan value `operand` over [t + offset, t + offset + w]
    (clipped at T - 1; past T - 1 altogether: the kind's identity, as `shift` fills it)."""

    kind: str
    operand: int
    w: float
    offset: int


def signal_source(plan: Plan, n_signals: int) -> tuple[str, list[float], list[Window]] | None:
    """Python source of `fused_signal(tr, k, out, Ls, C, G, P0, R0, P1, R1, ...)` computing
    the whole-signal `plan`, its constants (read from `k` after +inf, -inf and NaN), and its
    windows (`Ls[j]` is window j's length, clipped to T); None where the plan does not fit.

    Levels: 0 is pointwise work on the columns (computed where it is read, from the trace
    row), a window is a `winmin`/`winmax` of a level-0 value, optionally under a `shift` that
    fills with the window's identity; 1 is pointwise work on windows. Nothing else is taken.
    """
    if plan.at_zero:
        return None
    level: dict[int, int] = {}  # dest -> 0 | 1 | 2 (2: a window)
    expr: dict[int, str] = {}  # levels 0 and 1: the statement defining v{dest}
    window_of: dict[int, Window] = {}  # level 2
    slot: dict[Window, int] = {}  # the windows something reads, numbered as they are first read
    consts: list[float] = []

    def read(a: int) -> str:
        if level[a] != 2:
            return f"v{a}"
        return f"w{slot.setdefault(window_of[a], len(slot))}"

    for ins in plan.instrs:
        d = ins.dest
        if ins.kind == "const":
            level[d] = 0
            expr[d] = f"v{d} = k[{3 + len(consts)}]"
            consts.append(float(ins.params[0]))
        elif ins.kind == "signal":
            column = ins.params[0]
            if not isinstance(column, int) or not 0 <= column < n_signals:
                return None
            level[d] = 0
            expr[d] = f"v{d} = flat[r + U({column})]"
        elif ins.kind in ir.POINTWISE:
            level[d] = 0 if all(level[a] == 0 for a in ins.args) else 1
            template = BINARY.get(ins.kind) or UNARY[ins.kind]
            expr[d] = f"v{d} = {template.format(*(read(a) for a in ins.args))}"
        elif ins.kind in ("winmin", "winmax") and level[ins.args[0]] == 0:
            level[d] = 2
            window_of[d] = Window(ins.kind[3:], ins.args[0], float(ins.params[0]), 0)
        elif (ins.kind == "shift" and level[ins.args[0]] in (0, 2)
              and isinstance(ins.params[0], int) and ins.params[0] >= 1
              and abs(float(ins.params[1])) == math.inf):
            # x(t + k), `fill` past the end: a window of one step at offset k whose kind has
            # `fill` as its identity; a window under a shift moves by k (its identity must be
            # the fill: what `always`/`eventually` over [a, b] lower to).
            kind = "min" if float(ins.params[1]) > 0 else "max"
            inner = window_of.get(ins.args[0], Window(kind, ins.args[0], 0.0, 0))
            if inner.kind != kind:
                return None
            level[d] = 2
            window_of[d] = Window(kind, inner.operand, inner.w, inner.offset + ins.params[0])
        else:
            return None
    result = plan.result
    if level[result] == 2:
        read(result)
    windows = sorted(slot, key=slot.__getitem__)

    def closure(dests: set[int]) -> list[int]:
        """The level-0 and level-1 instructions computing `dests`, in plan order (windows,
        level 2, are read from their tile buffers)."""
        need, stack = set(), list(dests)
        while stack:
            d = stack.pop()
            if d not in need and level[d] != 2:
                need.add(d)
                stack.extend(plan.instrs[d].args)
        return sorted(need)

    bufs = "".join(f", P{j}, R{j}" for j in range(len(windows)))
    lines = [f"def fused_signal(tr, k, out, Ls, C, G{bufs}):",
             "    PINF = k[0]", "    NINF = k[1]", "    NAN = k[2]",
             "    rows = tr.shape[0]", "    T = tr.shape[1]",
             f"    S = U({n_signals})  # a literal stride: 1.5x faster reads",
             "    for b in range(rows):", "        flat = tr[b].reshape(-1)", "        o = out[b]",
             "        for s in range(0, T, C):", "            e = min(s + C, T)",
             "            n = e - s"]
    pad = " " * 12
    for offset in sorted({w.offset for w in windows}):
        group = [j for j, w in enumerate(windows) if w.offset == offset]
        reach = f"Ls[{group[0]}]" if len(group) == 1 else \
            "max(" + ", ".join(f"Ls[{j}]" for j in group) + ")"
        lines += [f"{pad}lo = s + {offset}", f"{pad}if lo < T:",
                  f"{pad}    m = min(e + {offset} + {reach} - 1, T) - lo"]
        lines += [f"{pad}    bad{j} = False" for j in group]
        lines += [f"{pad}    for i in range(U(0), U(m)):", f"{pad}        r = (U(lo) + i) * S"]
        lines += [f"{pad}        {expr[d]}" for d in closure({windows[j].operand for j in group})]
        for j in group:
            v = f"v{windows[j].operand}"
            lines += [f"{pad}        P{j}[i] = {v}", f"{pad}        bad{j} |= {v} != {v}"]
        for j in group:
            kind = windows[j].kind.upper()
            lines += [f"{pad}    m{j} = min(e + {offset} + Ls[{j}] - 1, T) - lo",
                      f"{pad}    if bad{j}:",
                      f"{pad}        VH_{kind}_NAN(P{j}, m{j}, Ls[{j}], R{j}, G)",
                      f"{pad}    else:",
                      f"{pad}        VH_{kind}(P{j}, m{j}, Ls[{j}], R{j}, G)"]
        fills = [f"R{j}[i] = {'PINF' if windows[j].kind == 'min' else 'NINF'}" for j in group]
        lines += [f"{pad}    for i in range(min(n, T - lo), n):"]
        lines += [f"{pad}        {fill}" for fill in fills]
        lines += [f"{pad}else:", f"{pad}    for i in range(n):"]
        lines += [f"{pad}        {fill}" for fill in fills]
    lines += [f"{pad}us = U(s)", f"{pad}for i in range(U(0), U(n)):",
              f"{pad}    r = (us + i) * S"]
    lines += [f"{pad}    w{j} = R{j}[i]" for j in range(len(windows))]
    if level[result] == 2:
        lines.append(f"{pad}    o[us + i] = w{slot[window_of[result]]}")
    else:
        lines += [f"{pad}    {expr[d]}" for d in closure({result})]
        lines.append(f"{pad}    o[us + i] = v{result}")
    return "\n".join(lines) + "\n", consts, windows


class FusedSignal:
    """The fused whole-signal kernel of a plan, with the numpy kernel for whatever it does not
    take (mappings, other dtypes, shapes the generic path should diagnose)."""

    def __init__(self, source: str, consts: list[float], windows: list[Window],
                 n_signals: int, generic: Any, *, tile: int = TILE) -> None:
        nb = require()
        namespace: dict[str, Any] = {**helpers(), **_windows(), "U": nb.uint64}
        exec(compile(source, "<stlc fused signal>", "exec"), namespace)
        self.source = source
        self._fn = nb.njit(**JIT)(namespace["fused_signal"])
        self._k = {dt: np.array([math.inf, -math.inf, math.nan, *consts], dtype=dt)
                   for dt in (np.float32, np.float64)}
        self._windows = windows
        self._s = n_signals
        self._generic = generic
        self.tile = tile  # steps per tile (tests set it small)
        self._spare: dict[tuple[Any, int], list[list[np.ndarray]]] = {}

    def _buffers(self, dtype: Any, size: int) -> list[np.ndarray]:
        stack = self._spare.get((dtype, size))
        if stack:
            try:
                return stack.pop()
            except IndexError:  # another thread took the last set
                pass
        return [np.empty(size, dtype=dtype) for _ in range(1 + 2 * len(self._windows))]

    def _keep(self, dtype: Any, size: int, buffers: list[np.ndarray]) -> None:
        if buffers[0].nbytes > KEEP_BYTES:
            return  # an unbounded window's single tile is T long: not held between calls
        if (dtype, size) not in self._spare and len(self._spare) >= 4:
            self._spare.clear()  # a new trace length: drop the old sizes' sets
        self._spare.setdefault((dtype, size), []).append(buffers)

    def __call__(self, trace: Any) -> Any:
        if (not isinstance(trace, np.ndarray) or trace.ndim < 2 or trace.shape[-1] != self._s
                or trace.shape[-2] < 1 or trace.dtype not in (np.float32, np.float64)):
            return self._generic(trace)
        steps = trace.shape[-2]
        tr = np.ascontiguousarray(trace.reshape(-1, steps, self._s))
        lengths = np.array([steps if w.w >= steps - 1 else int(w.w) + 1 for w in self._windows],
                           dtype=np.int64)
        longest = int(lengths.max()) if len(lengths) else 1
        tile = max(self.tile, 4 * longest)
        tile = steps if tile >= steps else tile
        size = min(tile + longest, steps)  # a tile and its windows' reach, never past T
        dtype = trace.dtype.type
        buffers = self._buffers(dtype, size)
        out = np.empty((tr.shape[0], steps), dtype=trace.dtype)
        try:
            self._fn(tr, self._k[dtype], out, lengths, tile, *buffers)
        finally:
            self._keep(dtype, size, buffers)
        return out.reshape(*trace.shape[:-2], steps)


__all__ = ["KEEP_BYTES", "TILE", "FusedSignal", "Window", "signal_source"]
