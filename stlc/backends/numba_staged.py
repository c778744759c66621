"""Whole robustness signals of any spec, one trace row at a time in one compiled loop (`numba`).

What goes in: a whole-signal plan (`stlc.plan.schedule(..., at_zero=False)`) of any IR op:
pointwise work, `winmin`/`winmax`, `until`, `shift` with any fill, and `rev`: the plans
`stlc.backends.numba_signal`'s tiled loop does not take. Since that loop takes the past
operators, until[a>0] and finite fills too (issue 17, second round), those are the plans
with unbounded windows both ways in time (`always x and once y`: the tiled loop would need a
sweep each way), and plans in which one value is needed both in forward and in reversed
time (`numba_signal.time_frames`, which no lowering makes); this loop takes every plan. Traces
`(B, T, S)` or their columns apart (`stlc.backends.loop_input`), float32 or float64.
What comes out: the robustness signal `(B, T)`, equal to the numpy backend's.

How. Each temporal instruction is a stage writing one buffer `T` long, reused for every row;
a stage's operands are computed where it reads them, from the trace row and the buffers of
earlier stages (pointwise work is never written out), and a reversal of pointwise work on
the row (a past operator's operand) is read where it is needed, at step T - 1 - t, with no
pass of its own; a shift or reversal of a stage's buffer is read in place too, at its step.
The result's pointwise work runs in one last loop writing the output, or
the last stage writes the output row itself. Windows run van Herk/Gil-Werman
(`numba_windows._window_kernel`) and until van Herk over the monoid of maps
x -> max(g, min(f, x)) (`numba_windows._until_kernel`), O(1) a step whatever the window;
a reversal or shift of pointwise work is one copying pass. Why these are numpy's values:
`stlc.backends.numba_signal`.

What it costs. Extra memory is one buffer a stage and three scratch buffers, `T` long each,
whatever `B` is (kept between calls up to `KEEP_BYTES` each): not independent of `T`, as
the tiled loop's is (which is why the past operators moved there). Measured with
`OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/bench_numba_operators.py --steps 1e5,1e6`
(2026-12-23, load 4.6-6.4 on the 2-core box, CPU time; floor np.min over the same array),
at T = 1e5 / 1e6, x the floor: since[0,20] 7.7 / 14.7, historically[0,20] 6.0 / 9.5, once
4.4 / 7.7, until[5,20] 24 / 36 (five stages); numpy 186 / 80, 5.4 / 8.5, 13 / 15, 207 / 62.
Then with shifts and reversals of stages read in place (the same script, T = 1e5, load 4.9):
until[5,20] 15.7x (three stages), since[0,20] 7.1x, historically[0,20] 5.2x.
At 1e6 and beyond the buffers (8 MB each) are fresh every call, and their page faults are
most of the time (until[5,20], five stages: 37 ns a step at T = 1e7).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from stlc import ir
from stlc.backends.numba_signal import (
    CompiledSignal,
    Window,
    window_length,
)
from stlc.backends.scalar import column_index, template
from stlc.plan import Plan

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


def mirror(statement: str) -> str:
    """A pure value's statement at step `rr` instead of `r`, its names suffixed `_f`."""
    statement = re.sub(r"\bv(\d+)\b", r"v\1_f", statement)
    return statement.replace("[r]", "[rr]").replace("[r * S", "[rr * S")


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

    view_of: dict[int, str] = {}  # a shift or reversal of a stage: read in place, `q{dest}`

    def name(a: int) -> str:
        return f"s{stage_of[a]}" if a in stage_of else f"q{a}" if a in view_of else f"v{a}"

    pure: set[int] = set()  # values of the trace row alone: constants, columns, pointwise work
    flipped: set[int] = set()  # `rev` of a pure value: computed where read, at T - 1 - r
    for ins in plan.instrs:
        d = ins.dest
        if ins.kind == "const":
            pure.add(d)
            expr[d] = f"v{d} = c{len(consts)}"
            consts.append(float(ins.params[0]))
        elif ins.kind == "signal":
            column = column_index(ins, n_signals)
            if column is None:
                return None
            pure.add(d)
            expr[d] = f"v{d} = x{column}[r]" if by_column else f"v{d} = flat[r * S + U({column})]"
        elif ins.kind in ir.POINTWISE:
            if all(a in pure for a in ins.args):
                pure.add(d)
            expr[d] = f"v{d} = {template(ins.kind).format(*(name(a) for a in ins.args))}"
        elif ins.kind == "rev" and ins.args[0] in pure:
            flipped.add(d)  # a past operator's operand: no pass of its own
            expr[d] = f"v{d} = v{ins.args[0]}_f"
        elif ins.kind == "rev" and ins.args[0] in stage_of:
            view_of[d] = f"q{d} = W{stage_of[ins.args[0]]}[TU - U(1) - r]"
        elif (ins.kind == "shift" and ins.args[0] in stage_of and isinstance(ins.params[0], int)
              and ins.params[0] >= 1):
            view_of[d] = (f"q{d} = W{stage_of[ins.args[0]]}[r + U({ins.params[0]})] "
                          f"if r + U({ins.params[0]}) < TU else c{len(consts)}")
            consts.append(float(ins.params[1]))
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
        if value in view_of:
            return [pad + view_of[value]], f"q{value}"
        need: set[int] = set()
        mirrored: set[int] = set()  # pure values at step rr = T - 1 - r, named v{dest}_f
        stack = [value]
        while stack:
            d = stack.pop()
            if d in need or d in stage_of or d in view_of:
                continue
            need.add(d)
            if d not in flipped:
                stack.extend(plan.instrs[d].args)
                continue
            inner = [plan.instrs[d].args[0]]
            while inner:
                e = inner.pop()
                if e not in mirrored:
                    mirrored.add(e)
                    inner.extend(plan.instrs[e].args)
        read = sorted({stage_of[a] for d in need for a in plan.instrs[d].args if a in stage_of})
        views = sorted({a for d in need for a in plan.instrs[d].args if a in view_of})
        at_rr = [pad + mirror(expr[e]) for e in sorted(mirrored)]
        return ([f"{pad}rr = TU - U(1) - r"] * bool(mirrored) + at_rr
                + [f"{pad}s{j} = W{j}[r]" for j in read] + [pad + view_of[a] for a in views]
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
