"""`stlc.backends.window.until`'s buffered, chunked doubling (numpy, and torch without
autograd) gives the array-a-level version's values bit for bit: across chunk boundaries, at
the trace's end, with NaN and ±inf, float32 and float64, any batch shape; under autograd torch
keeps the array-a-level version, so gradients still flow."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest
import torch

from stlc.backends import window
from stlc.backends.numpy_backend import NumpyOps
from stlc.backends.torch_backend import TorchOps


class ArrayALevel(NumpyOps):
    """The op table without the in-place primitives: `until` takes its array-a-level path."""

    def writable(self, x: Any, y: Any) -> bool:
        return False


def operands(rng: np.random.Generator, shape: tuple[int, ...], dtype: Any) -> tuple[Any, Any]:
    f = rng.standard_normal(shape).astype(dtype)
    g = rng.standard_normal(shape).astype(dtype)
    u = rng.random(shape)
    f[u < 0.05] = np.nan
    f[(u > 0.05) & (u < 0.1)] = np.inf
    g[u > 0.95] = -np.inf
    g[(u > 0.9) & (u < 0.92)] = np.nan
    return f, g


@pytest.mark.parametrize("chunk_elements", [64, 1 << 16])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_buffered_until_equals_the_array_a_level_version(
        monkeypatch: pytest.MonkeyPatch, chunk_elements: int, dtype: Any) -> None:
    monkeypatch.setattr(window, "CHUNK_ELEMENTS", chunk_elements)
    rng = np.random.default_rng(3)
    cases = itertools.product((1, 2, 5, 64, 3000), (1, 2, 3, 20, 63, 2999, float("inf")),
                              ((), (3,), (2, 2)))
    for steps, w, batch in cases:
        f, g = operands(rng, (*batch, steps), dtype)
        want = window.until(ArrayALevel(), f, g, w)
        for got in (window.until(NumpyOps(), f, g, w),
                    window.until(TorchOps(), torch.from_numpy(f), torch.from_numpy(g),
                                 w).numpy()):
            assert got.shape == want.shape and got.dtype == want.dtype
            assert np.array_equal(got, want, equal_nan=True), (steps, w, batch)


def test_the_chunks_are_smaller_than_a_long_trace(monkeypatch: pytest.MonkeyPatch) -> None:
    """A long trace really runs in several chunks (so the test above crosses boundaries)."""
    calls: list[tuple[int, int]] = []
    chunk = window._until_chunk

    def spy(ops: Any, f: Any, g: Any, length: int, t0: int, t1: int, *rest: Any) -> None:
        calls.append((t0, t1))
        chunk(ops, f, g, length, t0, t1, *rest)

    monkeypatch.setattr(window, "_until_chunk", spy)
    f, g = operands(np.random.default_rng(0), (1, 200_000), np.float64)
    window.until(NumpyOps(), f, g, 20)
    assert len(calls) > 1 and calls[0][0] == 0 and calls[-1][1] == 200_000
    assert all(a[1] == b[0] for a, b in itertools.pairwise(calls))


def test_torch_under_autograd_keeps_the_differentiable_version() -> None:
    rng = np.random.default_rng(1)
    f = torch.tensor(rng.standard_normal((2, 40)), requires_grad=True)
    g = torch.tensor(rng.standard_normal((2, 40)), requires_grad=True)
    assert not TorchOps().writable(f, g)
    out = window.until(TorchOps(), f, g, 5)
    out.sum().backward()
    assert f.grad is not None and g.grad is not None
    with torch.no_grad():
        assert TorchOps().writable(f, g)
        again = window.until(TorchOps(), f, g, 5)
    assert torch.equal(out.detach(), again)
