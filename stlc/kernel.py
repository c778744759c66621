"""Compiled robustness kernels: `stlc.compile(spec, backend="numpy" | "torch", smooth=None)`.

What goes in: a checked `Spec`, a backend name, and optionally a soft min/max temperature.
What comes out: a `Kernel`. `kernel(trace)` is the robustness at t = 0, shape `(...)`;
`kernel.signal(trace)` the robustness at every step, shape `(..., T)`. A trace is an array
`(..., T, S)` with its columns in `spec.schema` order, or a mapping `name -> (..., T)` (names
the spec does not read are ignored). float32 and float64 are kept; other dtypes become float64
(numpy) or torch's default dtype. torch kernels run on the input's device and are
differentiable. Semantics: docs/semantics.md.

The spec is lowered once (`stlc.lower`) to the IR, scheduled into straight-line code, one
line per IR node (`stlc.codegen.kernel_functions`), and that code is compiled here against a
backend's op table: the very text `stlc compile` writes out, minus the copied op table.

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

import builtins
import math
from typing import Any, Literal, TypeAlias

from stlc import ir
from stlc.backends import window
from stlc.codegen import kernel_functions, reduction_levels, schedule
from stlc.lower import lower_spec
from stlc.program import Spec

__all__ = ["BACKENDS", "Backend", "Kernel", "compile", "make_ops"]

Backend: TypeAlias = Literal["numpy", "torch", "numba"]
# `numba` is numpy's semantics with compiled hot paths (stlc.backends.numba_backend); the
# modules `stlc compile` writes use numpy or torch only (stlc.codegen.BACKENDS).
BACKENDS: tuple[Backend, ...] = ("numpy", "torch", "numba")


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
    if backend == "numba":
        from stlc.backends.numba_backend import NumbaOps
        return NumbaOps(smooth)
    raise ValueError(f"unknown backend {backend!r}; expected one of "
                     + ", ".join(repr(b) for b in BACKENDS))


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
        # The kernel runs the same straight-line code `stlc compile` writes out, over the
        # in-process op table and window primitives.
        self.source = kernel_functions(self.ir, exact=smooth is None)
        namespace: dict[str, Any] = {"OPS": self.ops, "SIGNALS": self.names,
                                     "READS": self.reads, "math": math, "Any": Any,
                                     **window.PRIMITIVES}
        exec(builtins.compile(self.source, f"<stlc kernel {spec.name}>", "exec"), namespace)
        self._value, self._signal = namespace["robustness"], namespace["robustness_signal"]
        # torch and numba have faster paths for box/reach-shaped t = 0 plans, numba also for
        # whole signals of windows over pointwise work; every other plan keeps the code above.
        plan = schedule(self.ir, at_zero=True) if smooth is None and backend != "numpy" else None
        if backend == "torch" and plan is not None and reduction_levels(plan) is not None:
            from stlc.backends.torch_reverse import ReverseValue

            self._value = ReverseValue(plan, len(self.names), self._value)  # own backward
        if backend == "numba" and plan is not None:
            from stlc.backends.numba_backend import FusedValue, fused_source
            from stlc.backends.numba_signal import FusedSignal, signal_source

            fused = fused_source(plan, len(self.names))
            if fused is not None:  # one compiled loop
                self._value = FusedValue(*fused, len(self.names), self._value)
            whole = signal_source(schedule(self.ir, at_zero=False), len(self.names))
            if whole is not None:  # windows (of windows) over pointwise work: tiles, one loop
                self._signal = FusedSignal(whole, len(self.names), self._signal)

    def __repr__(self) -> str:
        smooth = "" if self.smooth is None else f", smooth={self.smooth}"
        return f"Kernel({self.spec.name!r}, backend={self.backend!r}{smooth})"

    def signal(self, trace: Any) -> Any:
        """Robustness at every step, shape `(..., T)`."""
        return self._signal(trace)

    def __call__(self, trace: Any) -> Any:
        """Robustness at t = 0, shape `(...)`."""
        return self._value(trace)


def compile(spec: Spec, backend: Backend = "numpy", *, smooth: float | None = None) -> Kernel:
    """Compile `spec` to a robustness kernel for `backend` ("numpy", "torch" or "numba").

    "numba" computes numpy's values with compiled loops (needs numba; compiles on first use).
    `smooth=tau` replaces every min/max by a log-sum-exp soft version with temperature `tau`,
    an approximation for gradient-based optimisation (docs/semantics.md).
    """
    return Kernel(spec, backend, smooth=smooth)
