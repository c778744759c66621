"""The plan: a spec's IR scheduled into straight-line instructions, the form every backend runs.

What goes in: the root `ir.Op` of a lowered spec (`stlc.lower.lower_spec`).
What comes out: a `Plan`, `instrs` in order with the answer in `v[result]`, computing the whole
robustness signal `(..., T)` or (`at_zero`) only its value at t = 0 (`schedule`); which t = 0
plans the compiled paths take (`reduction_levels`); and the trace columns a spec reads
(`reads`, `plan_reads`); and a plan moved onto the columns it reads (`remap_columns`).

Who reads a plan: the renderer (`stlc.codegen`, one line of Python an instruction, the code
`stlc.compile` runs and `stlc compile` writes out) and the backends' fast paths
(`stlc.backends.numba_backend`, `stlc.backends.numba_signal`, `stlc.backends.torch_reverse`),
which turn plans of the shapes they know into compiled loops or a hand-written backward.
A `Kernel` schedules each of its two plans once and hands the same plans to all of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from stlc import ir
from stlc.ir import Op


@dataclass(frozen=True, slots=True)
class Instr:
    """`v[dest] = kind(v[args]..., *params)`; `signal` reads a column, `const` is a number.

    Beyond the IR kinds, `first` is x[..., 0], `last` x[..., -1], and `headmin`/`headmax`
    reduce x[..., :w + 1]: the value at t = 0 of a window over x, without computing the window
    at every step.
    """

    dest: int
    kind: str
    args: tuple[int, ...]
    params: tuple[ir.Param, ...]


@dataclass(frozen=True, slots=True)
class Plan:
    """A straight-line program: `instrs` in order; the answer is in `v[result]`."""

    instrs: tuple[Instr, ...]
    result: int
    at_zero: bool


def schedule(root: Op, *, at_zero: bool, exact: bool = True) -> Plan:
    """The instructions computing `root`'s whole signal, or (`at_zero`) only its t = 0 value.

    At t = 0 a window is a reduction, and (`exact`, i.e. not smooth) reductions are pushed
    towards the trace columns by identities that hold exactly in IEEE arithmetic, NaN and
    +-inf included (docs/semantics.md, "Cost"): the min over a window of `c - e` is
    `c - (max of e)` (rounding is monotone), of `e + c` is `(min of e) + c`, of `-e` is
    `-(max of e)`; and `eventually always x` at t = 0 is `max(x(T - 1), min of x)`. Each
    replaces a pass over a whole `(..., T)` signal by one over `(...)` values. The min of
    `min(a, b)` is also `min(min of a, min of b)`, but that is not used: a reduction over a
    short time axis costs numpy T - 1 calls (`NumpyOps._reduce`), more than the pointwise
    `min` it would save (measured on the W1 benchmark: 7.4x the floor against 6.2x).
    """
    scheduler = _Scheduler(exact)
    result = scheduler.value_at_zero(root) if at_zero else scheduler.signal_of(root)
    return Plan(tuple(scheduler.instrs), result, at_zero)


class _Scheduler:
    """The instructions `schedule` emits, each node's whole signal, t = 0 value, last step
    and head reductions emitted once (memoised by node)."""

    def __init__(self, exact: bool) -> None:
        self.exact = exact
        self.instrs: list[Instr] = []
        self.full: dict[int, int] = {}
        self.first: dict[int, int] = {}
        self.heads: dict[tuple[int, str, float], int] = {}
        self.lasts: dict[int, int] = {}

    def emit(self, kind: str, args: tuple[int, ...], params: tuple[ir.Param, ...]) -> int:
        self.instrs.append(Instr(len(self.instrs), kind, args, params))
        return len(self.instrs) - 1

    def signal_of(self, node: Op) -> int:
        if id(node) not in self.full:
            args = tuple(self.signal_of(a) for a in node.args)
            self.full[id(node)] = self.emit(node.kind, args, node.arg)
        return self.full[id(node)]

    def value_at_zero(self, node: Op) -> int:
        if id(node) in self.first:
            return self.first[id(node)]
        if node.kind == "const":
            out = self.signal_of(node)
        elif node.kind in ir.POINTWISE:
            out = self.emit(node.kind, tuple(self.value_at_zero(a) for a in node.args),
                            node.arg)
        elif node.kind in ("winmin", "winmax"):
            out = self.head(node.kind[3:], node.args[0], float(node.arg[0]))
        else:
            out = self.emit("first", (self.signal_of(node),), ())
        self.first[id(node)] = out
        return out

    def value_at_last(self, node: Op) -> int:
        """x(T - 1), sliced from x's whole signal (which its reduction computes anyway)."""
        if id(node) not in self.lasts:
            self.lasts[id(node)] = self.emit("last", (self.signal_of(node),), ())
        return self.lasts[id(node)]

    def head(self, kind: str, node: Op, w: float) -> int:
        """min or max (`kind`) of `node` over t in [0, min(w, T - 1)] (never empty)."""
        key = (id(node), kind, w)
        if key not in self.heads:
            self.heads[key] = self._head(kind, node, w)
        return self.heads[key]

    def _head(self, kind: str, node: Op, w: float) -> int:
        other = "max" if kind == "min" else "min"
        a = node.args
        consts = [x.kind == "const" for x in a]
        if not self.exact:
            return self.emit("head" + kind, (self.signal_of(node),), (w,))
        if node.kind == "const":
            return self.signal_of(node)
        if node.kind == "neg":
            return self.emit("neg", (self.head(other, a[0], w),), ())
        if node.kind == "sub" and consts == [True, False]:
            return self.emit("sub", (self.signal_of(a[0]), self.head(other, a[1], w)), ())
        if node.kind in ("sub", "add") and consts == [False, True]:
            return self.emit(node.kind, (self.head(kind, a[0], w), self.signal_of(a[1])), ())
        if node.kind == "add" and consts == [True, False]:
            return self.emit("add", (self.signal_of(a[0]), self.head(kind, a[1], w)), ())
        if node.kind == "win" + kind:
            return self.head(kind, a[0], w + float(node.arg[0]))
        if kind == "max" and node.kind == "winmin" and w == math.inf \
                and float(node.arg[0]) == math.inf:
            # max over t of min over [t, T - 1]: the suffix minimum grows with t, so the
            # largest is the last, x(T - 1); the min of x brings in any NaN the definition
            # reads (it is NaN exactly when some x(t) is, and otherwise <= x(T - 1)).
            low = self.head("min", a[0], math.inf)
            return self.emit("max", (self.value_at_last(a[0]), low), ())
        if kind == "min" and node.kind == "winmax" and w == math.inf \
                and float(node.arg[0]) == math.inf:
            high = self.head("max", a[0], math.inf)
            return self.emit("min", (self.value_at_last(a[0]), high), ())
        return self.emit("head" + kind, (self.signal_of(node),), (w,))


def reduction_levels(plan: Plan) -> dict[int, str] | None:
    """Each instruction's level when `plan` is a t = 0 plan of pointwise work under time-prefix
    reductions (the plans of box and reach specs), else None.

    Levels: `C` a constant, `T` a value at every step, `B` a value per trace (a `headmin`,
    `headmax`, `first` or `last` of a `T` value, or pointwise work on such values). The plan
    fits when every instruction is one of those, no op mixes `T` and `B` operands, and the
    result is `B`. The compiled t = 0 paths (`stlc.backends.numba_backend`,
    `stlc.backends.torch_reverse`) take exactly these plans.
    """
    if not plan.at_zero:
        return None
    level: dict[int, str] = {}
    for ins in plan.instrs:
        if ins.kind == "const":
            level[ins.dest] = "C"
        elif ins.kind == "signal":
            level[ins.dest] = "T"
        elif ins.kind in ir.POINTWISE:
            levels = {level[a] for a in ins.args} - {"C"}
            if len(levels) != 1:
                return None  # constants only (a NaN lowering kept), or T and B mixed
            level[ins.dest] = levels.pop()
        elif ins.kind in ("headmin", "headmax", "first", "last"):
            w = float(ins.params[0]) if ins.params else math.inf
            if level[ins.args[0]] != "T" or not (math.isinf(w) or w == int(w) >= 0):
                return None
            level[ins.dest] = "B"
        else:
            return None  # windows over whole signals, until, shift, rev
    return level if level.get(plan.result) == "B" else None


def reads(root: Op) -> tuple[tuple[int, str], ...]:
    """The trace columns `root` reads, as (column index, signal name), in column order."""
    return tuple(sorted({(int(n.arg[0]), str(n.arg[1])) for n in ir.nodes(root)
                         if n.kind == "signal"}))


def plan_reads(plan: Plan) -> tuple[tuple[int, str], ...]:
    """The trace columns `plan` reads, as (column index, signal name), in column order."""
    return tuple(sorted({(int(i.params[0]), str(i.params[1])) for i in plan.instrs
                         if i.kind == "signal"}))


def remap_columns(plan: Plan) -> Plan:
    """`plan` reading its columns from a trace of those columns alone: column `j` of the new
    plan is the `j`-th of `plan_reads(plan)` (how the compiled loops read a mapping, whose
    signals are separate arrays, without stacking the columns nobody reads)."""
    position = {column: j for j, (column, _) in enumerate(plan_reads(plan))}
    instrs = tuple(Instr(i.dest, i.kind, i.args, (position[int(i.params[0])], *i.params[1:]))
                   if i.kind == "signal" else i for i in plan.instrs)
    return Plan(instrs, plan.result, plan.at_zero)


__all__ = ["Instr", "Plan", "plan_reads", "reads", "reduction_levels", "remap_columns",
           "schedule"]
