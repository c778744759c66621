"""A trace in any form a kernel takes, laid out as the numba backend's compiled loops read it.

What goes in: a trace (an array `(..., T, S)` in schema order, C-ordered, Fortran-ordered or
any strided view, with or without batch axes; or a mapping name -> `(..., T)`), the op
table's `asarray` (which converts other dtypes exactly as the generic kernel does) and the
columns a plan reads (`stlc.plan.plan_reads`).
What comes out: a `LoopInput`, in one of two layouts the loops are compiled for:

* `array`: the whole trace as one C-contiguous `(B, T, S)` array, read in place (a C-ordered
  array, with any batch shape: a reshape, never a copy). The loop reads a step's columns at
  a literal stride, its fastest form.
* `columns`: the columns the plan reads, one `(B, T)` array each, in `plan_reads` order, for
  the plan remapped onto them (`stlc.plan.remap_columns`): a mapping's signals as they are,
  the columns of a Fortran-ordered or strided array as views. No column is stacked or
  copied; only an array whose batch axes cannot be merged without one (a view strided
  across them) is reshaped into a copy, by numpy.

or None where the input is the generic kernel's to handle: a shape, name or dtype it
diagnoses (its errors are the ones users see), signals of different dtypes (the generic
kernel's values depend on numpy's promotion op by op), a non-native byte order (numba does
not type it), a plan that reads no column.

Why: the loops used to take only C-contiguous float arrays; a mapping (the form the README
shows) ran the numpy plan, 5-9x slower on numba at T = 1e5-1e6, and a strided view was
copied whole, unread columns included (issue 17).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

FLOATS = (np.float32, np.float64)
NATIVE = frozenset(np.dtype(t) for t in FLOATS)
"""The dtypes the loops take: float32 and float64 in the machine's byte order."""


class LoopInput(NamedTuple):
    """A trace as the loops read it; exactly one of `array` and `columns` is set. (A named
    tuple: made on every call, 0.2 us against a frozen dataclass's 1 us.)"""

    lead: tuple[int, ...]
    """The batch shape: the output is `(*lead, T)` (signal) or `lead` (value at t = 0)."""
    steps: int
    dtype: Any
    """`np.float32` or `np.float64`: the loops compute in it."""
    array: np.ndarray | None
    """`(B, T, S)`, C-contiguous, every column in schema order."""
    columns: tuple[np.ndarray, ...]
    """`(B, T)` each, any strides: the columns the plan reads, in `plan_reads` order."""

    @property
    def rows(self) -> int:
        return int(self.array.shape[0] if self.array is not None else self.columns[0].shape[0])


def loop_input(trace: Any, asarray: Callable[..., np.ndarray], n_signals: int,
               reads: tuple[tuple[int, str], ...]) -> LoopInput | None:
    """`trace` in a layout the loops take, or None for the generic kernel (module docstring)."""
    if hasattr(trace, "keys"):  # the test `stlc.backends.window.trace_columns` makes
        if not reads or any(name not in trace for _, name in reads):
            return None
        arrays = []
        for _, name in reads:
            a = trace[name]
            if type(a) is not np.ndarray or a.dtype not in NATIVE:  # what asarray keeps as is
                a = asarray(a, f"signal `{name}`")
            arrays.append(a)
        shape, kind = arrays[0].shape, arrays[0].dtype
        if (len(shape) < 1 or shape[-1] < 1 or kind not in NATIVE
                or any(a.shape != shape or a.dtype != kind for a in arrays)):
            return None
        steps = shape[-1]
        columns = tuple(arrays) if len(shape) == 2 else tuple(
            a.reshape(-1, steps) for a in arrays)
        return LoopInput(shape[:-1], steps, kind.type, None, columns)
    array = asarray(trace)
    if (array.ndim < 2 or array.shape[-1] != n_signals or array.shape[-2] < 1
            or array.dtype.type not in FLOATS or not array.dtype.isnative):
        return None
    steps = array.shape[-2]
    flat = array.reshape(-1, steps, n_signals)
    lead, dtype = array.shape[:-2], array.dtype.type
    if flat.flags.c_contiguous:
        return LoopInput(lead, steps, dtype, flat, ())
    if not reads:
        return None
    return LoopInput(lead, steps, dtype, None, tuple(flat[..., c] for c, _ in reads))


def constant_tables(consts: list[float] | tuple[float, ...]) -> dict[Any, np.ndarray]:
    """inf, -inf, NaN, then `consts`, as a float32 and a float64 array (what the compiled
    loops read their constants from). A constant beyond float32's range is +-inf in the
    float32 table, as float32 arithmetic makes it, without a RuntimeWarning."""
    with np.errstate(over="ignore"):
        return {dt: np.array([math.inf, -math.inf, math.nan, *consts], dtype=dt)
                for dt in FLOATS}


__all__ = ["FLOATS", "NATIVE", "LoopInput", "constant_tables", "loop_input"]
