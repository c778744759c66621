"""A hand-written reverse pass for torch kernels' t = 0 value: one autograd node per call.

What goes in: a spec's t = 0 plan (`stlc.plan.schedule(..., at_zero=True)`) made only of
trace columns, constants, pointwise ops, reductions over a time prefix (`headmin`/`headmax`)
and `first`/`last` (the plans of box and reach specs, the ones MPC planners differentiate), and
a trace tensor `(..., T, S)` of any strides, or a mapping name -> `(..., T)` of tensors (its
read columns stacked once into `(..., T, len(reads))` for the plan remapped onto them,
`stlc.plan.remap_columns`).
What comes out: the same values as the generic torch kernel, and under autograd the same
gradients (to rounding: a value read twice may sum its gradients in another order) when no
local derivative is infinite or NaN: every op's backward is
the formula torch's own autograd uses (`minimum`/`maximum` split the gradient evenly at a tie
and give it to both sides at a NaN; `abs` multiplies by `sign`; `torch.min(dim)` scatters to
its one index; `truth` passes it only where the input is NaN, as
`torch.where(isnan(x), x, ...)` does). Where the two differ: autograd also multiplies
the zero gradient of each step a reduction did not pick by that step's local derivative, so
a NaN sample there gets 0 * NaN = NaN, where this pass, which never visits those steps,
leaves 0; and with an infinite local derivative (`y / 0`), 0 * inf = NaN turns up in
different places, because autograd sums a shared node's gradients before going on and this
pass takes one reduction at a time.

Why: the generic kernel records one autograd node per op (column unbind, `abs`, `rsub`,
`minimum`, the reduction, ...); for the small tensors of a planner's batch the autograd engine's
per-node cost, not the arithmetic, dominated the backward (W1: 5.9x the forward,
docs/benchmarks.md). Here the forward runs with autograd off and keeps only the per-trace values
and the reductions' picks; the backward (`backward_source`, written out once per plan) works on
the picked steps alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeAlias

import numpy as np
import torch

from stlc import ir
from stlc.backends.loop_input import constant_tables
from stlc.backends.scalar import JIT, column_index, helpers, literal, numba_module, template
from stlc.backends.torch_backend import TorchOps
from stlc.backends.window import CODE_FOR_OP
from stlc.plan import Plan, plan_reads, reduction_levels, remap_columns

_OPS = TorchOps()  # the exact op table: the forward computes what the generic kernel does
FLOATS = (torch.float32, torch.float64)


class ReverseValue:
    """`kernel(trace)` for a plan `stlc.plan.reduction_levels` admits; other inputs go to
    the generic kernel."""

    def __init__(self, plan: Plan, n_signals: int, generic: Any) -> None:
        self.plan = plan
        self._s = n_signals
        self._generic = generic
        self._consts = {i.dest: float(i.params[0]) for i in plan.instrs if i.kind == "const"}
        self._reads = plan_reads(plan)
        self._by_column: ReverseValue | None = None  # for mappings, built on first use
        level = reduction_levels(plan)
        assert level is not None
        by_dest = {i.dest: i for i in plan.instrs}
        # per reduction: the per-step instructions it reads, in plan order
        self._below: dict[int, list[Any]] = {}
        for ins in plan.instrs:
            if ins.kind in ("headmin", "headmax", "first", "last"):
                need: set[int] = set()
                stack = [ins.args[0]]
                while stack:
                    i = stack.pop()
                    if i in need or level[i] != "T":
                        continue
                    need.add(i)
                    stack.extend(by_dest[i].args)
                self._below[ins.dest] = [i for i in plan.instrs if i.dest in need]
        self._upper = [i for i in plan.instrs if level[i.dest] == "B"]
        self.backward_source = backward_source(self)
        namespace: dict[str, Any] = {"torch": torch, "OPS": _OPS, "math": math}
        exec(compile(self.backward_source, "<stlc reverse pass>", "exec"), namespace)
        self._backward = namespace["backward"]
        self._cpu = _CpuPass.build(self)  # None without numba
        self._fused = _cpu_forward(plan, n_signals, generic)  # None without numba

    def _pick_kind(self, head: Any) -> str:
        """How a reduction's pick is held: an index tensor, or the fixed step 0 / -1."""
        return {"first": "0", "last": "-1"}.get(head.kind, "index")

    def __call__(self, trace: Any) -> Any:
        if type(trace) is torch.Tensor and trace.ndim >= 2 and trace.shape[-1] == self._s:
            # the planner's call, with the fewest checks (each costs ~1 us)
            if trace.requires_grad and torch.is_grad_enabled():
                if trace.is_floating_point() and trace.shape[-2] >= 1:
                    return _PlanFunction.apply(trace, self)  # type: ignore[no-untyped-call]
            elif (self._fused is not None and trace.is_cpu and trace.dtype in FLOATS
                  and trace.shape[-2] >= 1):  # no graph: numba's fused loop, in place
                return torch.from_numpy(np.asarray(self._fused(trace.detach().numpy())))
            return self._generic(trace)
        if hasattr(trace, "keys"):  # a mapping: its columns stacked, for the remapped plan
            stacked = self._stacked(trace)
            if stacked is None:
                arrays = self._cpu_arrays(trace)
                if arrays is not None:  # no graph to build: numba's loop reads them in place
                    return torch.from_numpy(np.asarray(self._fused(arrays)))
                return self._generic(trace)
            if self._by_column is None:
                self._by_column = ReverseValue(remap_columns(self.plan), len(self._reads),
                                               self._generic)
            return _PlanFunction.apply(stacked, self._by_column)  # type: ignore[no-untyped-call]
        if (not isinstance(trace, torch.Tensor) or not trace.is_floating_point()
                or trace.ndim < 2 or trace.shape[-1] != self._s or trace.shape[-2] < 1):
            return self._generic(trace)
        if trace.requires_grad and torch.is_grad_enabled():
            return _PlanFunction.apply(trace, self)  # type: ignore[no-untyped-call]
        # no graph to build: numba's fused loop for a CPU tensor, else the generic kernel
        if self._fused is not None and trace.is_cpu and trace.dtype in FLOATS:
            return torch.from_numpy(np.asarray(self._fused(trace.detach().numpy())))
        return self._generic(trace)

    def _cpu_arrays(self, trace: Any) -> dict[str, np.ndarray] | None:
        """The mapping's read signals as numpy views, for numba's fused loop, when they are
        float32/float64 CPU tensors and no graph is to be built; else None."""
        if self._fused is None or not self._reads:
            return None
        if any(name not in trace for _, name in self._reads):
            return None
        columns = [trace[name] for _, name in self._reads]
        grad = torch.is_grad_enabled()
        if any(not isinstance(c, torch.Tensor) or c.device.type != "cpu" or c.dtype not in FLOATS
               or (grad and c.requires_grad) for c in columns):
            return None
        return {name: c.detach().numpy() for (_, name), c in zip(self._reads, columns,
                                                                   strict=True)}

    def _stacked(self, trace: Any) -> torch.Tensor | None:
        """The mapping's columns this plan reads as one tensor `(..., T, len(reads))` (one
        stack: its backward hands each signal its gradient), when they are tensors alike in
        shape, dtype and device and a graph is to be built; else None (the generic kernel:
        its values and errors)."""
        if not self._reads or not torch.is_grad_enabled():
            return None
        if any(name not in trace for _, name in self._reads):
            return None
        columns = [trace[name] for _, name in self._reads]
        head = columns[0]
        if (not isinstance(head, torch.Tensor) or not head.is_floating_point()
                or head.ndim < 1 or head.shape[-1] < 1):
            return None
        if any(not isinstance(c, torch.Tensor) or c.shape != head.shape or c.dtype != head.dtype
               or c.device != head.device for c in columns):
            return None
        if not any(c.requires_grad for c in columns):
            return None  # no graph to build: the generic kernel, as for an array
        return torch.stack(columns, dim=-1)

    # -- forward ------------------------------------------------------------------------------
    def forward(self, trace: torch.Tensor) -> tuple[torch.Tensor, Any]:
        """The value at t = 0, the per-trace values and each reduction's pick (the arg-min or
        arg-max step): all the backward needs. Per-step values are not kept. On CPU with
        numba, one compiled loop (`_CpuPass`); else one torch op an instruction."""
        cpu = self._cpu
        if cpu is not None and cpu.saving is not None and trace.device.type == "cpu" \
                and trace.dtype in FLOATS:
            return cpu.forward(trace)
        return self._torch_forward(trace)

    def _torch_forward(self, trace: torch.Tensor) -> tuple[torch.Tensor,
                                                         tuple[dict[int, Any], dict[int, Any]]]:
        v: dict[int, Any] = {}
        picks: dict[int, Any] = {}
        for ins in self.plan.instrs:
            d, k, a = ins.dest, ins.kind, ins.args
            if k == "const":
                v[d] = self._consts[d]
            elif k == "signal":
                v[d] = trace[..., int(ins.params[0])]
            elif k in ir.POINTWISE:
                v[d] = getattr(_OPS, k)(*(v[i] for i in a))
            elif k in ("headmin", "headmax"):
                x = v[a[0]]
                w = float(ins.params[0])
                part = x if w >= x.shape[-1] - 1 else x[..., : int(w) + 1]
                best = torch.min(part, dim=-1) if k == "headmin" else torch.max(part, dim=-1)
                v[d], picks[d] = best.values, best.indices
            elif k in ("first", "last"):
                v[d] = v[a[0]][..., 0 if k == "first" else -1]
            else:  # pragma: no cover - reduction_levels refused it
                raise AssertionError(k)
        upper = {i.dest: v[i.dest] for i in self._upper}
        return v[self.plan.result], (upper, picks)

    # -- backward -----------------------------------------------------------------------------
    def backward(self, trace: torch.Tensor, saved: Any, g: torch.Tensor) -> torch.Tensor:
        """The gradient w.r.t. the trace (see `backward_source`): one compiled loop for a CPU
        trace when numba is installed, tensor ops otherwise."""
        if type(saved) is _Saved:  # the compiled forward's arrays
            assert self._cpu is not None
            return self._cpu.backward(trace, saved, g)
        upper, picks = saved
        if self._cpu is not None and trace.device.type == "cpu":
            return self._cpu.backward(trace, self._cpu.pack(trace, upper, picks), g)
        return self._backward(trace, upper, picks, g)  # type: ignore[no-any-return]


# A pointwise kind's gradient rule: (the gradient of its value, its operands' source, whether
# the scalar form) -> (lines to emit first, each operand's share by position). Under torch's
# own formulas: `abs` multiplies by `sgn`; min/max give the loser 0, a tie half each, a NaN
# both in full; `truth` passes the gradient only where its input is NaN.
Rule: TypeAlias = Callable[[str, list[str], bool], tuple[list[str], list[tuple[int, str]]]]


def _extreme(kind: str) -> Rule:
    def rule(gd: str, arg: list[str], scalar: bool) -> tuple[list[str], list[tuple[int, str]]]:
        x, y = arg
        lose_x, lose_y = (f"{x} > {y}", f"{x} < {y}") if kind == "min" else (
            f"{x} < {y}", f"{x} > {y}")
        if scalar:
            return ([f"h = {gd} / 2 if {x} == {y} else {gd}"],
                    [(0, f"(0.0 if {lose_x} else h)"), (1, f"(0.0 if {lose_y} else h)")])
        return ([f"h = torch.where({x} == {y}, {gd} / 2, {gd})"],
                [(0, f"h.masked_fill({lose_x}, 0)"), (1, f"h.masked_fill({lose_y}, 0)")])
    return rule


def _truth(gd: str, arg: list[str], scalar: bool) -> tuple[list[str], list[tuple[int, str]]]:
    x = arg[0]
    return [], [(0, f"({gd} if {x} != {x} else 0.0)" if scalar else
                 f"torch.where(torch.isnan({x}), {gd}, torch.zeros_like({gd}))")]


BACKWARD: dict[str, Rule | None] = {
    "signal": None,  # the trace: its gradient is written out (`_Backward.on_signal`)
    "const": None,  # no gradient
    "truth": _truth,
    "neg": lambda gd, arg, scalar: ([], [(0, f"-{gd}")]),
    "abs": lambda gd, arg, scalar: (
        [], [(0, f"{gd} * {'_sgn' if scalar else 'torch.sgn'}({arg[0]})")]),
    "add": lambda gd, arg, scalar: ([], [(0, gd), (1, gd)]),
    "sub": lambda gd, arg, scalar: ([], [(0, gd), (1, f"-{gd}")]),
    "mul": lambda gd, arg, scalar: ([], [(0, f"{gd} * {arg[1]}"), (1, f"{gd} * {arg[0]}")]),
    "div": lambda gd, arg, scalar: (
        [], [(0, f"{gd} / {arg[1]}"), (1, f"-{gd} * {arg[0]} / ({arg[1]} * {arg[1]})")]),
    "min": _extreme("min"),
    "max": _extreme("max"),
    "winmin": None,  # temporal kinds: `reduction_levels` admits no plan holding them
    "winmax": None,
    "until": None,
    "shift": None,
    "rev": None,
}
"""The backward column of the op table (`stlc.ir.ROWS`): each kind's gradient rule."""

ROUNDS_APART: frozenset[str] = frozenset({"div"})
"""The kinds torch rounds unlike numpy and numba (`3 / x`: ~30 % of random x differ in the
last bit), whose plans keep torch's forward: every other kind is exactly rounded alike."""

_REDUCTIONS = ("headmin", "headmax", "first", "last")


def backward_source(rv: ReverseValue, *, scalar: bool = False) -> str:
    """Straight-line Python computing the gradient w.r.t. the trace.

    A reduction passes its gradient to one step per trace (its pick), so below it everything
    is recomputed and differentiated at that step only: one gather of the trace's rows at the
    pick, O(B) ops on those rows, one scatter-add back. Above the reductions the saved
    per-trace values `U` are differentiated densely. Written out once per plan, so a call runs
    no interpreter loop over instructions; only plan indices and `literal`s reach the
    text.

    Two forms of the same walk: tensor ops, `backward(trace, U, P, g)` returning the gradient
    (any device); or (`scalar`) a loop over traces for numba, `backward(tr, g, out, U, P)` on
    numpy arrays (`U[j, b]`: the `j`-th per-trace value of `rv._upper`; `P[j, b]`: the `j`-th
    indexed reduction's pick), adding into `out` (CPU tensors, when numba is installed).
    """
    return _Backward(rv, scalar).source()


class _Backward:
    """The writer of `backward_source`: the header, the dense pass over the per-trace values,
    then one section per reduction at its picked step."""

    def __init__(self, rv: ReverseValue, scalar: bool) -> None:
        self.rv, self.scalar, self.consts = rv, scalar, rv._consts
        self.heads = [i for i in rv._upper if i.kind in _REDUCTIONS]
        self.row = {d: j for j, d in enumerate(i.dest for i in rv._upper)}
        self.picked = {h.dest: j for j, h in enumerate(
            h for h in self.heads if rv._pick_kind(h) == "index")}
        self.lines: list[str] = []
        self.pad = "        " if scalar else "    "
        self.columns: dict[int, str] = {}

    def emit(self, text: str) -> None:
        self.lines.append(self.pad + text)

    def source(self) -> str:
        rv = self.rv
        if self.scalar:
            self.lines += ["def backward(tr, g, out, U, P):",
                           "    PINF = math.inf", "    NINF = -math.inf",
                           "    for b in range(tr.shape[0]):",
                           # `out` comes uninitialised: each trace's rows are zeroed where
                           # they are written, one pass over the gradient instead of a memset
                           # and a scatter
                           "        for t in range(tr.shape[1]):",
                           *(f"            out[b, t, {c}] = 0.0" for c in range(rv._s))]
            defined = self.reverse(rv._upper, lambda i: f"U[{self.row[i]}, b]",
                                   lambda i: f"g{i}", {rv.plan.result: "g[b]"})
        else:
            self.lines += ["def backward(trace, U, P, g):", "    out = torch.zeros_like(trace)"]
            defined = self.reverse(rv._upper, lambda i: f"U[{i}]", lambda i: f"g{i}",
                                   {rv.plan.result: "g"})
        for n, head in enumerate(self.heads):
            if head.dest in defined:
                self.reduction(n, head)
        if not self.scalar:
            self.lines.append("    return out")
        return "\n".join(self.lines) + "\n"

    def reverse(self, instrs: list[Any], value: Callable[[int], str],
                grad_name: Callable[[int], str], seed: dict[int, str]) -> set[int]:
        """Emit the reverse pass over `instrs`, whose gradients start from `seed`."""
        defined: set[int] = set()
        for i, text in seed.items():
            self.emit(f"{grad_name(i)} = {text}")
            defined.add(i)

        def give(i: int, text: str) -> None:
            if i in self.consts:
                return
            name = grad_name(i)
            self.emit(f"{name} = {name} + {text}" if i in defined else f"{name} = {text}")
            defined.add(i)

        for ins in reversed(instrs):
            if ins.dest not in defined or ins.kind in _REDUCTIONS:
                continue
            gd, a = grad_name(ins.dest), ins.args
            if ins.kind == "signal":
                self.on_signal(int(ins.params[0]), gd)
                continue
            rule = BACKWARD.get(ins.kind)
            if rule is None:  # pragma: no cover - reduction_levels refused it
                raise AssertionError(ins.kind)
            arg = [literal(self.consts[i]) if i in self.consts else value(i) for i in a]
            first, shares = rule(gd, arg, self.scalar)
            for line in first:
                self.emit(line)
            for position, text in shares:
                give(a[position], text)
        return defined

    def on_signal(self, column: int, gd: str) -> None:
        if self.scalar:
            self.emit(f"out[b, p, {column}] += {gd}")
        else:
            cs = self.columns
            cs[column] = f"{cs[column]} + {gd}" if column in cs else gd

    def reduction(self, n: int, head: Any) -> None:
        """The section of reduction `head`: its picked step's values, then their reverse."""
        rv, scalar = self.rv, self.scalar
        pick = rv._pick_kind(head)
        self.columns = {}
        if scalar:
            self.emit(f"p = P[{self.picked[head.dest]}, b]" if pick == "index"
                      else ("p = 0" if pick == "0" else "p = tr.shape[1] - 1"))
        elif pick == "index":
            self.emit(f"p = P[{head.dest}]")
            self.emit("ix = p[..., None, None].expand(*p.shape, 1, trace.shape[-1])")
            self.emit("rows = trace.gather(-2, ix).squeeze(-2)")
        else:
            self.emit(f"rows = trace[..., {pick}, :]")
        for ins in rv._below[head.dest]:  # the per-step values at the picked step only
            if ins.kind == "signal":
                column = int(ins.params[0])
                self.emit(f"r{ins.dest} = tr[b, p, {column}]" if scalar
                          else f"r{ins.dest} = rows[..., {column}]")
                continue
            args = [literal(self.consts[i]) if i in self.consts else f"r{i}" for i in ins.args]
            code = template(ins.kind).format(*args) if scalar else CODE_FOR_OP[ins.kind].format(
                args=", ".join(args), a=args, params="", p=[])
            self.emit(f"r{ins.dest} = {code}")
        self.reverse(rv._below[head.dest], lambda i: f"r{i}", lambda i: f"b{n}_{i}",
                     {head.args[0]: f"g{head.dest}"})
        if scalar:
            return
        stack = ", ".join(self.columns.get(c, "zero") for c in range(rv._s))
        if len(self.columns) < rv._s:
            self.emit("zero = torch.zeros_like(rows[..., 0])")
        self.emit(f"gr = torch.stack([{stack}], dim=-1)")
        if pick == "index":
            self.emit("out.scatter_add_(-2, ix, gr.unsqueeze(-2))")
        else:
            self.emit(f"out[..., {pick}, :] += gr")


def saving_source(rv: ReverseValue) -> str | None:
    """Straight-line Python of `forward(tr, k, out, U, P)` for numba: the t = 0 value of each
    trace of `tr (B, T, S)` into `out`, and what the backward reads (`backward_source`'s
    scalar form), in the same loop: the per-trace values into `U`, each indexed reduction's
    pick into `P`. None for plans with a division (torch rounds `c / x` unlike numba).

    Values are the generic kernel's: per-step and per-trace ops are numba's fused templates
    (exactly rounded alike in the trace's dtype: the constants come from `k`, typed like the
    trace), and a reduction follows `torch.min(dim)`/`torch.max(dim)`'s CPU loop, which the
    generic kernel and the tensor form of this pass call: it moves only to a strictly smaller
    (larger) value or a NaN, and stops at the first NaN, so at a tie the pick is the first
    step, and the value is the picked step's.
    """
    if any(i.kind in ROUNDS_APART for i in rv.plan.instrs):
        return None
    level = reduction_levels(rv.plan)
    assert level is not None
    name: dict[int, str] = {}
    consts = 0
    before: list[str] = []
    inside: list[str] = []
    after: list[str] = []
    uppers = [i.dest for i in rv._upper]
    picked = [h.dest for h in rv._upper if h.kind in ("headmin", "headmax")]
    for ins in rv.plan.instrs:
        d, args = ins.dest, [name.get(a, "") for a in ins.args]
        if ins.kind == "const":
            name[d] = f"k[{consts + 3}]"
            consts += 1
        elif ins.kind == "signal":
            column = column_index(ins, rv._s)
            assert column is not None
            name[d] = f"v{d}"
            inside.append(f"v{d} = tr[b, t, {column}]")
        elif ins.kind in ir.POINTWISE:
            name[d] = f"v{d}"
            text = f"v{d} = {template(ins.kind).format(*args)}"
            (inside if level[d] == "T" else after).append(text)
        elif ins.kind in ("first", "last"):
            name[d] = f"v{d}"
            before.append(f"v{d} = NAN")
            inside.append(f"if t == {'0' if ins.kind == 'first' else 'last'}:\n"
                          f"    v{d} = {args[0]}")
        else:  # headmin, headmax
            name[d] = f"v{d}"
            w = float(ins.params[0])
            better = ">=" if ins.kind == "headmin" else "<="
            before += [f"v{d} = {'PINF' if ins.kind == 'headmin' else 'NINF'}", f"p{d} = 0"]
            update = (f"if v{d} == v{d} and not ({args[0]} {better} v{d}):\n"
                      f"    v{d} = {args[0]}\n    p{d} = t")
            inside.append(update if math.isinf(w) else
                          f"if t <= {int(w)}:\n" + "\n".join(
                              "    " + part for part in update.split("\n")))
    lines = ["def forward(tr, k, out, U, P):", "    PINF = k[0]", "    NINF = k[1]",
             "    NAN = k[2]", "    steps = tr.shape[1]", "    last = steps - 1",
             "    for b in range(tr.shape[0]):"]
    lines += ["        " + part for text in before for part in text.split("\n")]
    lines.append("        for t in range(steps):")
    lines += ["            " + part for text in inside for part in text.split("\n")]
    lines += ["        " + part for text in after for part in text.split("\n")]
    lines += [f"        U[{j}, b] = {name[d]}" for j, d in enumerate(uppers)]
    lines += [f"        P[{j}, b] = p{d}" for j, d in enumerate(picked)]
    lines.append(f"        out[b] = {name[rv.plan.result]}")
    return "\n".join(lines) + "\n"


class _Saved:
    """What the compiled forward keeps for the backward, numpy arrays over the flattened batch:
    the trace's view `(B, T, S)` (the tensor itself is saved with `save_for_backward`, whose
    version check refuses a trace changed in place since), per-trace values `U (n, B)` and
    picks `P (m, B)`."""

    __slots__ = ("picks", "trace", "upper")

    def __init__(self, trace: np.ndarray, upper: np.ndarray, picks: np.ndarray) -> None:
        self.trace, self.upper, self.picks = trace, upper, picks


class _CpuPass:
    """Both halves of the reverse pass for CPU tensors, as numba loops over their numpy views:
    the forward that also keeps the picks (`saving_source`; None for plans with a division,
    whose forward stays torch's) and the backward (`backward_source`, scalar form)."""

    def __init__(self, rv: ReverseValue, nb: Any) -> None:
        self.source = backward_source(rv, scalar=True)

        def sgn(x: Any) -> Any:  # torch.sgn: 0 at NaN and at 0
            return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)

        inline = nb.njit(inline="always", **JIT)
        namespace: dict[str, Any] = {**helpers(), "_sgn": inline(sgn), "math": math}
        exec(compile(self.source, "<stlc reverse pass, scalar>", "exec"), namespace)
        self._backward = nb.njit(**JIT)(namespace["backward"])
        self._uppers = [i.dest for i in rv._upper]
        self._picked = [h.dest for h in rv._upper if h.kind in ("headmin", "headmax")]
        self.saving_source = saving_source(rv)
        self.saving: Any = None
        if self.saving_source is not None:
            namespace = dict(helpers())
            exec(compile(self.saving_source, "<stlc reverse pass, saving forward>", "exec"),
                 namespace)
            self.saving = nb.njit(**JIT)(namespace["forward"])
            consts = [rv._consts[i.dest] for i in rv.plan.instrs if i.kind == "const"]
            self._k = constant_tables(consts)

    @staticmethod
    def build(rv: ReverseValue) -> _CpuPass | None:
        nb = numba_module()
        return None if nb is None else _CpuPass(rv, nb)

    def forward(self, trace: torch.Tensor) -> tuple[torch.Tensor, _Saved]:
        steps, signals = trace.shape[-2:]
        tr = trace.detach().reshape(-1, steps, signals).numpy()
        rows = tr.shape[0]
        out = np.empty(rows, dtype=tr.dtype)
        saved = _Saved(tr, np.empty((len(self._uppers), rows), dtype=tr.dtype),
                       np.empty((len(self._picked), rows), dtype=np.int64))
        self.saving(tr, self._k[tr.dtype.type], out, saved.upper, saved.picks)
        value = torch.from_numpy(out)
        return (value if trace.ndim == 3 else value.reshape(trace.shape[:-2])), saved

    def pack(self, trace: torch.Tensor, upper: dict[int, Any],
             picks: dict[int, Any]) -> _Saved:
        """The torch forward's per-trace values and picks as the loop's arrays."""
        steps, signals = trace.shape[-2:]
        tr = trace.detach().reshape(-1, steps, signals).numpy()
        rows = tr.shape[0]
        u = np.empty((len(self._uppers), rows), dtype=tr.dtype)
        p = np.empty((len(self._picked), rows), dtype=np.int64)
        for j, d in enumerate(self._uppers):
            u[j] = upper[d].detach().reshape(-1).numpy()
        for j, d in enumerate(self._picked):
            p[j] = picks[d].reshape(-1).numpy()
        return _Saved(tr, u, p)

    def backward(self, trace: torch.Tensor, saved: _Saved, g: torch.Tensor) -> torch.Tensor:
        # the fewest calls: each torch or numpy call here costs ~1-5 us on this path
        tr = saved.trace
        grad = np.empty(tr.shape, dtype=tr.dtype)  # zeroed by the loop, row by row
        self._backward(tr, (g if g.ndim == 1 else g.reshape(-1)).detach().numpy(), grad,
                       saved.upper, saved.picks)
        out = torch.from_numpy(grad)
        return out if trace.ndim == 3 else out.reshape(trace.shape)


def _cpu_forward(plan: Plan, n_signals: int, generic: Any) -> Any:
    """numba's fused t = 0 loop (`stlc.backends.numba_backend.FusedValue`) over the numpy
    views of CPU tensors, for calls that build no graph: one compiled loop instead of one
    torch op (~5 us of dispatch each) an instruction, what a sampling planner calls every
    generation. None without numba, and for plans with a division: `3 / x` rounds
    differently in torch than in numpy and numba (~30 % of random x differ in the last bit),
    and the generic kernel's values are the contract; every other op is exactly rounded
    alike in all three."""
    if numba_module() is None or any(i.kind in ROUNDS_APART for i in plan.instrs):
        return None
    from stlc.backends.numba_backend import FusedValue, fused_source

    fused = fused_source(plan, n_signals)
    reads = plan_reads(plan)
    columns = fused_source(remap_columns(plan), len(reads), by_column=True)
    if fused is None or columns is None or not reads:
        return None
    return FusedValue(*fused, n_signals, generic, by_column=columns[0], reads=reads)


class _PlanFunction(torch.autograd.Function):
    @staticmethod
    def forward(ctx: Any, trace: torch.Tensor, runner: ReverseValue) -> torch.Tensor:
        value, saved = runner.forward(trace)
        ctx.runner, ctx.saved = runner, saved
        ctx.save_for_backward(trace)
        return value

    @staticmethod
    def backward(ctx: Any, g: torch.Tensor) -> tuple[torch.Tensor, None]:
        (trace,) = ctx.saved_tensors
        return ctx.runner.backward(trace, ctx.saved, g), None


def fast_paths(value_plan: Plan, signal_plan: Plan, n_signals: int, value: Any,
               signal: Any) -> tuple[Any, Any]:
    """The registry's hook (`stlc.backends`): this reverse pass for a t = 0 plan
    `reduction_levels` admits; the whole signal stays generic."""
    if reduction_levels(value_plan) is not None:
        value = ReverseValue(value_plan, n_signals, value)  # own backward
    return value, signal


__all__ = ["BACKWARD", "ReverseValue", "backward_source", "fast_paths"]
