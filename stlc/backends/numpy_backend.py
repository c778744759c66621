"""The numpy op table: what each IR op kind means on `numpy.ndarray`s.

What goes in: arrays of shape `(..., T)` (float32 or float64; the dtype is kept), or Python
floats for constant operands of pointwise ops.
What comes out: arrays of the same shape and dtype. The window algorithms themselves live in
`stlc.backends.window` and are shared with torch; this table is all that differs.

With `smooth=tau`, `min`/`max` and their cumulative forms become log-sum-exp soft versions
(`tau * logaddexp(a / tau, b / tau)`), an approximation documented in docs/semantics.md.
NaN propagates through every op (`np.minimum`/`np.maximum`, not `fmin`/`fmax`).
"""

# codegen: begin ops

from typing import Any

import numpy as np


class NumpyOps:
    """Op table over numpy arrays; `smooth` is the soft min/max temperature, or None."""

    name = "numpy"

    def __init__(self, smooth: float | None = None) -> None:
        self.smooth = smooth

    def asarray(self, x: Any) -> Any:
        a = np.asarray(x)
        return a if a.dtype in (np.float32, np.float64) else a.astype(np.float64)

    def full(self, ref: Any, value: float, n: int | None = None) -> Any:
        shape = ref.shape if n is None else (*ref.shape[:-1], n)
        return np.full(shape, value, dtype=ref.dtype)

    def neg(self, x: Any) -> Any:
        return -x

    def abs(self, x: Any) -> Any:
        return np.abs(x)

    def add(self, x: Any, y: Any) -> Any:
        return x + y

    def sub(self, x: Any, y: Any) -> Any:
        return x - y

    def mul(self, x: Any, y: Any) -> Any:
        return x * y

    def div(self, x: Any, y: Any) -> Any:
        with np.errstate(divide="ignore", invalid="ignore"):
            return x / y

    def truth(self, x: Any) -> Any:
        out = np.where(x != 0, np.inf, -np.inf).astype(x.dtype)
        return np.where(np.isnan(x), x, out)

    def min(self, x: Any, y: Any) -> Any:
        if self.smooth is None:
            return np.minimum(x, y)
        t = self.smooth
        return -t * np.logaddexp(np.divide(x, -t), np.divide(y, -t))

    def max(self, x: Any, y: Any) -> Any:
        if self.smooth is None:
            return np.maximum(x, y)
        t = self.smooth
        return t * np.logaddexp(np.divide(x, t), np.divide(y, t))

    def cummin(self, x: Any) -> Any:
        if self.smooth is None:
            return np.minimum.accumulate(x, axis=-1)
        t = self.smooth
        return -t * np.logaddexp.accumulate(x / -t, axis=-1)

    def cummax(self, x: Any) -> Any:
        if self.smooth is None:
            return np.maximum.accumulate(x, axis=-1)
        t = self.smooth
        return t * np.logaddexp.accumulate(x / t, axis=-1)

    def amin(self, x: Any) -> Any:
        if self.smooth is None:
            return np.min(x, axis=-1)
        t = self.smooth
        return -t * np.logaddexp.reduce(x / -t, axis=-1)

    def amax(self, x: Any) -> Any:
        if self.smooth is None:
            return np.max(x, axis=-1)
        t = self.smooth
        return t * np.logaddexp.reduce(x / t, axis=-1)

    def flip(self, x: Any) -> Any:
        return x[..., ::-1]

    def cat(self, xs: list[Any]) -> Any:
        return np.concatenate(xs, axis=-1)

    def stack(self, xs: list[Any]) -> Any:
        return np.stack(xs, axis=-1)

# codegen: end ops
