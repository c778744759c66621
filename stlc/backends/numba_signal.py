"""Whole robustness signals of any spec, tile by tile in one compiled loop (`numba`).

What goes in: a whole-signal plan (`stlc.plan.schedule(..., at_zero=False)`) of pointwise
work and windows: bounded or unbounded future min/max windows (`winmin`/`winmax`, also under
a `shift`, as an `[a, b]` interval lowers), one-step and point shifts (a shift: a one-step
window at an offset, its fill the kind's identity or any constant), over pointwise work on
the trace columns or over other windows: the shape of a bound over 100 steps beside a reach
within 50, of a window of windows and of every shipped task spec; `until` (and its dual,
which lowers to it under `neg`) as a window of two operands; and the past windows (min, max
and `until` looking back) and `until` over [a, b] with a > 0, which lower to reversals
(`rev`) around future windows: a reversal computes nothing here, it flips the
time the values under it are read in (`time_frames`), and a window in reversed time is a
past window (below). Left to `stlc.backends.numba_staged`: plans with unbounded windows
both ways in time (below), and plans that need one value in both times (no lowering makes
one). Traces `(B, T, S)` or their columns apart (a
mapping's signals, a strided array's columns: `stlc.backends.loop_input`), float32 or
float64.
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

Past windows. A window over a reversed value is, in forward time, over [t - a - w, t - a]
(an until's composite runs from t back to t - w: the past `until`), clipped at step 0 as a
future one is at T - 1. Its ranges are mirrored (needed over [lo, hi), it needs its operand over
[lo - a - L + 1, hi - a)), and the same kernels run over a buffer filled from the operand's
last needed step back: the buffer ends exactly where the trace starts when it is clipped,
so the clipping, the until's padding step and the NaN rules are the future ones, mirrored.

Unbounded windows (w = inf: past or future min, max and `until` without a bound) would need
their operand from the trace's start (or to its end) in every tile. They are scans instead
(`SignalLoop.carried`): the running min/max, or the until's recurrence u(t) = max(g(t),
min(f(t), u(t -/+ 1))) from -inf, over the steps the tile needs, from a state carried from tile
to tile: forward for past windows, and, with the tiles visited from the last to the first,
backward for future ones. A plan with unbounded windows both ways (an unbounded future min
beside an unbounded past max) would need a sweep each way and a T-long buffer between them: not
built, such plans are left to `stlc.backends.numba_staged` (one T-long tile here would hold
more T-long buffers than its stages do). The scans use the NaN-propagating min/max. A shift
over windows (what `until` over [a, b] with a > 0 and its past mirror lower to, and a one-step
shift) is no pass of its own: its readers compute its operand at the shifted step.
Measured (`OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/bench_numba_operators.py
--steps 1e5,1e7 --numpy-up-to 1e5`, a fresh process a cell, 2026-12-23, load 7.3-8.8 on the
2-core box; x the floor np.min over the same array; before: the staged loop, 8e27ea6), at
T = 1e5 / 1e7 (the script's rows, by what they compute): the past `until` over [0,20] 7.4x /
4.3x (before 9.4x / 11.2x), over [5,20] 14.9x / 7.5x (18.3x / 54x), the future `until` over
[5,20] 15.5x / 7.0x (21.8x / 20.6x), the past min over [0,20] 5.4x / 3.8x, the unbounded past
max 5.0x / 2.9x, the unbounded past `until` 6.9x / 3.6x; peak extra memory (VmHWM) 0.4-2.4 MB
at both lengths, against 152-534 MB at T = 1e7 on the staged loop.

The `until` kernel (`_until_kernel`). A step s is the map x -> max(g(s), min(f(s), x)) and the
until at t is its window's composite applied to -inf (`stlc.backends.window.until`). In van
Herk's form: in blocks of L = w + 1 steps from 0, each block's prefix composites forward, its
suffix composites backward, and one composition of the two a step, (F1, G1) then (_, G2) is
max(G1, min(F1, G2)): O(1) a step whatever L is, two blocks side by side. The composite is the
same map however it is bracketed (min and max are exact), and a whole window reads what numpy's
doubling reads: g over [t, t + w], f over [t, t + w - 1]. Windows clipped at the end (all of
them when w > T - 1) are composed with numpy's padding step (f = +inf, g = -inf), so they read
f at T - 1 too: the recurrence u(t) = max(g(t), min(f(t), u(t + 1))) from u(T) = -inf over the
last L - 1 steps. The buffer ends at T exactly where a window it holds is clipped, as for
min/max. NaN: the plain variant when neither operand holds one in the tile, else the
NaN-propagating one, where a value is NaN exactly when one it reads is.
Measured, W3 (a future `until` over [0,20] of x > 0 and y > 0.5, T = 1e5, `OMP_NUM_THREADS=1
nice -n 10 .venv/bin/python benchmarks/bench_kernels.py --only W3 --only W2 --libraries
stlc-numba`, 2026-12-23, load 5.6-6.5 on the 2-core box): 300 us, 7.3x the floor (41 us),
against 773 us, 23.9x, when it ran the numpy op table (load 3.9); W2 unchanged (4.1 / 3.6 /
4.2 ms at w = 10 / 100 / 1000 against 3.9 / 3.4 / 3.3 ms before, within the load's noise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stlc import ir
from stlc.backends.loop_input import constant_tables, loop_input
from stlc.backends.numba_template import (
    HEAD,
    ROWS,
    constants,
    render,
    row_reads,
    source,
    suffixed,
    trace_shape,
)
from stlc.backends.numba_windows import untils, windows
from stlc.backends.numpy_backend import NumpyOps
from stlc.backends.scalar import JIT, column_index, helpers, require, template
from stlc.plan import Instr, Plan

TILE = 65536
"""Steps per tile (measured on W2 at T = 1e6: 4096-step tiles were 15-35 % slower)."""
KEEP_BYTES = 4 << 20
"""Tile buffers up to this size (each) are kept for the next call; larger ones are freed."""


# --------------------------------------------------------------------------------------------
# The fused signal loop
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Window:  # hashable: equal windows are computed one time
    """min (`kind="min"`) or max of the plan value `operand` over [t + offset, t + offset + w]
    (clipped at T - 1; past T - 1 altogether: `fill`, by default the kind's identity, as
    `shift` fills it); or (`kind="until"`, offset 0) the until of `operand` (f) and `second`
    (g) over [t, t + w]. A `past` window is the same in reversed time: over
    [t - offset - w, t - offset] (clipped at 0; `fill` where t - offset < 0), an until's
    composite from t back to t - w (the past `until`)."""

    kind: str
    operand: int
    w: float
    offset: int
    second: int = -1
    past: bool = False
    fill: str = ""
    """the name of the fill in the loop (`c3`: a constant); "" for the kind's identity"""


@dataclass(frozen=True, slots=True)
class SignalLoop:
    """What `signal_source` makes of a plan: the loop's source and what its caller passes."""

    source: str
    """`fused_signal(tr, k, out, Ls, LO, EXT, C, G, P0, R0, P1, R1, ...)`."""
    consts: list[float]
    """Read from `k` after +inf, -inf and NaN."""
    windows: list[Window]
    """Window j's length is `Ls[j]`; its values for the tile's steps [LO[j], n + EXT[j]) (from
    the tile's start, clipped to the trace; n is the tile's length) are in R{j}: from the
    first step on for a future window, from the last step back for a past one."""
    reads: list[tuple[int, ...]]
    """The windows window j's operand reads."""
    root_reads: tuple[int, ...]
    """The windows the result reads."""
    depth: list[int]
    """1 + the deepest window each window's operand reads (1: it reads none)."""
    carried: tuple[bool, ...] = ()
    """Per window: unbounded (w = inf), computed as a scan whose state is carried from tile to
    tile (its length is then 1 in `Ls`: it reads its operand over the steps it is needed at);
    its values for the tile's steps from the first on, as a future window's."""
    backward: bool = False
    """The tiles run from the last to the first (the carried windows are future ones)."""


def time_frames(plan: Plan) -> dict[int, int] | None:
    """The time each value of `plan` is computed in: 1 (forward) for the result and what it
    reads, flipped under each `rev`; None where a value would be needed in both (no lowering
    makes such a plan, but a column or a constant may be read in both)."""
    frame: dict[int, int] = {plan.result: 1}
    for ins in reversed(plan.instrs):
        mine = frame.get(ins.dest, 1)
        for a in ins.args:
            want = -mine if ins.kind == "rev" else mine
            if frame.setdefault(a, want) != want and plan.instrs[a].kind not in ("const",
                                                                                "signal"):
                return None
    return frame


@dataclass
class _Walk:
    """A whole-signal plan read at three levels (`signal_source`): `level[d]` is 0, 1 or 2;
    levels 0 and 1 have `expr[d]`, the statement defining `v{d}`, and `direct[d]`, the windows
    it reads; level 2 has `window_of[d]`. `slot` numbers the windows something reads, as
    first read (`read`); `alias` maps a reversal to the value it reverses (the same numbers,
    read in the other time)."""

    plan: Plan
    frame: dict[int, int]
    n_signals: int
    by_column: bool
    level: dict[int, int] = field(default_factory=dict)
    expr: dict[int, str] = field(default_factory=dict)
    direct: dict[int, set[int]] = field(default_factory=dict)
    window_of: dict[int, Window] = field(default_factory=dict)
    slot: dict[Window, int] = field(default_factory=dict)
    consts: list[float] = field(default_factory=list)
    alias: dict[int, int] = field(default_factory=dict)

    def read(self, a: int) -> str:
        if self.level[a] != 2:
            return f"v{a}"
        return f"w{self.slot.setdefault(self.window_of[a], len(self.slot))}"

    def add(self, ins: Instr) -> bool:
        """Read instruction `ins`; False where the loop cannot compute it."""
        d = ins.dest
        args = tuple(self.alias.get(a, a) for a in ins.args)
        past = ins.kind not in ("const", "signal", "rev") and self.frame[d] < 0
        if ins.kind in ("const", "signal"):
            column = column_index(ins, self.n_signals) if ins.kind == "signal" else 0
            if column is None:
                return False
            self.level[d], self.direct[d] = 0, set()
            self.expr[d] = (f"v{d} = c{len(self.consts)}" if ins.kind == "const"
                            else f"v{d} = x{column}[r]" if self.by_column
                            else f"v{d} = flat[r + U({column})]")
            if ins.kind == "const":
                self.consts.append(float(ins.params[0]))
        elif ins.kind == "rev":
            self.alias[d] = args[0]
        elif ins.kind in ir.POINTWISE:
            self.level[d] = 0 if all(self.level[a] == 0 for a in args) else 1
            names = [self.read(a) for a in args]
            self.direct[d] = {int(x[1:]) for x in names if x[0] == "w"}
            self.expr[d] = f"v{d} = {template(ins.kind).format(*names)}"
        elif ins.kind in ("winmin", "winmax"):
            self.level[d] = 2
            self.window_of[d] = Window(ins.kind[3:], args[0], float(ins.params[0]), 0, past=past)
        elif ins.kind == "until":
            self.level[d] = 2
            self.window_of[d] = Window("until", args[0], float(ins.params[0]), 0, args[1], past)
        elif ins.kind == "shift" and isinstance(ins.params[0], int) and ins.params[0] >= 1:
            self.level[d] = 2
            self.window_of[d] = self.shift(args[0], ins.params[0], float(ins.params[1]), past)
        else:
            return False
        return True

    def shift(self, operand: int, k: int, fill: float, past: bool) -> Window:
        """x(t + k), `fill` past the end (x(t - k) and before the start, reversed): one step
        at offset k of the kind whose identity is `fill`; a window of that kind under the
        shift just moves by k (what a future window over [a, b] lowers to). A finite fill is
        a one-step window filled with that constant."""
        if abs(fill) != math.inf:
            self.consts.append(fill)
            return Window("min", operand, 0.0, k, past=past, fill=f"c{len(self.consts) - 1}")
        kind = "min" if fill > 0 else "max"
        inner = self.window_of.get(operand)
        if inner is not None and inner.kind == kind and not inner.fill and inner.past == past:
            return Window(kind, inner.operand, inner.w, inner.offset + k, past=past)
        return Window(kind, operand, 0.0, k, past=past)

    def closure(self, value: str) -> tuple[list[str], list[int]]:
        """The statements computing `value` (`v{dest}` or `w{j}`), in plan order, and the
        windows they read."""
        if value[0] == "w":
            return [], [int(value[1:])]
        need: set[int] = set()
        stack = [int(value[1:])]
        while stack:
            d = stack.pop()
            if d not in need and self.level[d] != 2:
                need.add(d)
                stack.extend(self.alias.get(a, a) for a in self.plan.instrs[d].args)
        wins = sorted({j for d in need for j in self.direct[d]})
        return [self.expr[d] for d in sorted(need)], wins


# The tiled loop's templates. Inside `ROWS`: the tiles, each computing the groups of windows
# it needs (`_GROUP`, or `_SCAN_PAST`/`_SCAN_FUTURE` for unbounded ones) and then the result.
_TILES = """\
o = out[b]
{scans}
{tiles}
    e = min(s + C, T)
    n = e - s
    us = U(s)
    {groups}
    for i in range(U(0), U(n)):
        t = us + i
        r = t * S
        {root}
        o[t] = {top}
"""
_NEEDED = """\
lo = max(s + LO[{first}], 0)
hi = min(e + EXT[{first}], T)
cnt = hi - lo
"""
"""The tile steps [lo, hi) a group's windows are needed over, clipped to the trace."""
_GROUP = """\
{needed}
{span}
if cnt > 0 and avail > 0:
    {reach}
    m = {m}
    {flags}
    for u in range(U(0), U(m)):
        {step}
        r = t * S
        {operands}
        {writes}
    {kernels}
    for i in range(max(min(cnt, avail), 0), cnt):
        {fills}
elif cnt > 0:
    for i in range(cnt):
        {fills}
"""
"""Bounded windows: the operands over the steps they reach (`avail` of them from q0 on, or
from qe - 1 back for past ones: `span`, `step`), then one kernel a window (`_KERNEL`)."""
_KERNEL = """\
if bad{j}:
    {kernel}_NAN{call}
else:
    {kernel}{call}
"""
_SCAN_PAST = """\
{needed}
{starts}
q0 = max(lo - {offset}, 0)
qe = hi - {offset}
d0 = q0 + {offset} - lo
snap = max(e + LO[{first}], 0) - {offset}
snapu = U(snap - 1) if snap > 0 else U(T)
if cnt > 0:
    for i in range(min(d0, cnt)):
        {identities}
    if qe > q0:
        {loads}
        for t in range(U(nxt{first}), U(q0)):
            {step}
        for u in range(U(0), U(qe - q0)):
            t = U(q0) + u
            {step}
            {keeps}
            if t == snapu:
                {saves}
                nxt{first} = snap
"""
"""Unbounded past windows: output t reads the operand over [0, t - offset] (outputs before
d0: t - offset < 0)."""
_SCAN_FUTURE = """\
{needed}
{starts}
q0 = lo + {offset}
qe = min(hi + {offset}, T)
snap = min(s + EXT[{first}], T) + {offset}
snapu = U(snap) if snap < qe else U(T)
if cnt > 0:
    if qe > q0:
        {loads}
        for u in range(U(0), U(max(nxt{first} - qe, 0))):
            t = U(nxt{first} - 1) - u
            {step}
        for u in range(U(0), U(qe - q0)):
            t = U(qe - 1) - u
            {step}
            {keeps}
            if t == snapu:
                {saves}
                nxt{first} = snap
    for i in range(max(min(qe - q0, cnt), 0), cnt):
        {identities}
"""
"""Unbounded future windows: output t reads the operand over [t + offset, T - 1] (outputs
after: t + offset > T - 1)."""
_SHIFTED = """\
if {when}:
    t_{j} = {moved}
    r_{j} = t_{j} * S
    {fetches}
    {statements}
    w{j}{suffix} = {value}
else:
    w{j}{suffix} = {fill}
"""
"""A shift computed where it is read: its operand at the shifted step, its values renamed."""


@dataclass
class _Layout:
    """The tiled loop's windows (`windows[j]` reads `operand[j]`, and an until's g
    `second[j]`), grouped as `order` computes them, and the code that computes them."""

    walk: _Walk
    top: str
    windows: list[Window]
    operand: dict[int, str]
    second: dict[int, str]
    carried: tuple[bool, ...]
    backward: bool
    reads: list[tuple[int, ...]]
    root_lines: list[str]
    root_reads: list[int]
    depth: dict[int, int]
    order: list[list[int]]
    inlined: set[int] = field(default_factory=set)

    def copies(self, j: int) -> bool:  # a one-step window (a shift): the operand loop writes R
        return self.windows[j].kind != "until" and self.windows[j].w == 0

    def fetch(self, wins: list[int], at: str = "t", suffix: str = "") -> list[str]:
        """`w{j}{suffix}` = window j at step `at`: a future window's values are kept from
        its first step on, a past one's from its last back; a shift is computed here."""
        out: list[str] = []
        for j in wins:
            if j in self.inlined:
                out += self.shifted(j, at, suffix)
            elif self.windows[j].past and not self.carried[j]:
                out.append(f"w{j}{suffix} = R{j}[b{j} - {at}]")
            else:
                out.append(f"w{j}{suffix} = R{j}[{at} - b{j}]")
        return out

    def shifted(self, j: int, at: str, suffix: str) -> list[str]:
        w = self.windows[j]
        more, used = self.walk.closure(self.operand[j])
        k = w.offset
        when, moved = ((f"{at} >= U({k})", f"{at} - U({k})") if w.past
                       else (f"{at} + U({k}) < TU", f"{at} + U({k})"))
        return render(_SHIFTED, when=when, moved=moved, j=j, suffix=suffix,
                      fetches=self.fetch(used, f"t_{j}", f"_{j}"),
                      statements=[suffixed(x, f"_{j}", step=f"r_{j}") for x in more],
                      value=suffixed(self.operand[j], f"_{j}"), fill=w.fill or identity(w))

    def operand_lines(self, group: list[int]) -> list[str]:
        """The statements computing the group's operands at step `t`, in plan order."""
        statements: list[str] = []
        wins: set[int] = set()
        for j in group:
            for value in (self.operand[j], *([self.second[j]] if j in self.second else [])):
                more, used = self.walk.closure(value)
                statements += [x for x in more if x not in statements]
                wins.update(used)
        statements.sort(key=lambda x: int(x[1:].split()[0]))  # plan order: "v{dest} = ..."
        return self.fetch(sorted(wins)) + statements

    def window_group(self, group: list[int]) -> list[str]:
        """Bounded windows with the same readers, offset and time: `_GROUP`."""
        first, offset = group[0], self.windows[group[0]].offset
        if self.windows[first].past:
            span = [f"qe = hi - {offset}", "avail = qe",
                    *(f"b{j} = U(max(hi - 1, 0))" for j in group)]
            step = "t = U(qe - 1) - u"
        else:
            span = [f"q0 = lo + {offset}", "avail = T - q0", *(f"b{j} = U(lo)" for j in group)]
            step = "t = U(q0) + u"
        writes: list[str] = []
        kernels: list[str] = []
        for j in group:
            v = self.operand[j]
            if self.copies(j):
                writes.append(f"R{j}[u] = {v}")
                continue
            writes += [f"P{j}[u] = {v}", f"bad{j} |= {v} != {v}"]
            if j in self.second:
                g = self.second[j]
                writes += [f"Q{j}[u] = {g}", f"bad{j} |= {g} != {g}"]
                kernels += render(_KERNEL, j=j, kernel="UNTIL",
                                  call=f"(P{j}, Q{j}, m{j}, Ls[{j}], R{j}, G, NINF)")
            else:
                kernels += render(_KERNEL, j=j, kernel=f"VH_{self.windows[j].kind.upper()}",
                                  call=f"(P{j}, m{j}, Ls[{j}], R{j}, G)")
        reach = ", ".join(f"m{j}" for j in group)
        return render(_GROUP, needed=render(_NEEDED, first=first), span=span,
                      reach=[f"m{j} = min(cnt + Ls[{j}] - 1, avail)" for j in group],
                      m=reach if len(group) == 1 else f"max({reach})",
                      flags=[f"bad{j} = False" for j in group if not self.copies(j)],
                      step=step, operands=self.operand_lines(group), writes=writes,
                      kernels=kernels,
                      fills=[f"R{j}[i] = {self.windows[j].fill or identity(self.windows[j])}"
                             for j in group])

    def scan_group(self, group: list[int]) -> list[str]:
        """Unbounded windows: one scan over the operand's steps the tile needs, from the
        state `acc{j}` an earlier tile left: the pick (or the until's composite) over
        operand steps [0, nxt) for a past window, over [nxt, T) for a future one (tiles
        backwards). Steps the state has not seen are scanned first (only where a tile
        starts past the last one's reach: the first, with an offset), and the state the
        next tile starts from is kept where the scan passes that tile's first step (`snap`)."""
        first = group[0]
        past = self.windows[first].past
        step = ["r = t * S", *self.operand_lines(group)]
        for j in group:
            w, f = self.windows[j], self.operand[j]
            step.append(f"a{j} = _mx({self.second[j]}, _mn({f}, a{j}))" if w.kind == "until"
                        else f"a{j} = _m{'n' if w.kind == 'min' else 'x'}(a{j}, {f})")
        at = "U(d0) + u" if past else "t - U(q0)"
        return render(_SCAN_PAST if past else _SCAN_FUTURE, needed=render(_NEEDED, first=first),
                      first=first, offset=self.windows[first].offset, step=step,
                      starts=[f"b{j} = U(lo)" for j in group],
                      identities=[f"R{j}[i] = {identity(self.windows[j])}" for j in group],
                      loads=[f"a{j} = acc{j}" for j in group],
                      keeps=[f"R{j}[{at}] = a{j}" for j in group],
                      saves=[f"acc{j} = a{j}" for j in group])

    def source(self) -> str:
        groups: list[str] = []
        for group in self.order:
            group = [j for j in group if j not in self.inlined]
            if group:
                groups += (self.scan_group if self.carried[group[0]] else self.window_group)(group)
        carried = [j for j in range(len(self.windows)) if self.carried[j]]
        tiles = render(_TILES, groups=groups, top=self.top,
                       scans=[*(f"acc{j} = {identity(self.windows[j])}" for j in carried),
                              *(f"nxt{j} = {'T' if self.backward else '0'}" for j in carried)],
                       tiles="for s in range(((T - 1) // C) * C, -1, -C):" if self.backward
                       else "for s in range(0, T, C):",
                       root=[*self.fetch(self.root_reads), *self.root_lines])
        walk = self.walk
        rows = render(ROWS, shape=trace_shape(walk.by_column),
                      stride="U(1)  # one column an array" if walk.by_column
                      else f"U({walk.n_signals})  # a literal stride: 1.5x faster reads",
                      constants=constants(len(walk.consts)),
                      row=row_reads(walk.by_column, walk.n_signals), body=tiles)
        bufs = "".join(f", P{j}, R{j}" + (f", Q{j}" if j in self.second else "")
                       for j in range(len(self.windows)))
        return source(render(HEAD, entry="fused_signal",
                             params=f"tr, k, out, Ls, LO, EXT, C, G{bufs}", body=rows))


def _windows_layout(walk: _Walk, top: str) -> _Layout | None:
    """The windows of `walk` that the result `top` reads, grouped; None where the plan has
    unbounded windows both ways in time."""
    # Every window something reads has a slot; so does every window a window's operand reads.
    operand: dict[int, str] = {}
    second: dict[int, str] = {}  # an until's g
    while len(operand) < len(walk.slot):
        for w, j in list(walk.slot.items()):
            if j not in operand:
                operand[j] = walk.read(w.operand)
                if w.kind == "until":
                    second[j] = walk.read(w.second)
    windows = sorted(walk.slot, key=walk.slot.__getitem__)
    # Unbounded windows carry a state from tile to tile: forward for past ones, backward for
    # future ones. A plan with both would need a sweep each way (and a buffer T long between
    # them): left to the staged loop, whose T-long buffers are fewer than one T-long tile's.
    unbounded = {w.past for w in windows if w.w == math.inf}
    if len(unbounded) > 1:
        return None
    reads = [tuple(sorted({*walk.closure(operand[j])[1],
                           *(walk.closure(second[j])[1] if j in second else ())}))
             for j in range(len(windows))]
    root_lines, root_reads = walk.closure(top)
    readers: dict[int, set[int]] = {j: set() for j in range(len(windows))}
    for j, ks in enumerate(reads):
        for k in ks:
            readers[k].add(j)
    for k in root_reads:
        readers[k].add(-1)
    depth: dict[int, int] = {}

    def depth_of(j: int) -> int:  # 1 + the deepest window j's operand reads
        if j not in depth:
            depth[j] = 1 + max((depth_of(k) for k in reads[j]), default=0)
        return depth[j]

    for j in range(len(windows)):
        depth_of(j)
    # Windows with the same readers, offset and orientation need the operand over the same
    # steps: one loop over the trace rows computes all their operands. Groups in order of
    # depth.
    carried = tuple(w.w == math.inf for w in windows)
    groups: dict[tuple[frozenset[int], int, bool, bool], list[int]] = {}
    for j, w in enumerate(windows):
        groups.setdefault((frozenset(readers[j]), w.offset, w.past, carried[j]), []).append(j)
    order = sorted(groups.values(), key=lambda g: max(depth[j] for j in g))
    layout = _Layout(walk, top, windows, operand, second, carried, unbounded == {False}, reads,
                     root_lines, root_reads, depth, order)
    # A shift whose operand reads no other shift is not computed at all: whoever reads it
    # computes its operand at the shifted step (a pass over a buffer saved: an until over
    # [a, b] with a > 0, its past mirror and a one-step shift lower to one).
    for j in sorted(range(len(windows)), key=depth.__getitem__):
        if layout.copies(j) and not layout.inlined & set(reads[j]):
            layout.inlined.add(j)
    return layout


def signal_source(plan: Plan, n_signals: int, *, by_column: bool = False) -> SignalLoop | None:
    """The tiled loop computing the whole-signal `plan`; None where the plan does not fit.

    `tr` is the trace `(B, T, n_signals)`, or (`by_column`) a tuple of `n_signals` arrays
    `(B, T)`, column j of the plan in `tr[j]` (`stlc.backends.loop_input`): then a row's
    step `t` of column j is `x{j}[t]` (the stride `S` is 1).

    Levels: 0 is pointwise work on the columns (computed where it is read, from the trace
    row); 2 is a window: a `winmin`/`winmax`, or a `shift` (a one-step window at an offset,
    its fill the kind's identity or a constant; on a window of the kind whose identity the
    fill is, the window moved), of any value here; or an `until` (a window of two operands, f
    and g, at offset 0); 1 is pointwise work reading windows. A reversal (`rev`, what the
    past windows lower to) computes nothing: it flips the orientation of the time its
    value is read in, and a window, shift or until over a reversed value is a past one
    (`Window.past`), run by the same kernels over a buffer filled from the last step back.
    Pointwise work is computed at the step it is read at (`time_frames`: which
    values are in reversed time).

    In three steps: `_Walk` reads the plan into levels and windows, `_windows_layout`
    groups the windows a tile computes together, and `_Layout.source` fills the loop's
    templates (`_TILES`, `_GROUP`, `_SCAN_PAST`/`_SCAN_FUTURE`, `_SHIFTED`: holes and blocks
    as `stlc.backends.numba_template` renders them).
    """
    if plan.at_zero:
        return None
    frame = time_frames(plan)
    if frame is None:
        return None
    walk = _Walk(plan, frame, n_signals, by_column)
    if not all(walk.add(ins) for ins in plan.instrs):
        return None
    result = walk.alias.get(plan.result, plan.result)
    if result not in walk.level:
        return None  # a constant's reversal: nothing to compute
    top = walk.read(result) if walk.level[result] == 2 else f"v{result}"
    layout = _windows_layout(walk, top)
    if layout is None:
        return None
    depth = [layout.depth[j] for j in range(len(layout.windows))]
    return SignalLoop(layout.source(), walk.consts, layout.windows, layout.reads,
                      tuple(layout.root_reads), depth, layout.carried, layout.backward)


def identity(window: Window) -> str:
    """The value of a window over no step: +inf for min, -inf for max and until."""
    return "PINF" if window.kind == "min" else "NINF"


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
        self._k = constant_tables(loop.consts)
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
        self.carried = loop.carried or (False,) * len(loop.windows)

    def ranges(self, lengths: list[int], steps: int) -> tuple[list[int], list[int]]:
        """Per window, the tile steps it is needed over, [LO, n + EXT) from the tile's start:
        the result needs its windows over [0, n); window j needed over [lo, n + ext) needs
        its operand, so the windows that reads, over [lo + offset, n + ext + offset + L - 1)
        for a future window and over [lo - offset - L + 1, n + ext - offset) for a past one
        (mirrored)."""
        count = len(self.loop.windows)
        lo, ext = [steps] * count, [-steps] * count
        for j in self.loop.root_reads:
            lo[j], ext[j] = 0, 0
        for j in self._outer_first:
            w = self.loop.windows[j]
            if w.past:
                low, high = lo[j] - w.offset - lengths[j] + 1, ext[j] - w.offset
            else:
                low, high = lo[j] + w.offset, ext[j] + w.offset + lengths[j] - 1
            for k in self.loop.reads[j]:
                lo[k] = max(min(lo[k], low), -steps)
                ext[k] = min(max(ext[k], high), steps)
        return lo, ext

    def __call__(self, trace: Any) -> Any:
        laid = self._layout(trace)
        if laid is None:
            return self._generic(trace)
        got, tr, fn = laid
        steps = got.steps
        lengths = [1 if carried else window_length(w, steps)  # a scan: one step a step
                   for w, carried in zip(self.loop.windows, self.carried, strict=True)]
        lo, ext = self.ranges(lengths, steps)
        reach = max((e - low + n for low, e, n in zip(lo, ext, lengths, strict=True)),
                    default=1)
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
