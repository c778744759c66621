"""Compiled robustness kernels: `stlc.compile(spec, backend="numpy" | "torch", smooth=None)`.

What goes in: a checked `Spec`, a backend name, and optionally a soft min/max temperature.
What comes out: a `Kernel`. `kernel(trace)` is the robustness at t = 0, shape `(...)`;
`kernel.signal(trace)` the robustness at every step, shape `(..., T)`. A trace is an array
`(..., T, S)` with its columns in `spec.schema` order, or a mapping `name -> (..., T)` (names
the spec does not read are ignored). float32 and float64 are kept; other dtypes become float64
(numpy) or torch's default dtype. torch kernels run on the input's device and are
differentiable. Semantics: docs/semantics.md.

The spec is lowered once (`stlc.lower`) to the IR and scheduled here into a straight-line
`Plan`: one instruction per IR node. The same plan is run by `Kernel` through a backend's op
table and rendered to Python source by `stlc.codegen`, so both paths compute the same thing.

    >>> import numpy as np, stlc
    >>> from stlc.ast import Always, Compare, Name, Num
    >>> from stlc.program import Spec
    >>> from stlc.schema import Schema
    >>> spec = Spec("low", Always(None, Compare("<", Name("x"), Num(1.0))),
    ...             Schema.from_signals("s", {"x": "float"}))
    >>> k = stlc.compile(spec)
    >>> k(np.array([[0.5], [0.25], [0.75]]))
    np.float64(0.25)
    >>> k.signal({"x": np.array([0.5, 0.25, 0.75])})
    array([0.25, 0.25, 0.25])
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal, TypeAlias

from stlc import ir
from stlc.backends import window
from stlc.ir import Op
from stlc.lower import lower_spec
from stlc.program import Spec

Backend: TypeAlias = Literal["numpy", "torch"]
BACKENDS: tuple[Backend, ...] = ("numpy", "torch")


@dataclass(frozen=True, slots=True)
class Instr:
    """`v[dest] = kind(v[args]..., *params)`; `signal` reads a column, `const` is a number.

    Beyond the IR kinds, `first` is x[..., 0] and `headmin`/`headmax` reduce x[..., :w + 1]:
    the value at t = 0 of a window over x, without computing the window at every step.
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


def schedule(root: Op, *, at_zero: bool) -> Plan:
    """The instructions computing `root`'s whole signal, or (`at_zero`) only its t = 0 value."""
    instrs: list[Instr] = []
    full: dict[int, int] = {}
    first: dict[int, int] = {}

    def emit(kind: str, args: tuple[int, ...], params: tuple[ir.Param, ...]) -> int:
        instrs.append(Instr(len(instrs), kind, args, params))
        return len(instrs) - 1

    def signal_of(node: Op) -> int:
        if id(node) not in full:
            args = tuple(signal_of(a) for a in node.args)
            full[id(node)] = emit(node.kind, args, node.arg)
        return full[id(node)]

    def value_at_zero(node: Op) -> int:
        if id(node) in first:
            return first[id(node)]
        if node.kind == "const":
            out = signal_of(node)
        elif node.kind in ir.POINTWISE:
            out = emit(node.kind, tuple(value_at_zero(a) for a in node.args), node.arg)
        elif node.kind in ("winmin", "winmax"):
            out = emit("head" + node.kind[3:], (signal_of(node.args[0]),), node.arg)
        else:
            out = emit("first", (signal_of(node),), ())
        first[id(node)] = out
        return out

    result = value_at_zero(root) if at_zero else signal_of(root)
    return Plan(tuple(instrs), result, at_zero)


def make_ops(backend: Backend, smooth: float | None = None) -> Any:
    """The op table of `backend` (torch is imported only when asked for)."""
    if smooth is not None and not (isinstance(smooth, int | float) and 0 < smooth < math.inf):
        raise ValueError(f"smooth must be a positive temperature or None, not {smooth!r}")
    if backend == "numpy":
        from stlc.backends.numpy_backend import NumpyOps
        return NumpyOps(smooth)
    if backend == "torch":
        try:
            from stlc.backends.torch_backend import TorchOps
        except ModuleNotFoundError as exc:
            raise ModuleNotFoundError(
                "the torch backend needs torch: pip install 'stlc[torch]'") from exc
        return TorchOps(smooth)
    raise ValueError(f"unknown backend {backend!r}; expected one of "
                     + ", ".join(repr(b) for b in BACKENDS))


def run(ops: Any, plan: Plan, column: Any, ref: Any) -> Any:
    """Execute `plan`; `column(index, name)` gives a signal `(..., T)`, `ref` any such array."""
    v: list[Any] = [None] * len(plan.instrs)
    for ins in plan.instrs:
        args = [v[a] for a in ins.args]
        kind = ins.kind
        if kind == "signal":
            v[ins.dest] = column(ins.params[0], ins.params[1])
        elif kind == "const":
            v[ins.dest] = float(ins.params[0])
        elif kind in ir.POINTWISE:
            v[ins.dest] = getattr(ops, kind)(*args)
        else:
            # Constants are Python floats (numpy scalars subclass float: test the type exactly).
            args = [ops.full(ref, a) if type(a) is float else a for a in args]
            if kind == "first":
                v[ins.dest] = args[0][..., 0]
            elif kind in ("headmin", "headmax"):
                v[ins.dest] = window.head(ops, args[0], float(ins.params[0]), kind[4:])
            else:
                impl: Any = window.TEMPORAL[kind]
                v[ins.dest] = impl(ops, *args, *ins.params)
    out = v[plan.result]
    if type(out) is float:  # a formula that reads no signal, e.g. `always true`
        out = ops.full(ref, out)
        return out[..., 0] if plan.at_zero else out
    return out


class Kernel:
    """A spec's robustness, compiled for one backend. See the module docstring."""

    def __init__(self, spec: Spec, backend: Backend = "numpy", *,
                 smooth: float | None = None) -> None:
        self.spec = spec
        self.backend = backend
        self.smooth = smooth
        self.ops = make_ops(backend, smooth)
        self.ir = lower_spec(spec)
        self.names = spec.schema.names
        self.reads = tuple(sorted({(int(n.arg[0]), str(n.arg[1])) for n in ir.nodes(self.ir)
                                   if n.kind == "signal"}))
        self.signal_plan = schedule(self.ir, at_zero=False)
        self.value_plan = schedule(self.ir, at_zero=True)

    def __repr__(self) -> str:
        smooth = "" if self.smooth is None else f", smooth={self.smooth}"
        return f"Kernel({self.spec.name!r}, backend={self.backend!r}{smooth})"

    def signal(self, trace: Any) -> Any:
        """Robustness at every step, shape `(..., T)`."""
        column, ref = window.trace_columns(self.ops, trace, self.names, self.reads)
        return run(self.ops, self.signal_plan, column, ref)

    def __call__(self, trace: Any) -> Any:
        """Robustness at t = 0, shape `(...)`."""
        column, ref = window.trace_columns(self.ops, trace, self.names, self.reads)
        return run(self.ops, self.value_plan, column, ref)


def compile(spec: Spec, backend: Backend = "numpy", *, smooth: float | None = None) -> Kernel:
    """Compile `spec` to a robustness kernel for `backend` ("numpy" or "torch").

    `smooth=tau` replaces every min/max by a log-sum-exp soft version with temperature `tau`,
    an approximation for gradient-based optimisation (docs/semantics.md).
    """
    return Kernel(spec, backend, smooth=smooth)
