"""The backends of the registry (`stlc.backends.TABLE`) as pytest parameters.

The differential tests run over these, so a backend is tested by being registered (the
Gymnasium lesson: one conformance check over every registered env). A backend whose optional
dependency is not installed is skipped, with its pip line as the reason.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from stlc import backends


def _params(table: tuple[backends.BackendInfo, ...]) -> list[Any]:
    return [pytest.param(b.name, id=b.name,
                         marks=pytest.mark.skipif(not b.installed(), reason=b.missing))
            for b in table]


BACKENDS = _params(backends.TABLE)
"""Every registered backend: what `stlc.compile` takes."""
STANDALONE = _params(tuple(b for b in backends.TABLE if b.standalone))
"""The backends `stlc compile` writes modules for."""
STANDALONE_NAMES = [b.name for b in backends.TABLE if b.standalone and b.installed()]
"""The same names, for `st.sampled_from`."""

# Hypothesis examples per backend where each kernel builds native code on first call (numba:
# seconds a spec); tests/test_numba_backend.py holds that backend's larger budgets.
COMPILED_EXAMPLES = {"numba": 8}


def examples(backend: str, default: int) -> int:
    """How many hypothesis examples a property test runs for `backend`."""
    return min(default, COMPILED_EXAMPLES.get(backend, default))


def as_input(kernel: Any, trace: Any) -> Any:
    """`trace` (a numpy array) as the array type the kernel's backend takes (a tensor for
    torch, sharing memory), through its own op table."""
    return kernel.ops.asarray(trace)


def as_numpy(value: Any) -> Any:
    """A kernel's output (an array, a tensor, a scalar) as a numpy array."""
    if hasattr(value, "detach"):
        value = value.detach().cpu()
    return np.asarray(value)
