"""The torch op table: what each IR op kind means on `torch.Tensor`s.

What goes in: tensors of shape `(..., T)` on any device (float32 or float64; dtype and device
are kept), or Python floats for constant operands of pointwise ops.
What comes out: tensors of the same shape, dtype and device, differentiable with autograd.
No op reads a value back to the host, so a kernel runs without device synchronisation.

min/max use `torch.minimum`/`torch.maximum` (NaN propagates; at a tie the gradient is split
evenly between the arguments, a valid subgradient), `torch.cummin`/`cummax` (the gradient goes
to the position holding the extremum). With `smooth=tau` they become log-sum-exp soft versions.

This is the torch column of the IR's op table (`stlc.ir.ROWS`): a method per pointwise kind,
named after it, and the primitives the window code calls; which ones, per kind, is the array
column `stlc.backends.window.CODE_FOR_OP` (`tests/test_op_table.py` checks TorchOps has each).
"""

# codegen: begin ops

import math
from typing import Any

import torch


class TorchOps:
    """Op table over torch tensors; `smooth` is the soft min/max temperature, or None."""

    name = "torch"

    def __init__(self, smooth: float | None = None) -> None:
        self.smooth = smooth

    def asarray(self, x: Any, what: str = "a trace") -> Any:
        try:
            t = torch.as_tensor(x)
        except (TypeError, ValueError) as exc:  # text, dates, objects: torch's own words
            raise ValueError(f"{what} needs real numbers: {exc}") from None
        if t.is_complex():  # no silent conversion
            raise ValueError(f"{what} needs real numbers, not dtype "
                             f"{str(t.dtype).removeprefix('torch.')}")
        return t if t.is_floating_point() else t.to(torch.get_default_dtype())

    def full(self, ref: Any, value: float, n: int | None = None) -> Any:
        shape = ref.shape if n is None else (*ref.shape[:-1], n)
        return torch.full(shape, value, dtype=ref.dtype, device=ref.device)

    def _pair(self, x: Any, y: Any) -> tuple[Any, Any]:
        # torch.minimum and friends take tensors only; a constant becomes a filled tensor on
        # the other operand's device (a fill kernel, not a host-to-device copy).
        if isinstance(x, float):
            x = torch.full_like(y, x)
        if isinstance(y, float):
            y = torch.full_like(x, y)
        return x, y

    def neg(self, x: Any) -> Any:
        return -x

    def abs(self, x: Any) -> Any:
        return torch.abs(x)

    def add(self, x: Any, y: Any) -> Any:
        return x + y

    def sub(self, x: Any, y: Any) -> Any:
        return x - y

    def mul(self, x: Any, y: Any) -> Any:
        return x * y

    def div(self, x: Any, y: Any) -> Any:
        return x / y

    def truth(self, x: Any) -> Any:
        inf = torch.full_like(x, math.inf)
        out = torch.where(x != 0, inf, -inf)
        return torch.where(torch.isnan(x), x, out)

    def min(self, x: Any, y: Any) -> Any:
        x, y = self._pair(x, y)
        if self.smooth is None:
            return torch.minimum(x, y)
        return -self._soft_pair(-x, -y)

    def max(self, x: Any, y: Any) -> Any:
        x, y = self._pair(x, y)
        if self.smooth is None:
            return torch.maximum(x, y)
        return self._soft_pair(x, y)

    # In-place primitives for `stlc.backends.window.until`'s buffered doubling: not under
    # autograd (its graph cannot hold `out=` writes; the array-a-level version runs there).
    def writable(self, x: Any, y: Any) -> bool:
        if torch.is_grad_enabled() and (x.requires_grad or y.requires_grad):
            return False
        return bool(x.shape == y.shape and x.dtype == y.dtype and x.device == y.device)

    def empty(self, ref: Any, n: int) -> Any:
        return torch.empty((*ref.shape[:-1], n), dtype=ref.dtype, device=ref.device)


    def min_into(self, x: Any, y: Any, out: Any) -> Any:
        return torch.minimum(x, y, out=out)

    def max_into(self, x: Any, y: Any, out: Any) -> Any:
        return torch.maximum(x, y, out=out)

    def sliding(self, x: Any, length: int, kind: str) -> Any:
        """Exact min/max of x over [t, min(t + length - 1, T - 1)], 2 <= length < T, or None.

        Without autograd, the same unpadded two-buffer doubling as the numpy op table's
        (no padding copy, no tensor per level); None under autograd, whose graph cannot hold
        `out=` writes, so the caller takes the padded version.
        """
        if x.requires_grad and torch.is_grad_enabled():
            return None
        combine = torch.minimum if kind == "min" else torch.maximum
        steps = x.shape[-1]
        whole = steps - length + 1
        out = torch.empty_like(x, memory_format=torch.contiguous_format)
        buffers = (torch.empty_like(out), out)
        levels = length.bit_length() - 1
        turn = ((1 if length & (length - 1) == 0 else 0) - (levels - 1)) % 2
        level, span = x, 1
        while 2 * span <= length:
            n = level.shape[-1] - span
            dest = buffers[turn][..., :n]
            combine(level[..., :n], level[..., span: span + n], out=dest)
            level, turn, span = dest, 1 - turn, 2 * span
        if span != length:
            combine(level[..., :whole], level[..., length - span: length - span + whole],
                    out=out[..., :whole])
        tail = torch.flip(x[..., whole:], dims=(-1,))
        scan = torch.cummin(tail, dim=-1) if kind == "min" else torch.cummax(tail, dim=-1)
        out[..., whole:] = torch.flip(scan.values, dims=(-1,))
        return out

    def cummin(self, x: Any) -> Any:
        if self.smooth is None:
            return torch.cummin(x, dim=-1).values
        return -self._soft_scan(-x)

    def cummax(self, x: Any) -> Any:
        if self.smooth is None:
            return torch.cummax(x, dim=-1).values
        return self._soft_scan(x)

    # `torch.min(dim)` rather than `amin`: its backward scatters the gradient to the one
    # arg-min (a valid subgradient), where amin's builds equality masks and counts ties.

    def amin(self, x: Any) -> Any:
        if self.smooth is None:
            return torch.min(x, dim=-1).values
        return -self._soft_scan(-x)[..., -1]

    def amax(self, x: Any) -> Any:
        if self.smooth is None:
            return torch.max(x, dim=-1).values
        return self._soft_scan(x)[..., -1]

    # Soft max, tau * log(sum exp(x / tau)), is fine on finite values, but at +-inf its
    # backward forms exp(inf - inf) = NaN, which poisons the gradient of every other input
    # even where the output is masked. So infinities (and NaN) are decided by masks, and the
    # log-sum-exp only ever sees finite stand-ins: the values are those of the definition and
    # the gradient is finite wherever the output is.

    def _soft_pair(self, x: Any, y: Any) -> Any:
        t = self.smooth
        assert t is not None
        hard = torch.maximum(x, y)
        finite = torch.isfinite(hard)
        xs = torch.where(finite, x, 0.0)
        ys = torch.where(finite, y, 0.0)
        soft = t * torch.logaddexp(xs / t, ys / t)
        return torch.where(finite, soft, hard)

    def _soft_scan(self, x: Any) -> Any:
        """Soft cumulative max along the last axis."""
        t = self.smooth
        assert t is not None
        low = -torch.finfo(x.dtype).max * min(1.0, t) / 8
        seen_nan = torch.cummax(torch.isnan(x).to(x.dtype), dim=-1).values > 0
        seen_top = torch.cummax((x == math.inf).to(x.dtype), dim=-1).values > 0
        all_bottom = torch.cummin((x == -math.inf).to(x.dtype), dim=-1).values > 0
        stand_in = torch.where(x == math.inf, torch.zeros_like(x), torch.full_like(x, low))
        xs = torch.where(torch.isfinite(x), x, stand_in)
        soft = t * torch.logcumsumexp(xs / t, dim=-1)
        soft = torch.where(all_bottom, -math.inf, soft)
        soft = torch.where(seen_top, math.inf, soft)
        return torch.where(seen_nan, math.nan, soft)

    def unbind(self, x: Any) -> list[Any]:
        """The columns of `x (..., S)`, each `(...)`."""
        # Unbinding the leading axis of a moved view makes the backward stack contiguous
        # blocks (a memcpy each) instead of interleaving S columns element by element.
        return list(torch.unbind(torch.movedim(x, -1, 0), dim=0))

    def flip(self, x: Any) -> Any:
        return torch.flip(x, dims=(-1,))

    def cat(self, xs: list[Any]) -> Any:
        return torch.cat(xs, dim=-1)

    def stack(self, xs: list[Any]) -> Any:
        return torch.stack(xs, dim=-1)

# codegen: end ops
