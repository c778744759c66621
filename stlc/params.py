"""Parametric specs at chosen values: `stlc.compile(spec, params={...})`.

What goes in: a checked `Spec` whose formula uses parameters (`Spec.params`, `param p in
[LO, HI]` in the file) and values for them: a number each, or a 1-D array each (P values,
the same P for every parameter, taken together: the k-th value of each makes one setting).
What comes out: `bind(spec, values)`, the spec with those values written in (a plain spec
when every parameter has one); `as_signals(spec, names)`, the spec with value parameters read
as extra trace columns (so one kernel evaluates many values: a value parameter is a constant
input of the kernel); and `BatchedKernel`, what `stlc.compile` returns for arrays of values:
`kernel(trace)` is `(P, ...)`, the robustness at t = 0 of every trace at every setting, in one
batch per distinct setting of the time parameters (a time parameter changes the kernel's
windows, so each of its distinct values is its own kernel).

A value parameter's value is in base units (radians for an angle); a time parameter's is in
steps (whole, discrete time) or seconds (a spec checked for dense time).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from stlc import ast
from stlc.program import Param, Spec
from stlc.schema import Signal

__all__ = ["BatchedKernel", "ParamError", "as_signals", "bind", "missing_params"]


class ParamError(ValueError):
    """Values that do not fit a parametric spec: a parameter without one, a name the spec does
    not use, a value outside the range or not a whole number of steps.

    Examples:
        >>> import stlc
        >>> program = stlc.check(stlc.parse(
        ...     "signal x: float\\nparam p in [0, 10]\\nspec low = always (x < p)"))
        >>> try:
        ...     stlc.compile(program.spec("low"), params={"p": 12.0})
        ... except stlc.ParamError as error:
        ...     print("refused")
        refused
    """


def missing_params(spec: Spec) -> ParamError:
    """The error for a parametric spec compiled without values, naming the parameters."""
    names = ", ".join(f"`{p.name}`" for p in spec.params)
    example = ", ".join(f'"{p.name}": {_shown(p.lo)}' for p in spec.params)
    return ParamError(f"spec `{spec.name}` has parameters {names}: give a value for each, "
                      f"e.g. `stlc.compile(spec, params={{{example}}})`, or mine them with "
                      "`stlc.mine(spec, traces)`")


def _shown(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else repr(float(value))


def check_names(spec: Spec, values: Mapping[str, Any]) -> dict[str, Param]:
    """The spec's parameters by name; a `ParamError` for a name it does not use."""
    params = {p.name: p for p in spec.params}
    unknown = [name for name in values if name not in params]
    if unknown:
        have = ", ".join(f"`{n}`" for n in params) or "none"
        raise ParamError(f"spec `{spec.name}` has no parameter `{unknown[0]}` (it has {have})")
    return params


def check_value(param: Param, value: float) -> float:
    """`value` as the parameter takes it, or a `ParamError` saying why not."""
    value = float(value)
    if not math.isfinite(value):
        raise ParamError(f"parameter `{param.name}` needs a finite value, not {value!r}")
    if param.kind == "time" and not param.seconds and not value.is_integer():
        raise ParamError(f"time parameter `{param.name}` counts steps: {value!r} is not a "
                         "whole number")
    if not param.lo <= value <= param.hi:
        unit = f" {param.unit}" if param.unit else ""
        raise ParamError(f"parameter `{param.name}` = {value!r} is outside its range "
                         f"[{_shown(param.lo)}, {_shown(param.hi)}]{unit}")
    return value


def bind(spec: Spec, values: Mapping[str, float]) -> Spec:
    """`spec` with each parameter of `values` replaced by its value; the others stay."""
    params = check_names(spec, values)
    chosen = {name: check_value(params[name], v) for name, v in values.items()}
    formula = _substitute(spec.formula, chosen)
    left = tuple(p for p in spec.params if p.name not in chosen)
    return dataclasses.replace(spec, formula=formula, params=left)


def as_signals(spec: Spec, names: Sequence[str]) -> Spec:
    """`spec` with the value parameters `names` read as float signals of their own names,
    appended to the schema's columns (a kernel input each: one column per value)."""
    params = check_names(spec, dict.fromkeys(names))
    for name in names:
        if params[name].kind != "value":
            raise ParamError(f"`{name}` is a time parameter: it sets a window, not a column")
    schema = dataclasses.replace(
        spec.schema, signals=spec.schema.signals + tuple(Signal(n, "float") for n in names))
    left = tuple(p for p in spec.params if p.name not in names)
    return dataclasses.replace(spec, schema=schema, params=left)


def _substitute(node: ast.Node, values: Mapping[str, float]) -> ast.Node:
    match node:
        case ast.Name(id=name) if name in values:
            return ast.Num(values[name], None, node.span)
        case ast.Temporal(interval=i) | ast.BinaryTemporal(interval=i) if i is not None \
                and any(p in values for p in i.params):
            node = dataclasses.replace(node, interval=_bound_interval(i, values))
    kids = ast.children(node)
    if not kids:
        return node
    new = tuple(_substitute(k, values) for k in kids)
    if all(a is b for a, b in zip(kids, new, strict=True)):
        return node
    return _rebuilt(node, new)


def _bound_interval(interval: ast.Interval, values: Mapping[str, float]) -> ast.Interval:
    lo, hi = interval.lo, interval.hi
    lo_param, hi_param = interval.lo_param, interval.hi_param
    if lo_param is not None and lo_param in values:
        lo, lo_param = values[lo_param], None
    if hi_param is not None and hi_param in values:
        hi, hi_param = values[hi_param], None
    if not interval.seconds:
        lo = int(lo)
        hi = hi if math.isinf(hi) else int(hi)
    return ast.Interval(lo, hi, interval.seconds, interval.span, lo_param, hi_param)


def _rebuilt(node: ast.Node, kids: tuple[ast.Node, ...]) -> ast.Node:
    """`node` with its children replaced, in `ast.children`'s order."""
    match node:
        case ast.Neg() | ast.Not() | ast.Temporal():
            return dataclasses.replace(node, operand=kids[0])
        case ast.Call():
            return dataclasses.replace(node, args=kids)
        case ast.BinOp() | ast.Compare() | ast.And() | ast.Or() | ast.Implies() | ast.Iff() \
                | ast.BinaryTemporal():
            return dataclasses.replace(node, left=kids[0], right=kids[1])
    raise AssertionError(f"unhandled node {type(node).__name__}")


# --------------------------------------------------------------------------------------------
# Many values at once
# --------------------------------------------------------------------------------------------


class BatchedKernel:
    """A parametric spec's robustness at P settings of its parameters (see the module
    docstring): `kernel(trace)` is `(P, ...)`, `kernel.signal(trace)` `(P, ..., T)`.
    `compile` makes the kernel of a plain spec (`stlc.compile` passes its backend's)."""

    def __init__(self, spec: Spec, values: Mapping[str, Any],
                 compile: Callable[[Spec], Any]) -> None:
        params = check_names(spec, values)
        missing = [p.name for p in spec.params if p.name not in values]
        if missing:
            raise missing_params(dataclasses.replace(
                spec, params=tuple(p for p in spec.params if p.name in missing)))
        columns = {name: np.atleast_1d(np.asarray(v, dtype=np.float64))
                   for name, v in values.items()}
        sizes = {c.shape for c in columns.values()}
        if len(sizes) != 1 or len(next(iter(sizes))) != 1:
            raise ParamError("give each parameter a number or a 1-D array of values, all of "
                             f"the same length (got shapes {sorted(sizes)})")
        self.spec = spec
        self.size = next(iter(sizes))[0]
        for name, column in columns.items():
            for v in column:
                check_value(params[name], float(v))
        self.values = columns
        self.free = tuple(p.name for p in spec.params if p.kind == "value")
        self.times = tuple(p.name for p in spec.params if p.kind == "time")
        self.groups: list[tuple[np.ndarray, Any]] = []
        keys = np.stack([columns[n] for n in self.times], axis=1) if self.times else \
            np.zeros((self.size, 0))
        for key in np.unique(keys, axis=0):
            where = np.flatnonzero((keys == key).all(axis=1))
            bound = bind(spec, dict(zip(self.times, (float(k) for k in key), strict=True)))
            self.groups.append((where, compile(as_signals(bound, self.free))))

    def __repr__(self) -> str:
        return f"BatchedKernel({self.spec.name!r}, {self.size} settings)"

    def __call__(self, trace: Any) -> Any:
        return self._run(trace, signal=False)

    def signal(self, trace: Any) -> Any:
        return self._run(trace, signal=True)

    def _run(self, trace: Any, *, signal: bool) -> Any:
        columns = _columns(trace, self.spec.schema.names)
        shape = np.broadcast_shapes(*(np.shape(c) for c in columns.values()))
        out: Any = None
        for where, kernel in self.groups:
            full = (len(where), *shape)
            batch = {name: np.broadcast_to(np.asarray(c), full) for name, c in columns.items()}
            for name in self.free:
                value = self.values[name][where].reshape((-1,) + (1,) * len(shape))
                batch[name] = np.broadcast_to(value, full)
            result = np.asarray(kernel.signal(batch) if signal else kernel(batch))
            if out is None:
                out = np.empty((self.size, *result.shape[1:]), dtype=result.dtype)
            out[where] = result
        return out


def _columns(trace: Any, names: tuple[str, ...]) -> dict[str, Any]:
    """A trace as `name -> (..., T)`, from a mapping or an array `(..., T, S)`."""
    if hasattr(trace, "keys"):
        return {name: trace[name] for name in names if name in trace}
    array = np.asarray(trace)
    if array.ndim < 2 or array.shape[-1] != len(names):
        raise ValueError(f"a trace array needs shape (..., T, {len(names)}) with columns "
                         f"{', '.join(names)}, not {array.shape}")
    return {name: array[..., i] for i, name in enumerate(names)}
