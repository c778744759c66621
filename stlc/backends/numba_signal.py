"""Whole robustness signals of window specs, tile by tile in one compiled loop (`numba`).

What goes in: a whole-signal plan (`stlc.plan.schedule(..., at_zero=False)`) made of
pointwise work and windows: bounded or unbounded `always`/`eventually` (`winmin`/`winmax`,
also under a `shift`, as an `[a, b]` interval lowers), `next` and point intervals (a shift:
a one-step window at an offset), over pointwise work on the trace columns or over other
windows: the shape of `G[0,100](x < 0.5) and F[0,50](y > 0.2)`, of `eventually always` and of
every shipped task spec; and `until` over [0, b] or [0, inf) (`f until[0,b] g`, and
`release`, which lowers to it under `neg`), as a window of two operands. Not the past
operators, nor until over [a, b] with a > 0 (they lower to reversals: time runs backwards
there; `stlc.backends.numba_staged` computes those plans compiled, a row at a time, with
buffers T long), nor shifts with a finite fill (the same). Traces `(B, T, S)` or their
columns apart (a mapping's signals, a strided array's columns: `stlc.backends.loop_input`),
float32 or float64.
What comes out: the robustness signal `(B, T)`, equal to the numpy backend's.

How. Time is cut into tiles of `C` steps. Each window is computed over the steps of the tile
its readers need (the result needs its windows over the tile; a window needed over steps
[lo, hi) needs its operand, and so the windows that reads, over [lo + a, hi + a + L - 1)
for offset a and length L; `FusedSignal.ranges`), inner windows first: one loop over the
trace rows computes the operands of the windows that share readers and offset, each window
then runs van Herk/Gil-Werman over its buffer (running min/max forward and backward inside
blocks of the window's length L, then one min/max of the two per step: O(1) a step whatever
L is, two blocks side by side so that two dependency chains overlap); and one loop over the
tile's steps does the result's pointwise work and writes the output. Nothing T long is
written but the output. The tile buffers are kept between calls: fresh pages cost more than
the computation (a fresh 8 MB array faults in at ~7 us a page on the team's machine, ~15 ms,
against ~3 ms for the whole W2 kernel).

Why it is numpy's values: a window over [t, t + w] clipped at T - 1 reads the operand only up
to min(t + w, T - 1), and the tile's buffer holds the operand exactly there (it ends at T
where the trace does); min and max are exact, so the order they are taken in cannot matter.
NaN: the chains use a plain `<` (one instruction, no NaN check); a tile whose operand holds a
NaN runs the NaN-propagating variant instead, so a NaN spreads to exactly the windows that
read it, as in numpy. Indices are unsigned where it matters: numba then drops its
negative-index checks, which otherwise keep LLVM from vectorising.

Until (`_until_kernel`). A step s is the map x -> max(g(s), min(f(s), x)) and the until at t
is its window's composite applied to -inf (`stlc.backends.window.until`). In van Herk's form:
in blocks of L = w + 1 steps from 0, each block's prefix composites forward, its suffix
composites backward, and one composition of the two a step, (F1, G1) then (_, G2) is
max(G1, min(F1, G2)): O(1) a step whatever L is, two blocks side by side. The composite is
the same map however it is bracketed (min and max are exact), and a whole window reads what
numpy's doubling reads: g over [t, t + w], f over [t, t + w - 1]. Windows clipped at the end
(all of them when w > T - 1) are composed with numpy's padding step (f = +inf, g = -inf), so
they read f at T - 1 too: the recurrence u(t) = max(g(t), min(f(t), u(t + 1))) from
u(T) = -inf over the last L - 1 steps. The buffer ends at T exactly where a window it holds
is clipped, as for min/max. NaN: the plain variant when neither operand holds one in the
tile, else the NaN-propagating one, where a value is NaN exactly when one it reads is.
Measured, W3 (`(x > 0) U[0,20] (y > 0.5)`, T = 1e5, `OMP_NUM_THREADS=1 nice -n 10
.venv/bin/python benchmarks/bench_kernels.py --only W3 --only W2 --libraries stlc-numba`,
2026-12-23, load 5.6-6.5 on the 2-core box): 300 us, 7.3x the floor (41 us), against
773 us, 23.9x, when it ran the numpy op table (load 3.9); W2 unchanged (4.1 / 3.6 / 4.2 ms
at w = 10 / 100 / 1000 against 3.9 / 3.4 / 3.3 ms before, within the load's noise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from stlc import ir
from stlc.backends.loop_input import loop_input
from stlc.backends.numba_windows import untils, windows
from stlc.backends.numpy_backend import NumpyOps
from stlc.backends.scalar import JIT, column_index, helpers, require, template
from stlc.plan import Plan

TILE = 65536
"""Steps per tile (measured on W2 at T = 1e6: 4096-step tiles were 15-35 % slower)."""
KEEP_BYTES = 4 << 20
"""Tile buffers up to this size (each) are kept for the next call; larger ones are freed."""


# --------------------------------------------------------------------------------------------
# The fused signal loop
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Window:  # hashable: equal windows are computed once
    """min (`kind="min"`) or max of the plan value `operand` over [t + offset, t + offset + w]
    (clipped at T - 1; past T - 1 altogether: the kind's identity, as `shift` fills it); or
    (`kind="until"`, offset 0) the until of `operand` (f) and `second` (g) over [t, t + w]."""

    kind: str
    operand: int
    w: float
    offset: int
    second: int = -1


@dataclass(frozen=True, slots=True)
class SignalLoop:
    """What `signal_source` makes of a plan: the loop's source and what its caller passes."""

    source: str
    """`fused_signal(tr, k, out, Ls, LO, EXT, C, G, P0, R0, P1, R1, ...)`."""
    consts: list[float]
    """Read from `k` after +inf, -inf and NaN."""
    windows: list[Window]
    """Window j's length is `Ls[j]`; its values for the tile's steps [LO[j], n + EXT[j]) (from
    the tile's start; n is the tile's length) are in R{j}."""
    reads: list[tuple[int, ...]]
    """The windows window j's operand reads."""
    root_reads: tuple[int, ...]
    """The windows the result reads."""
    depth: list[int]
    """1 + the deepest window each window's operand reads (1: it reads none)."""


def signal_source(plan: Plan, n_signals: int, *, by_column: bool = False) -> SignalLoop | None:
    """The tiled loop computing the whole-signal `plan`; None where the plan does not fit.

    `tr` is the trace `(B, T, n_signals)`, or (`by_column`) a tuple of `n_signals` arrays
    `(B, T)`, column j of the plan in `tr[j]` (`stlc.backends.loop_input`): then a row's
    step `t` of column j is `x{j}[t]` (the stride `S` is 1).

    Levels: 0 is pointwise work on the columns (computed where it is read, from the trace
    row); 2 is a window: a `winmin`/`winmax`, or a `shift` (a one-step window at an offset,
    its fill the kind's identity; on a window of that kind, the window moved), of any value
    here; or an `until` (a window of two operands, f and g, at offset 0); 1 is pointwise work
    reading windows. Reversal (past operators) and shifts with a finite fill are not taken.
    """
    if plan.at_zero:
        return None
    level: dict[int, int] = {}  # dest -> 0 | 1 | 2
    expr: dict[int, str] = {}  # levels 0 and 1: the statement defining v{dest}
    direct: dict[int, set[int]] = {}  # levels 0 and 1: the windows its statement reads
    window_of: dict[int, Window] = {}  # level 2
    slot: dict[Window, int] = {}  # the windows something reads, numbered as first read
    consts: list[float] = []

    def read(a: int) -> str:
        if level[a] != 2:
            return f"v{a}"
        return f"w{slot.setdefault(window_of[a], len(slot))}"

    for ins in plan.instrs:
        d = ins.dest
        if ins.kind == "const":
            level[d], direct[d] = 0, set()
            expr[d] = f"v{d} = c{len(consts)}"
            consts.append(float(ins.params[0]))
        elif ins.kind == "signal":
            column = column_index(ins, n_signals)
            if column is None:
                return None
            level[d], direct[d] = 0, set()
            expr[d] = f"v{d} = x{column}[r]" if by_column else f"v{d} = flat[r + U({column})]"
        elif ins.kind in ir.POINTWISE:
            level[d] = 0 if all(level[a] == 0 for a in ins.args) else 1
            names = [read(a) for a in ins.args]
            direct[d] = {int(x[1:]) for x in names if x[0] == "w"}
            expr[d] = f"v{d} = {template(ins.kind).format(*names)}"
        elif ins.kind in ("winmin", "winmax"):
            level[d] = 2
            window_of[d] = Window(ins.kind[3:], ins.args[0], float(ins.params[0]), 0)
        elif ins.kind == "until":
            level[d] = 2
            window_of[d] = Window("until", ins.args[0], float(ins.params[0]), 0, ins.args[1])
        elif (ins.kind == "shift" and isinstance(ins.params[0], int) and ins.params[0] >= 1
              and abs(float(ins.params[1])) == math.inf):
            # x(t + k), `fill` past the end: one step at offset k of the kind whose identity
            # is `fill`; a window of that kind under the shift just moves by k (what
            # `always`/`eventually` over [a, b] lower to).
            kind = "min" if float(ins.params[1]) > 0 else "max"
            inner = window_of.get(ins.args[0])
            level[d] = 2
            if inner is not None and inner.kind == kind:
                window_of[d] = Window(kind, inner.operand, inner.w, inner.offset + ins.params[0])
            else:
                window_of[d] = Window(kind, ins.args[0], 0.0, ins.params[0])
        else:
            return None
    result = plan.result
    top = read(result) if level[result] == 2 else f"v{result}"
    # Every window something reads has a slot; so does every window a window's operand reads.
    operand: dict[int, str] = {}
    second: dict[int, str] = {}  # an until's g
    while len(operand) < len(slot):
        for w, j in list(slot.items()):
            if j not in operand:
                operand[j] = read(w.operand)
                if w.kind == "until":
                    second[j] = read(w.second)
    windows = sorted(slot, key=slot.__getitem__)

    def closure(value: str) -> tuple[list[str], list[int]]:
        """The statements computing `value` (`v{dest}` or `w{j}`), in plan order, and the
        windows they read."""
        if value[0] == "w":
            return [], [int(value[1:])]
        need: set[int] = set()
        stack = [int(value[1:])]
        while stack:
            d = stack.pop()
            if d not in need and level[d] != 2:
                need.add(d)
                stack.extend(plan.instrs[d].args)
        wins = sorted({j for d in need for j in direct[d]})
        return [expr[d] for d in sorted(need)], wins

    reads = [tuple(sorted({*closure(operand[j])[1],
                           *(closure(second[j])[1] if j in second else ())}))
             for j in range(len(windows))]
    root_lines, root_reads = closure(top)
    readers: dict[int, set[int]] = {j: set() for j in range(len(windows))}
    for j, ks in enumerate(reads):
        for k in ks:
            readers[k].add(j)
    for k in root_reads:
        readers[k].add(-1)
    # Windows with the same readers and offset need the operand over the same steps: one loop
    # over the trace rows computes all their operands. Groups in order of depth.
    depth: dict[int, int] = {}

    def depth_of(j: int) -> int:  # 1 + the deepest window j's operand reads
        if j not in depth:
            depth[j] = 1 + max((depth_of(k) for k in reads[j]), default=0)
        return depth[j]

    for j in range(len(windows)):
        depth_of(j)
    groups: dict[tuple[frozenset[int], int], list[int]] = {}
    for j, w in enumerate(windows):
        groups.setdefault((frozenset(readers[j]), w.offset), []).append(j)
    order = sorted(groups.values(), key=lambda g: max(depth[j] for j in g))

    def fetch(wins: list[int], pad: str) -> list[str]:
        # windows the result reads start at the tile's first step (LO = 0)
        return [f"{pad}w{j} = R{j}[rel]" if j in root_reads else
                f"{pad}w{j} = R{j}[rel - lo{j}]" for j in wins]

    bufs = "".join(f", P{j}, R{j}" + (f", Q{j}" if j in second else "")
                   for j in range(len(windows)))
    shape = "tr[0].shape" if by_column else "tr.shape"
    row = ([f"        x{j} = tr[{j}][b]" for j in range(n_signals)] if by_column
           else ["        flat = tr[b].reshape(-1)"])
    lines = [f"def fused_signal(tr, k, out, Ls, LO, EXT, C, G{bufs}):",
             "    PINF = k[0]", "    NINF = k[1]", "    NAN = k[2]",
             f"    rows = {shape}[0]", f"    T = {shape}[1]",
             "    S = U(1)  # one column an array" if by_column else
             f"    S = U({n_signals})  # a literal stride: 1.5x faster reads",
             *(f"    c{i} = k[{3 + i}]" for i in range(len(consts))),  # hoisted: no reloads
             *(f"    lo{j} = U(LO[{j}])" for j in range(len(windows))),
             "    for b in range(rows):", *row, "        o = out[b]",
             "        for s in range(0, T, C):", "            e = min(s + C, T)",
             "            n = e - s", "            rem = T - s", "            us = U(s)"]
    pad = " " * 12
    for group in order:
        first = group[0]
        offset = windows[first].offset
        fills = [f"R{j}[i] = {'PINF' if windows[j].kind == 'min' else 'NINF'}" for j in group]
        lines += [f"{pad}cnt = min(n + EXT[{first}], rem) - LO[{first}]",
                  f"{pad}q0 = LO[{first}] + {offset}",
                  f"{pad}if cnt > 0 and q0 < rem:"]
        lines += [f"{pad}    m{j} = min(cnt + Ls[{j}] - 1, rem - q0)" for j in group]
        reach = f"m{first}" if len(group) == 1 else "max(" + ", ".join(f"m{j}" for j in group) + ")"
        lines += [f"{pad}    m = {reach}"]
        lines += [f"{pad}    bad{j} = False" for j in group]
        lines += [f"{pad}    for u in range(U(0), U(m)):", f"{pad}        rel = U(q0) + u",
                  f"{pad}        r = (us + rel) * S"]
        statements: list[str] = []
        wins: set[int] = set()
        for j in group:
            for value in (operand[j], *([second[j]] if j in second else [])):
                more, used = closure(value)
                statements += [x for x in more if x not in statements]
                wins.update(used)
        lines += fetch(sorted(wins), pad + "        ")
        statements.sort(key=lambda x: int(x[1:].split()[0]))  # plan order: "v{dest} = ..."
        lines += [f"{pad}        {x}" for x in statements]
        for j in group:
            v = operand[j]
            lines += [f"{pad}        P{j}[u] = {v}", f"{pad}        bad{j} |= {v} != {v}"]
            if j in second:
                v = second[j]
                lines += [f"{pad}        Q{j}[u] = {v}", f"{pad}        bad{j} |= {v} != {v}"]
        for j in group:
            if j in second:
                name, call = "UNTIL", f"(P{j}, Q{j}, m{j}, Ls[{j}], R{j}, G, NINF)"
            else:
                name, call = f"VH_{windows[j].kind.upper()}", f"(P{j}, m{j}, Ls[{j}], R{j}, G)"
            lines += [f"{pad}    if bad{j}:", f"{pad}        {name}_NAN{call}",
                      f"{pad}    else:", f"{pad}        {name}{call}"]
        lines += [f"{pad}    for i in range(max(min(cnt, rem - q0), 0), cnt):"]
        lines += [f"{pad}        {fill}" for fill in fills]
        lines += [f"{pad}elif cnt > 0:", f"{pad}    for i in range(cnt):"]
        lines += [f"{pad}        {fill}" for fill in fills]
    lines += [f"{pad}for i in range(U(0), U(n)):", f"{pad}    rel = i",
              f"{pad}    r = (us + i) * S"]
    lines += fetch(root_reads, pad + "    ")
    lines += [f"{pad}    {x}" for x in root_lines]
    lines.append(f"{pad}    o[us + i] = {top}")
    return SignalLoop("\n".join(lines) + "\n", consts, windows, reads, tuple(root_reads),
                      [depth[j] for j in range(len(windows))])


def window_length(window: Window, steps: int) -> int:
    """Steps in `window`'s windows on a trace of `steps`: w + 1, or for a window over the
    rest of the trace T (min/max) and T + 1 (until: then every window is clipped and padded,
    as `stlc.backends.window.until` pads them)."""
    if window.w <= steps - 1:
        return int(window.w) + 1
    return steps + 1 if window.kind == "until" else steps


class BufferPool:
    """Sets of scratch arrays of one length, kept between a loop's calls: fresh pages cost
    more than the computation (module docstring). A set is taken by one call at a time (a
    thread that finds the stack empty allocates its own); sets over `KEEP_BYTES` an array are
    not kept, and a fifth (dtype, length) drops the sizes kept so far."""

    def __init__(self) -> None:
        self._spare: dict[tuple[Any, int], list[list[np.ndarray]]] = {}

    def take(self, dtype: Any, size: int, count: int) -> list[np.ndarray]:
        stack = self._spare.get((dtype, size))
        if stack:
            try:
                return stack.pop()
            except IndexError:  # another thread took the last set
                pass
        return [np.empty(size, dtype=dtype) for _ in range(count)]

    def keep(self, dtype: Any, size: int, buffers: list[np.ndarray]) -> None:
        if buffers[0].nbytes > KEEP_BYTES:
            return  # e.g. an unbounded window's single tile, T long: not held between calls
        if (dtype, size) not in self._spare and len(self._spare) >= 4:
            self._spare.clear()  # a new trace length: drop the old sizes' sets
        self._spare.setdefault((dtype, size), []).append(buffers)


class CompiledSignal:
    """A whole-signal loop compiled for both layouts of `stlc.backends.loop_input` (the whole
    C-ordered trace; the plan's columns apart, for mappings and strided arrays: `by_column`,
    the same loop over the remapped plan), with the numpy kernel for whatever neither takes
    (mixed dtypes, inputs the generic path should diagnose). The tiled `FusedSignal` and the
    staged `stlc.backends.numba_staged.StagedSignal` differ in their loop and its buffers."""

    ENTRY = ""
    """the generated function's name in the loop's source"""

    def __init__(self, loop: Any, n_signals: int, generic: Any, *, by_column: Any = None,
                 reads: tuple[tuple[int, str], ...] = ()) -> None:
        nb = require()
        self.loop = loop
        self.source: str = loop.source
        self.by_column_source = None if by_column is None else by_column.source
        self._fn = self._compile(nb, loop.source)
        self._by_column: Any = None if by_column is None else self._compile(nb, by_column.source)
        self._k = {dt: np.array([math.inf, -math.inf, math.nan, *loop.consts], dtype=dt)
                   for dt in (np.float32, np.float64)}
        self._s = n_signals
        self._reads = reads
        self._generic = generic
        self._asarray = NumpyOps().asarray  # the generic kernel's conversion, exactly
        self._pool = BufferPool()

    @classmethod
    def _compile(cls, nb: Any, source: str) -> Any:
        namespace: dict[str, Any] = {**helpers(), **windows(), **untils(), "U": nb.uint64}
        exec(compile(source, f"<stlc {cls.ENTRY}>", "exec"), namespace)
        return nb.njit(**JIT)(namespace[cls.ENTRY])

    def _layout(self, trace: Any) -> tuple[Any, Any, Any] | None:
        """(the `loop_input` view, what the loop reads, the loop built for it), or None where
        the numpy kernel takes the trace."""
        got = loop_input(trace, self._asarray, self._s, self._reads)
        if got is None or (got.array is None and self._by_column is None):
            return None
        if got.array is not None:
            return got, got.array, self._fn
        return got, got.columns, self._by_column


class FusedSignal(CompiledSignal):
    """The fused whole-signal kernel of a plan: tile by tile (module docstring)."""

    ENTRY = "fused_signal"

    def __init__(self, loop: SignalLoop, n_signals: int, generic: Any, *,
                 tile: int = TILE, by_column: SignalLoop | None = None,
                 reads: tuple[tuple[int, str], ...] = ()) -> None:
        super().__init__(loop, n_signals, generic, by_column=by_column, reads=reads)
        self.loop: SignalLoop = loop
        # users before the windows they read, for the ranges each window is needed over
        self._outer_first = sorted(range(len(loop.windows)), key=lambda j: -loop.depth[j])
        self.tile = tile  # steps per tile (tests set it small)

    def ranges(self, lengths: list[int], steps: int) -> tuple[list[int], list[int]]:
        """Per window, the tile steps it is needed over, [LO, n + EXT) from the tile's start:
        the result needs its windows over [0, n); window j needed over [lo, n + ext) needs
        its operand, so the windows that reads, over [lo + offset, n + ext + offset + L - 1)."""
        count = len(self.loop.windows)
        lo, ext = [steps] * count, [0] * count
        for j in self.loop.root_reads:
            lo[j] = 0
        for j in self._outer_first:
            w = self.loop.windows[j]
            for k in self.loop.reads[j]:
                lo[k] = min(lo[k], lo[j] + w.offset)
                ext[k] = min(max(ext[k], ext[j] + w.offset + lengths[j] - 1), steps)
        return lo, ext

    def __call__(self, trace: Any) -> Any:
        laid = self._layout(trace)
        if laid is None:
            return self._generic(trace)
        got, tr, fn = laid
        steps = got.steps
        lengths = [window_length(w, steps) for w in self.loop.windows]
        lo, ext = self.ranges(lengths, steps)
        reach = max((e + n for e, n in zip(ext, lengths, strict=True)), default=1)
        tile = max(self.tile, 4 * reach)
        tile = steps if tile >= steps else tile
        size = min(tile + reach, steps)  # a tile and its windows' reach, never past T
        count = 1 + sum(3 if w.kind == "until" else 2 for w in self.loop.windows)
        buffers = self._pool.take(got.dtype, size, count)
        out = np.empty((got.rows, steps), dtype=got.dtype)
        try:
            fn(tr, self._k[got.dtype], out, np.array(lengths, dtype=np.int64),
               np.array(lo, dtype=np.int64), np.array(ext, dtype=np.int64), tile, *buffers)
        finally:
            self._pool.keep(got.dtype, size, buffers)
        return out.reshape(*got.lead, steps)


__all__ = ["KEEP_BYTES", "TILE", "CompiledSignal", "FusedSignal", "SignalLoop", "Window",
           "signal_source"]
