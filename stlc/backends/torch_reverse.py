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
from typing import Any

import numpy as np
import torch

from stlc import ir
from stlc.backends.scalar import JIT, helpers, literal, numba_module, template
from stlc.backends.torch_backend import TorchOps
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
        self._cpu = _cpu_backward(self)  # None without numba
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
    def forward(self, trace: torch.Tensor) -> tuple[torch.Tensor, tuple[dict[int, Any],
                                                                        dict[int, Any]]]:
        """The value at t = 0, the per-trace values and each reduction's pick (the arg-min or
        arg-max step): all the backward needs. Per-step values are not kept."""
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
    def backward(self, trace: torch.Tensor, saved: tuple[dict[int, Any], dict[int, Any]],
                 g: torch.Tensor) -> torch.Tensor:
        """The gradient w.r.t. the trace (see `backward_source`): one compiled loop for a CPU
        trace when numba is installed, tensor ops otherwise."""
        upper, picks = saved
        if self._cpu is not None and trace.device.type == "cpu":
            return self._cpu(trace, upper, picks, g)  # type: ignore[no-any-return]
        return self._backward(trace, upper, picks, g)  # type: ignore[no-any-return]


def backward_source(rv: ReverseValue, *, scalar: bool = False) -> str:
    """Straight-line Python computing the gradient w.r.t. the trace.

    A reduction passes its gradient to one step per trace (its pick), so below it everything
    is recomputed and differentiated at that step only: one gather of the trace's rows at the
    pick, O(B) ops on those rows, one scatter-add back. Above the reductions the saved
    per-trace values `U` are differentiated densely. Written out once per plan, so a call runs
    no interpreter loop over instructions; only plan indices and `literal`s reach the
    text.

    Two forms of the same walk: tensor ops, `backward(trace, U, P, g)` returning the gradient
    (any device); or (`scalar`) a loop over traces for numba, `backward(tr, g, out, U..., P...)`
    on flat numpy arrays, writing into `out` (CPU tensors, when numba is installed).
    """
    consts = rv._consts
    heads = [i for i in rv._upper if i.kind in ("headmin", "headmax", "first", "last")]
    upper_values = [i.dest for i in rv._upper]
    if scalar:
        arrays = [f"U{d}" for d in upper_values] + [f"P{h.dest}" for h in heads
                                                  if rv._pick_kind(h) == "index"]
        lines = [f"def backward(tr, g, out, {', '.join(arrays)}):",
                 "    PINF = math.inf", "    NINF = -math.inf",
                 "    for b in range(tr.shape[0]):"]
        pad = "        "
    else:
        lines = ["def backward(trace, U, P, g):", "    out = torch.zeros_like(trace)"]
        pad = "    "

    def emit(text: str) -> None:
        lines.append(pad + text)

    def const(i: int) -> str:
        return literal(consts[i])

    def reverse(instrs: list[Any], value: Any, grad_name: Any, seed: dict[int, str],
                on_signal: Any) -> set[int]:
        """Emit the reverse pass over `instrs`, whose gradients start from `seed`."""
        defined: set[int] = set()
        for i, text in seed.items():
            emit(f"{grad_name(i)} = {text}")
            defined.add(i)

        def give(i: int, text: str) -> None:
            if i in consts:
                return
            name = grad_name(i)
            emit(f"{name} = {name} + {text}" if i in defined else f"{name} = {text}")
            defined.add(i)

        for ins in reversed(instrs):
            if ins.dest not in defined or ins.kind in ("headmin", "headmax", "first", "last"):
                continue
            gd, k, a = grad_name(ins.dest), ins.kind, ins.args
            arg = [const(i) if i in consts else value(i) for i in a]
            if k == "signal":
                on_signal(int(ins.params[0]), gd)
            elif k == "neg":
                give(a[0], f"-{gd}")
            elif k == "abs":
                give(a[0], f"{gd} * {'_sgn' if scalar else 'torch.sgn'}({arg[0]})")
            elif k == "add":
                give(a[0], gd)
                give(a[1], gd)
            elif k == "sub":
                give(a[0], gd)
                give(a[1], f"-{gd}")
            elif k == "mul":
                give(a[0], f"{gd} * {arg[1]}")
                give(a[1], f"{gd} * {arg[0]}")
            elif k == "div":
                give(a[0], f"{gd} / {arg[1]}")
                give(a[1], f"-{gd} * {arg[0]} / ({arg[1]} * {arg[1]})")
            elif k in ("min", "max"):
                x, y = arg
                lose_x, lose_y = (f"{x} > {y}", f"{x} < {y}") if k == "min" else (
                    f"{x} < {y}", f"{x} > {y}")
                # torch's formulas: the loser gets 0, a tie half each, a NaN both in full
                if scalar:
                    emit(f"h = {gd} / 2 if {x} == {y} else {gd}")
                    give(a[0], f"(0.0 if {lose_x} else h)")
                    give(a[1], f"(0.0 if {lose_y} else h)")
                else:
                    emit(f"h = torch.where({x} == {y}, {gd} / 2, {gd})")
                    give(a[0], f"h.masked_fill({lose_x}, 0)")
                    give(a[1], f"h.masked_fill({lose_y}, 0)")
            elif k == "truth":
                give(a[0], f"({gd} if {arg[0]} != {arg[0]} else 0.0)" if scalar else
                     f"torch.where(torch.isnan({arg[0]}), {gd}, torch.zeros_like({gd}))")
            else:  # pragma: no cover - reduction_levels refused it
                raise AssertionError(k)
        return defined

    if scalar:
        defined = reverse(rv._upper, lambda i: f"U{i}[b]", lambda i: f"g{i}",
                          {rv.plan.result: "g[b]"}, None)
    else:
        defined = reverse(rv._upper, lambda i: f"U[{i}]", lambda i: f"g{i}",
                          {rv.plan.result: "g"}, None)
    for n, head in enumerate(heads):
        if head.dest not in defined:
            continue
        pick = rv._pick_kind(head)
        below = rv._below[head.dest]
        columns: dict[int, str] = {}
        if scalar:
            emit(f"p = P{head.dest}[b]" if pick == "index"
                 else ("p = 0" if pick == "0" else "p = tr.shape[1] - 1"))
        elif pick == "index":
            emit(f"p = P[{head.dest}]")
            emit("ix = p[..., None, None].expand(*p.shape, 1, trace.shape[-1])")
            emit("rows = trace.gather(-2, ix).squeeze(-2)")
        else:
            emit(f"rows = trace[..., {pick}, :]")
        for ins in below:  # the per-step values at the picked step only
            if ins.kind == "signal":
                column = int(ins.params[0])
                emit(f"r{ins.dest} = tr[b, p, {column}]" if scalar
                     else f"r{ins.dest} = rows[..., {column}]")
                continue
            args = [const(i) if i in consts else f"r{i}" for i in ins.args]
            if scalar:
                emit(f"r{ins.dest} = {template(ins.kind).format(*args)}")
            else:
                emit(f"r{ins.dest} = OPS.{ins.kind}({', '.join(args)})")

        def on_signal(column: int, gd: str, columns: dict[int, str] = columns) -> None:
            if scalar:
                emit(f"out[b, p, {column}] += {gd}")
            else:
                columns[column] = f"{columns[column]} + {gd}" if column in columns else gd

        reverse(below, lambda i: f"r{i}", lambda i, n=n: f"b{n}_{i}",
                {head.args[0]: f"g{head.dest}"}, on_signal)
        if scalar:
            continue
        stack = ", ".join(columns.get(c, "zero") for c in range(rv._s))
        if len(columns) < rv._s:
            emit("zero = torch.zeros_like(rows[..., 0])")
        emit(f"gr = torch.stack([{stack}], dim=-1)")
        if pick == "index":
            emit("out.scatter_add_(-2, ix, gr.unsqueeze(-2))")
        else:
            emit(f"out[..., {pick}, :] += gr")
    if not scalar:
        lines.append("    return out")
    return "\n".join(lines) + "\n"


def _cpu_backward(rv: ReverseValue) -> Any:
    """The scalar reverse pass compiled by numba (on first use), wrapped for CPU tensors; None
    when numba is not installed."""
    nb = numba_module()
    if nb is None:
        return None
    source = backward_source(rv, scalar=True)

    def sgn(x: Any) -> Any:  # torch.sgn: 0 at NaN and at 0
        return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)

    inline = nb.njit(inline="always", **JIT)
    namespace: dict[str, Any] = {**helpers(), "_sgn": inline(sgn), "math": math}
    exec(compile(source, "<stlc reverse pass, scalar>", "exec"), namespace)
    kernel = nb.njit(**JIT)(namespace["backward"])
    uppers = [i.dest for i in rv._upper]
    picked = [h.dest for h in rv._upper if h.kind in ("headmin", "headmax")]

    def run(trace: torch.Tensor, upper: dict[int, Any], picks: dict[int, Any],
            g: torch.Tensor) -> torch.Tensor:
        steps, signals = trace.shape[-2:]
        tr = trace.detach().reshape(-1, steps, signals).numpy()
        grad = torch.zeros(tr.shape, dtype=trace.dtype)
        flat = [upper[d].detach().reshape(-1).numpy() for d in uppers]
        flat += [picks[d].reshape(-1).numpy() for d in picked]
        kernel(tr, g.detach().reshape(-1).numpy(), grad.numpy(), *flat)
        return grad.reshape(trace.shape)

    run.source = source  # type: ignore[attr-defined]
    return run


def _cpu_forward(plan: Plan, n_signals: int, generic: Any) -> Any:
    """numba's fused t = 0 loop (`stlc.backends.numba_backend.FusedValue`) over the numpy
    views of CPU tensors, for calls that build no graph: one compiled loop instead of one
    torch op (~5 us of dispatch each) an instruction, what a sampling planner calls every
    generation. None without numba, and for plans with a division: `3 / x` rounds
    differently in torch than in numpy and numba (~30 % of random x differ in the last bit),
    and the generic kernel's values are the contract; every other op is exactly rounded
    alike in all three."""
    if numba_module() is None or any(i.kind == "div" for i in plan.instrs):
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


__all__ = ["ReverseValue", "backward_source", "fast_paths"]
