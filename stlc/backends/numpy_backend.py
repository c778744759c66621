"""The numpy op table: what each IR op kind means on `numpy.ndarray`s.

What goes in: arrays of shape `(..., T)` (float32 or float64; the dtype is kept), or Python
floats for constant operands of pointwise ops.
What comes out: arrays of the same shape and dtype. The window algorithms themselves live in
`stlc.backends.window` and are shared with torch; this table is all that differs.

With `smooth=tau`, `min`/`max` and their cumulative forms become log-sum-exp soft versions
(`tau * logaddexp(a / tau, b / tau)`), an approximation documented in docs/semantics.md.
NaN propagates through every op (`np.minimum`/`np.maximum`, not `fmin`/`fmax`).

This is the numpy column of the IR's op table (`stlc.ir.ROWS`): a method per pointwise kind,
named after it, and the primitives the window code calls; which ones, per kind, is the array
column `stlc.backends.window.CODE_FOR_OP` (`tests/test_op_table.py` checks NumpyOps has each).
"""

# codegen: begin ops

from typing import Any

import numpy as np


class NumpyOps:
    """Op table over numpy arrays; `smooth` is the soft min/max temperature, or None."""

    name = "numpy"

    def __init__(self, smooth: float | None = None) -> None:
        self.smooth = smooth

    def asarray(self, x: Any, what: str = "a trace") -> Any:
        a = np.asarray(x)
        if a.dtype in (np.float32, np.float64):
            return a
        if a.dtype.kind not in "biufO":  # complex, text, dates: no silent conversion
            raise ValueError(f"{what} needs real numbers, not dtype {a.dtype}")
        return a.astype(np.float64)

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

    def _scan(self, x: Any, ufunc: Any) -> Any:
        # ufunc.accumulate runs one dependent scalar loop per row (~10 ns a step, ~150 ns a
        # row); a loop over the columns does one elementwise op over all rows per step (~1 us
        # a call, ~1 ns a row). Van Herk blocks are many short rows: the loop wins there.
        n = x.shape[-1]
        rows = x.size // max(n, 1)
        if rows * (150 + 10 * n) < n * (1000 + rows):
            return ufunc.accumulate(x, axis=-1)
        out = np.array(x, copy=True)
        for j in range(1, n):
            ufunc(out[..., j - 1], x[..., j], out=out[..., j])
        return out

    def _reduce(self, x: Any, ufunc: Any) -> Any:
        # The same trade-off as `_scan`, for a reduction over the last axis.
        n = x.shape[-1]
        rows = x.size // max(n, 1)
        if rows * (150 + n) < n * (1000 + rows):
            return ufunc.reduce(x, axis=-1)
        out = x[..., 0]
        for j in range(1, n):
            out = ufunc(out, x[..., j])
        return out

    # In-place primitives for `stlc.backends.window.until`'s buffered doubling.
    def writable(self, x: Any, y: Any) -> bool:
        return bool(x.shape == y.shape and x.dtype == y.dtype)

    def empty(self, ref: Any, n: int) -> Any:
        return np.empty((*ref.shape[:-1], n), dtype=ref.dtype)


    def min_into(self, x: Any, y: Any, out: Any) -> Any:
        return np.minimum(x, y, out=out)

    def max_into(self, x: Any, y: Any, out: Any) -> Any:
        return np.maximum(x, y, out=out)

    def sliding(self, x: Any, length: int, kind: str) -> Any:
        """Exact min/max of x over [t, min(t + length - 1, T - 1)], 2 <= length < T.

        The doubling of `stlc.backends.window.sliding` without its padding copy and with no
        fresh array per level: levels shrink instead of being padded (level k is valid for
        the T - 2^k + 1 whole runs), ping-pong between two buffers through `out=`, and the
        last length - 1 steps, whose windows are clipped, are a suffix scan of the trace's
        tail. Same values as the padded version, fewer passes over memory.
        """
        ufunc = np.minimum if kind == "min" else np.maximum
        steps = x.shape[-1]
        whole = steps - length + 1
        out = np.empty(x.shape, dtype=x.dtype)
        buffers = (np.empty(x.shape, dtype=x.dtype), out)
        # The last level lands in `out` when it is the answer (length a power of two), else
        # in the other buffer, so no step reads and writes the same memory.
        levels = length.bit_length() - 1
        turn = ((1 if length & (length - 1) == 0 else 0) - (levels - 1)) % 2
        level, span = x, 1
        while 2 * span <= length:
            n = level.shape[-1] - span
            level = ufunc(level[..., :n], level[..., span: span + n],
                          out=buffers[turn][..., :n])
            turn, span = 1 - turn, 2 * span
        if span != length:
            ufunc(level[..., :whole], level[..., length - span: length - span + whole],
                  out=out[..., :whole])
        out[..., whole:] = self._scan(x[..., whole:][..., ::-1], ufunc)[..., ::-1]
        return out

    def cummin(self, x: Any) -> Any:
        if self.smooth is None:
            return self._scan(x, np.minimum)
        t = self.smooth
        return -t * self._scan(x / -t, np.logaddexp)

    def cummax(self, x: Any) -> Any:
        if self.smooth is None:
            return self._scan(x, np.maximum)
        t = self.smooth
        return t * self._scan(x / t, np.logaddexp)

    def amin(self, x: Any) -> Any:
        if self.smooth is None:
            return self._reduce(x, np.minimum)
        t = self.smooth
        return -t * np.logaddexp.reduce(x / -t, axis=-1)

    def amax(self, x: Any) -> Any:
        if self.smooth is None:
            return self._reduce(x, np.maximum)
        t = self.smooth
        return t * np.logaddexp.reduce(x / t, axis=-1)

    def unbind(self, x: Any) -> list[Any]:
        """The columns of `x (..., S)`, each `(...)`."""
        return [x[..., i] for i in range(x.shape[-1])]

    def flip(self, x: Any) -> Any:
        return x[..., ::-1]

    def cat(self, xs: list[Any]) -> Any:
        return np.concatenate(xs, axis=-1)

    def stack(self, xs: list[Any]) -> Any:
        return np.stack(xs, axis=-1)

# codegen: end ops
