"""Compiled robustness kernels: `stlc.compile(spec, backend="numpy" | "torch", smooth=None)`.

What goes in: a checked `Spec`, a backend name, and optionally a soft min/max temperature.
What comes out: a `Kernel`. `kernel(trace)` is the robustness at t = 0, shape `(...)`;
`kernel.signal(trace)` the robustness at every step, shape `(..., T)`; with `time=ts` (sample
times in seconds) both evaluate the trace in dense time (`stlc.dense`). A trace is an array
`(..., T, S)` with its columns in `spec.schema` order, or a mapping `name -> (..., T)` (names
the spec does not read are ignored). float32 and float64 are kept; other dtypes become float64
(numpy) or torch's default dtype. torch kernels run on the input's device and are
differentiable. Semantics: docs/semantics.md.

The spec is lowered once (`stlc.lower`) to the IR, scheduled once into two straight-line plans
(`stlc.plan.schedule`: the value at t = 0 and the whole signal), rendered one line per
instruction (`stlc.codegen.kernel_functions`), and that code is compiled here against the
backend's op table (`stlc.backends.make_ops`): the very text `stlc compile` writes out, minus
the copied op table. The backend's fast paths, if any (`stlc.backends.fast_paths`), then
replace either function for the plans they take.

    >>> import numpy as np, stlc
    >>> from stlc.ast import Compare, Name, Num, Temporal
    >>> from stlc.operators import ALWAYS
    >>> from stlc.program import Spec
    >>> from stlc.schema import Schema
    >>> spec = Spec("low", Temporal(ALWAYS, None, Compare("<", Name("x"), Num(1.0))),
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
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, TypeAlias

from stlc import ast, backends, dense
from stlc.backends import make_ops, window
from stlc.codegen import kernel_functions
from stlc.lower import lower_spec
from stlc.params import BatchedKernel, bind, missing_params
from stlc.plan import reads, schedule
from stlc.program import Spec

if TYPE_CHECKING:
    from stlc.explain import Explanation

__all__ = ["BACKENDS", "Backend", "Kernel", "compile", "make_ops"]

Backend: TypeAlias = backends.BackendName
# Every backend is one entry of the registry (`stlc.backends.TABLE`); the modules `stlc compile`
# writes use those marked standalone (numpy, torch: `stlc.codegen.BACKENDS`).
BACKENDS: tuple[str, ...] = backends.NAMES


class Kernel:
    """A spec's robustness, compiled for one backend. See the module docstring.

    Examples:
        >>> import numpy as np, stlc
        >>> program = stlc.check(stlc.parse("signal x: float\\nspec s = eventually (x > 0.5)"))
        >>> kernel = stlc.compile(program.spec("s"))
        >>> kernel.names, kernel.backend
        (('x',), 'numpy')
        >>> kernel(np.array([[[0.1], [0.7], [0.2]]]))
        array([0.2])
    """

    def __init__(self, spec: Spec, backend: Backend = "numpy", *,
                 smooth: float | None = None) -> None:
        if spec.params:  # a parametric spec needs values: `compile(spec, params=...)`
            raise missing_params(spec)
        self.spec = spec
        self.backend = backend
        self.smooth = smooth
        self.ops = make_ops(backend, smooth)
        if _in_seconds(spec.formula):
            # Checked for dense time (`dense=True`): the discrete kernels cannot place its
            # bounds, so only the dense calls (`time=`) evaluate it.
            self._value = self._signal = _needs_time
            return
        self.ir = lower_spec(spec)
        self.names = spec.schema.names
        self.reads = reads(self.ir)
        # Each plan is scheduled once: the code below runs them, the fast paths compile them.
        self.value_plan = schedule(self.ir, at_zero=True, exact=smooth is None)
        self.signal_plan = schedule(self.ir, at_zero=False)
        # The kernel runs the same straight-line code `stlc compile` writes out, over the
        # in-process op table and window primitives.
        self.source = kernel_functions(self.value_plan, self.signal_plan)
        namespace: dict[str, Any] = {"OPS": self.ops, "SIGNALS": self.names,
                                     "READS": self.reads, "math": math, "Any": Any,
                                     **window.PRIMITIVES}
        exec(builtins.compile(self.source, f"<stlc kernel {spec.name}>", "exec"), namespace)
        self._value, self._signal = namespace["robustness"], namespace["robustness_signal"]
        # A backend's fast paths (torch: a hand-written backward for box/reach-shaped t = 0
        # plans; numba: compiled loops for those and for whole signals of windows over
        # pointwise work) take the plans they know and keep the code above for the rest.
        # They compute the exact semantics only.
        hook = backends.fast_paths(backend) if smooth is None else None
        if hook is not None:
            self._value, self._signal = hook(self.value_plan, self.signal_plan,
                                             len(self.names), self._value, self._signal)

    def __repr__(self) -> str:
        smooth = "" if self.smooth is None else f", smooth={self.smooth}"
        return f"Kernel({self.spec.name!r}, backend={self.backend!r}{smooth})"

    def signal(self, trace: Any, time: Any = None, interpolation: str | None = None) -> Any:
        """Robustness at every step, shape `(..., T)`.

        With `time` (`(T,)` shared by the batch, or `(..., T)`: the sample times in seconds,
        strictly increasing), the trace is timestamped and evaluated in dense time with
        `interpolation` "constant" or "linear" (None: the schema's, else "constant"; a signal
        with its own in the schema keeps it; `stlc.dense.signal`): rho at every sample
        time, float64. A torch kernel returns a float64 tensor on the input's device
        (`stlc.dense.signal_torch`) with numpy's values; with "constant" it is
        differentiable with respect to the signal values (a subgradient at ties, as the
        discrete kernels), with "linear" not yet."""
        if time is None:
            _discrete_only(interpolation)
            return self._signal(trace)
        return self._dense(trace, time, interpolation, first=False)

    def monitor(self, *, batch: int | None = None, first_only: bool = False,
                interpolation: str | None = None, tolerance: float | None = None) -> Any:
        """A streaming monitor of this kernel's spec (`stlc.monitor.Monitor`, numpy): pushed
        samples in, the values of `self.signal` out as soon as they are final (with
        `first_only`, only `self(trace)`'s); with `interpolation`, timestamped samples
        (`push(samples, time=ts)`) and the values of `self.signal(trace, time=...)`."""
        from stlc.monitor import Monitor

        return Monitor(self.spec, batch=batch, first_only=first_only,
                       interpolation=interpolation, tolerance=tolerance)

    def __call__(self, trace: Any, time: Any = None, interpolation: str | None = None) -> Any:
        """Robustness at t = 0, shape `(...)`; with `time`, at the first sample time in dense
        time (see `signal`)."""
        if time is None:
            _discrete_only(interpolation)
            return self._value(trace)
        return self._dense(trace, time, interpolation, first=True)

    def _dense(self, trace: Any, time: Any, interpolation: str | None, *, first: bool) -> Any:
        """`stlc.dense` on numpy arrays, `stlc.dense.signal_torch` for a torch kernel."""
        if self.smooth is not None:
            raise ValueError("a `smooth` kernel has no dense-time evaluation: dense time "
                             "computes the exact robustness, compile without `smooth`")
        if self.backend == "torch":
            out = dense.signal_torch(self.spec, trace, time, interpolation)
        else:
            out = dense.signal(self.spec, trace, time, interpolation)
        return out[..., 0] if first else out

    def explain(self, trace: Any, at: int = 0) -> Explanation:
        """Why the robustness of one trace (`(T, S)` or `name -> (T,)`) at step `at` is what
        it is: a `stlc.explain.Explanation`, the chain of operators down to the predicate and
        the step that set the value (computed with numpy, whatever this kernel's backend)."""
        from stlc.explain import explain

        return explain(self.spec, trace, at,
                       compile_signal=lambda spec: Kernel(spec, "numpy").signal)


def _in_seconds(node: ast.Node) -> bool:
    """Whether a resolved formula has an interval in seconds (a spec checked for dense time)."""
    if isinstance(node, ast.Temporal | ast.BinaryTemporal) and node.interval is not None \
            and node.interval.seconds:
        return True
    return any(_in_seconds(child) for child in ast.children(node))


def _needs_time(trace: Any) -> Any:
    raise ValueError("this spec was checked for dense time (its bounds are in seconds): "
                     "give the sample times, `kernel(trace, time=ts)`")


def _discrete_only(interpolation: str | None) -> None:
    if interpolation not in (None, "constant"):
        raise ValueError(f"interpolation {interpolation!r} needs `time=`: without sample "
                         "times the trace is in steps (discrete time)")


def compile(spec: Spec, backend: Backend = "numpy", *, smooth: float | None = None,
            params: Mapping[str, Any] | None = None) -> Kernel:
    """Compile `spec` to a robustness kernel for `backend` ("numpy", "torch" or "numba").

    "numba" computes numpy's values with compiled loops (needs numba; compiles on first use).
    `smooth=tau` replaces every min/max by a log-sum-exp soft version with temperature `tau`,
    an approximation for gradient-based optimisation (docs/semantics.md).

    `params` gives a parametric spec (`param p in [LO, HI]`) its values: a number each, the
    spec's own kernel; or 1-D arrays of P values, a `stlc.params.BatchedKernel` whose
    `kernel(trace)` is `(P, ...)` (`stlc.params`). Without it a parametric spec is a
    `stlc.params.ParamError` naming its parameters.

    Examples:
        >>> import numpy as np, stlc
        >>> program = stlc.check(stlc.parse("signal x: float\\nspec s = always (x < 1)"))
        >>> stlc.compile(program.spec("s"))(np.array([[[0.25], [0.5]]]))
        array([0.5])
        >>> import torch
        >>> trace = torch.tensor([[[0.25], [0.5]]], requires_grad=True)
        >>> rho = stlc.compile(program.spec("s"), "torch")(trace)
        >>> rho.sum().backward(); trace.grad.squeeze()
        tensor([ 0., -1.])
    """
    if params is None:
        return Kernel(spec, backend, smooth=smooth)
    if all(isinstance(v, int | float) for v in params.values()):
        return Kernel(bind(spec, params), backend, smooth=smooth)
    return BatchedKernel(spec, params,  # type: ignore[return-value]
                         lambda plain: Kernel(plain, backend, smooth=smooth))
