"""Whole robustness signals of any spec, one trace row at a time in one compiled loop (`numba`).

What goes in: a whole-signal plan (`stlc.plan.schedule(..., at_zero=False)`) of any IR op:
pointwise work, `winmin`/`winmax`, `until`, `shift` with any fill, and `rev`: the plans
`stlc.backends.numba_signal`'s tiled loop does not take. As that loop takes the past windows,
`until` over [a, b] with a > 0 and finite fills too (issue 17, second round), those are the
plans with unbounded windows both ways in time (an unbounded future min beside an unbounded
past max: the tiled loop would need a sweep each way), and plans in which one value is needed
both in forward and in reversed time (`numba_signal.time_frames`, which no lowering makes);
this loop takes every plan. Traces `(B, T, S)` or their columns apart
(`stlc.backends.loop_input`), float32 or float64.
What comes out: the robustness signal `(B, T)`, equal to the numpy backend's.

How. Each temporal instruction is a stage writing one buffer `T` long, reused for every row;
a stage's operands are computed where it reads them, from the trace row and the buffers of
earlier stages (pointwise work is never written out), and a reversal of pointwise work on
the row (a past window's operand) is read where it is needed, at step T - 1 - t, with no
pass of its own; a shift or reversal of a stage's buffer is read in place too, at its step.
The result's pointwise work runs in one last loop writing the output, or
the last stage writes the output row itself. Windows run van Herk/Gil-Werman
(`numba_windows._window_kernel`) and `until` van Herk over the monoid of maps
x -> max(g, min(f, x)) (`numba_windows._until_kernel`), O(1) a step whatever the window;
a reversal or shift of pointwise work is one copying pass. Why these are numpy's values:
`stlc.backends.numba_signal`.

What it costs. Extra memory is one buffer a stage and three scratch buffers, `T` long each,
whatever `B` is (kept between calls up to `KEEP_BYTES` each): not independent of `T`, as
the tiled loop's is (which is why the past windows moved there). Measured with
`OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/bench_numba_operators.py --steps 1e5,1e6`
(2026-12-23, load 4.6-6.4 on the 2-core box, CPU time; floor np.min over the same array),
at T = 1e5 / 1e6, x the floor (the script's rows, by what they compute): the past `until`
over [0,20] 7.7 / 14.7, the past min over [0,20] 6.0 / 9.5, the unbounded past max 4.4 / 7.7,
the future `until` over [5,20] 24 / 36 (five stages); numpy 186 / 80, 5.4 / 8.5, 13 / 15,
207 / 62. Then with shifts and reversals of stages read in place (the same script, T = 1e5,
load 4.9): the future `until` over [5,20] 15.7x (three stages), the past `until` over [0,20]
7.1x, the past min over [0,20] 5.2x.
At 1e6 and beyond the buffers (8 MB each) are fresh every call, and their page faults are
most of the time (the future `until` over [5,20], five stages: 37 ns a step at T = 1e7).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stlc import ir
from stlc.backends.numba_signal import (
    CompiledSignal,
    Window,
    window_length,
)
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
from stlc.backends.scalar import column_index, template
from stlc.plan import Instr, Plan

STAGES = ("winmin", "winmax", "until", "shift", "rev")
"""The instructions that write a buffer; every other one is computed where it is read."""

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


# The stages' templates, inside the loop over trace rows: `{body}` computes the stage's
# operand `{v}` at step `r` (`_Stages.closure`), `{j}` is the stage's index.
_WINDOW = """\
bad = False
for r in range(U(0), TU):
    {body}
    P[r] = {v}
    bad |= {v} != {v}
if bad:
    VH_{pick}_NAN(P, T, Ls[{j}], W{j}, G)
else:
    VH_{pick}(P, T, Ls[{j}], W{j}, G)
"""
_UNTIL = """\
bad = False
for r in range(U(0), TU):
    {body}
    P[r] = {f}
    Q[r] = {g}
    bad |= ({f} != {f}) | ({g} != {g})
if bad:
    UNTIL_NAN(P, Q, T, Ls[{j}], W{j}, G, NINF)
else:
    UNTIL(P, Q, T, Ls[{j}], W{j}, G, NINF)
"""
_SHIFT = """\
K = U({k})
fill = c{fill}
for t in range(U(0), TU):
    if t + K < TU:
        r = t + K
        {body}
        W{j}[t] = {v}
    else:
        W{j}[t] = fill
"""
_REV = """\
for t in range(U(0), TU):
    r = TU - U(1) - t
    {body}
    W{j}[t] = {v}
"""
_RESULT = """\
o = out[b]
for r in range(U(0), TU):
    {body}
    o[r] = {v}
"""
"""The result's pointwise work, where no stage writes the output row itself."""


@dataclass
class _Stages:
    """A plan read as stages and the statements computed where they are read: `expr[d]`
    defines `v{d}` (pointwise work; a reversal of a `pure` value, one of the trace row alone,
    is `flipped`: computed where read, at step T - 1 - r), `view_of[d]` defines `q{d}` (a
    shift or reversal of a stage's buffer, read in place)."""

    plan: Plan
    by_column: bool
    expr: dict[int, str] = field(default_factory=dict)
    stage_of: dict[int, int] = field(default_factory=dict)
    stages: list[Stage] = field(default_factory=list)
    consts: list[float] = field(default_factory=list)
    view_of: dict[int, str] = field(default_factory=dict)
    pure: set[int] = field(default_factory=set)
    flipped: set[int] = field(default_factory=set)

    def name(self, a: int) -> str:
        return (f"s{self.stage_of[a]}" if a in self.stage_of
                else f"q{a}" if a in self.view_of else f"v{a}")

    def add(self, ins: Instr, n_signals: int) -> bool:
        """Read instruction `ins`; False where the loop cannot compute it."""
        d, args = ins.dest, ins.args
        if ins.kind == "const":
            self.pure.add(d)
            self.expr[d] = f"v{d} = c{len(self.consts)}"
            self.consts.append(float(ins.params[0]))
        elif ins.kind == "signal":
            column = column_index(ins, n_signals)
            if column is None:
                return False
            self.pure.add(d)
            self.expr[d] = (f"v{d} = x{column}[r]" if self.by_column
                            else f"v{d} = flat[r * S + U({column})]")
        elif ins.kind in ir.POINTWISE:
            if all(a in self.pure for a in args):
                self.pure.add(d)
            self.expr[d] = f"v{d} = {template(ins.kind).format(*map(self.name, args))}"
        elif ins.kind == "rev" and args[0] in self.pure:
            self.flipped.add(d)  # a past window's operand: no pass of its own
            self.expr[d] = f"v{d} = v{args[0]}_f"
        elif ins.kind == "rev" and args[0] in self.stage_of:
            self.view_of[d] = f"q{d} = W{self.stage_of[args[0]]}[TU - U(1) - r]"
        elif (ins.kind == "shift" and args[0] in self.stage_of
              and isinstance(ins.params[0], int) and ins.params[0] >= 1):
            k = ins.params[0]
            self.view_of[d] = (f"q{d} = W{self.stage_of[args[0]]}[r + U({k})] "
                               f"if r + U({k}) < TU else c{len(self.consts)}")
            self.consts.append(float(ins.params[1]))
        elif ins.kind in STAGES:
            params = ins.params
            if ins.kind == "shift":
                if not (isinstance(params[0], int) and params[0] >= 1):
                    return False
                params = (params[0], len(self.consts))  # the fill travels in `k`
                self.consts.append(float(ins.params[1]))
            self.stage_of[d] = len(self.stages)
            self.stages.append(Stage(ins.kind, d, params))
        else:
            return False
        return True

    def closure(self, value: int) -> tuple[list[str], str]:
        """The statements computing plan value `value` at step `r` (reading earlier stages'
        buffers there), and the name holding it."""
        if value in self.stage_of:
            j = self.stage_of[value]
            return [f"s{j} = W{j}[r]"], f"s{j}"
        if value in self.view_of:
            return [self.view_of[value]], f"q{value}"
        instrs = self.plan.instrs
        need: set[int] = set()
        mirrored: set[int] = set()  # pure values at step rr = T - 1 - r, named v{dest}_f
        stack = [value]
        while stack:
            d = stack.pop()
            if d in need or d in self.stage_of or d in self.view_of:
                continue
            need.add(d)
            if d not in self.flipped:
                stack.extend(instrs[d].args)
                continue
            inner = [instrs[d].args[0]]
            while inner:
                e = inner.pop()
                if e not in mirrored:
                    mirrored.add(e)
                    inner.extend(instrs[e].args)
        read = sorted({self.stage_of[a] for d in need for a in instrs[d].args
                       if a in self.stage_of})
        views = sorted({a for d in need for a in instrs[d].args if a in self.view_of})
        return (["rr = TU - U(1) - r"] * bool(mirrored)
                + [suffixed(self.expr[e], "_f", names="v", step="rr") for e in sorted(mirrored)]
                + [f"s{j} = W{j}[r]" for j in read] + [self.view_of[a] for a in views]
                + [self.expr[d] for d in sorted(need)]), f"v{value}"

    def stage(self, j: int) -> list[str]:
        """Stage j's pass over the row, writing `W{j}`."""
        kind = self.stages[j].kind
        args = self.plan.instrs[self.stages[j].dest].args
        if kind == "until":
            body_f, f = self.closure(args[0])
            body_g, g = self.closure(args[1])
            return render(_UNTIL, body=body_f + [x for x in body_g if x not in body_f],
                          f=f, g=g, j=j)
        body, v = self.closure(args[0])
        if kind == "shift":
            k, fill = self.stages[j].params
            return render(_SHIFT, k=int(k), fill=int(fill), body=body, v=v, j=j)
        if kind == "rev":
            return render(_REV, body=body, v=v, j=j)
        return render(_WINDOW, pick=kind[3:].upper(), body=body, v=v, j=j)


def staged_source(plan: Plan, n_signals: int, *, by_column: bool = False) -> StagedLoop | None:
    """The row-by-row loop computing the whole-signal `plan`; None where it does not fit (a
    t = 0 plan, a column index out of range, an instruction no whole-signal plan holds).

    `tr` is the trace `(B, T, n_signals)`, or (`by_column`) a tuple of `n_signals` arrays
    `(B, T)`, column j of the plan in `tr[j]` (`stlc.backends.loop_input`). `_Stages` reads
    the plan; each stage fills the template of its kind (`_WINDOW`, `_UNTIL`, `_SHIFT`, `_REV`;
    the result's pointwise work `_RESULT`) inside the shared row loop (`numba_template.ROWS`).
    """
    if plan.at_zero:
        return None
    made = _Stages(plan, by_column)
    if not all(made.add(ins, n_signals) for ins in plan.instrs):
        return None
    result_stage = made.stage_of.get(plan.result)
    body = [f"W{result_stage} = out[b]"] if result_stage is not None else []
    for j in range(len(made.stages)):
        body += made.stage(j)
    if result_stage is None:
        lines, v = made.closure(plan.result)
        body += render(_RESULT, body=lines, v=v)
    rows = render(ROWS, shape=trace_shape(by_column), stride=f"U({n_signals})",
                  constants=constants(len(made.consts)), row=row_reads(by_column, n_signals),
                  body=body)
    params = "tr, k, out, Ls, P, Q, G" + "".join(f", W{j}" for j in range(len(made.stages)))
    return StagedLoop(source(render(HEAD, entry="staged_signal", params=params, body=rows)),
                      made.consts, made.stages, result_stage)


class StagedSignal(CompiledSignal):
    """The staged whole-signal kernel of a plan: a row at a time, a stage at a time (module
    docstring)."""

    ENTRY = "staged_signal"

    def __init__(self, loop: StagedLoop, n_signals: int, generic: Any, *,
                 by_column: StagedLoop | None = None,
                 reads: tuple[tuple[int, str], ...] = ()) -> None:
        super().__init__(loop, n_signals, generic, by_column=by_column, reads=reads)
        self.loop: StagedLoop = loop

    def lengths(self, steps: int) -> list[int]:
        """Per stage, its window's length in steps (`numba_signal.window_length`); 0 where
        the stage is no window."""
        return [window_length(Window("until" if s.kind == "until" else "min", 0,
                                     float(s.params[0]), 0), steps)
                if s.kind in ("winmin", "winmax", "until") else 0 for s in self.loop.stages]

    def __call__(self, trace: Any) -> Any:
        laid = self._layout(trace)
        if laid is None:
            return self._generic(trace)
        got, tr, fn = laid
        steps = got.steps
        buffers = self._pool.take(got.dtype, steps, 3 + len(self.loop.stages))
        out = np.empty((got.rows, steps), dtype=got.dtype)
        try:
            fn(tr, self._k[got.dtype], out, np.array(self.lengths(steps), dtype=np.int64),
               *buffers)
        finally:
            self._pool.keep(got.dtype, steps, buffers)
        return out.reshape(*got.lead, steps)


__all__ = ["STAGES", "Stage", "StagedLoop", "StagedSignal", "staged_source"]
