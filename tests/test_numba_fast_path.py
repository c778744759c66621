"""The numba t = 0 loop's fast lanes and its call path give numpy's values.

The fused loop runs blocks of `LANES` traces with plain-compare min/max and redoes a block
with numpy's NaN-propagating min/max when one of its operands is NaN
(`stlc.backends.numba_backend.fused_source`); `FusedValue.__call__` takes a C-ordered float
array through the compiled entry point and every other form through the checked path. Here:
a NaN (in the trace, or made by `inf - inf`) in each lane of a block and in the remainder,
infinities, and the call path's forms (read-only, unaligned, non-native byte order, float32,
a fresh output on every call).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import stlc
from stlc.backends import numba_backend

pytest.importorskip("numba")

SPECS = {  # the workloads' shapes: box (W1), reach (W4), a bounded prefix, last and first
    "box": "always (abs(x) < 0.5 and abs(y) < 2)",
    "reach": "eventually always (x > 0.25 and x < 1.5)",
    "prefix": "always[0,3] (x - y < 1) or eventually[0,2] (max(x, y) > 0.5)",
    "difference": "always (x - y > -1)",  # inf - inf: a NaN the trace does not hold
}


def kernels(name: str) -> tuple[stlc.Kernel, stlc.Kernel]:
    source = "signal x: float\nsignal y: float\nsignal z: float\nspec s = " + SPECS[name] + "\n"
    spec = stlc.check(stlc.parse(source, "<fast path>")).spec("s")
    return stlc.compile(spec), stlc.compile(spec, "numba")


def same(got: np.ndarray, want: np.ndarray) -> None:
    np.testing.assert_array_equal(np.asarray(got), np.asarray(want))  # NaN == NaN here


@pytest.fixture(scope="module", params=sorted(SPECS))
def pair(request: pytest.FixtureRequest) -> tuple[stlc.Kernel, stlc.Kernel]:
    k_np, k_nb = kernels(request.param)
    assert isinstance(k_nb._value, numba_backend.FusedValue)
    return k_np, k_nb


def batch(rows: int = 11, steps: int = 7, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    trace = rng.standard_normal((rows, steps, 3))
    trace[rng.random((rows, steps, 3)) < 0.1] = 0.5  # ties with the specs' constants
    return trace


@pytest.mark.parametrize("row", [0, 1, 2, 3, 5, 9, 10])  # lanes of both blocks, remainder
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_a_special_value_in_any_lane(pair: tuple[stlc.Kernel, stlc.Kernel], row: int,
                                     value: float) -> None:
    k_np, k_nb = pair
    for step, column in ((0, 0), (6, 1), (3, 0)):
        trace = batch()
        trace[row, step, column] = value
        if value != value and column == 0:
            trace[row, step, 1] = value  # both operands of a min
        same(k_nb(trace), k_np(trace))
        same(k_nb(trace.astype(np.float32)), k_np(trace.astype(np.float32)))


def test_inf_minus_inf_is_flagged() -> None:
    """`x - y` with x = y = inf is a NaN no trace value is: the fast lanes flag the
    difference, not only the columns they read."""
    k_np, k_nb = kernels("difference")
    trace = batch(8, 5)
    trace[2, 3, :2] = math.inf
    want = k_np(trace)
    assert math.isnan(want[2]) and not np.isnan(np.delete(want, 2)).any()
    same(k_nb(trace), want)


def test_the_call_path_takes_every_array_form(pair: tuple[stlc.Kernel, stlc.Kernel]) -> None:
    k_np, k_nb = pair
    trace = batch(9, 6, seed=1)
    want = k_np(trace)
    first, second = k_nb(trace), k_nb(trace)
    same(first, want)
    assert first is not second and not np.shares_memory(first, second)  # a fresh output
    frozen = trace.copy()
    frozen.flags.writeable = False
    same(k_nb(frozen), want)
    raw = np.empty(trace.nbytes + 1, dtype=np.uint8)[1:]  # an unaligned float64 array
    unaligned = raw.view(np.float64).reshape(trace.shape)
    unaligned[...] = trace
    assert not unaligned.flags.aligned
    same(k_nb(unaligned), want)
    swapped = trace.astype(trace.dtype.newbyteorder(">"))
    same(k_nb(swapped), k_np(swapped))  # numba does not type it: the numpy kernel
    same(k_nb.signal(swapped), k_np.signal(swapped))
    same(k_nb(trace.astype(np.float32)), k_np(trace.astype(np.float32)))
    same(k_nb(trace[None]), want[None])  # a batch shape: reshaped, not the entry point
    same(k_nb(trace[3]), want[3])  # one trace: a scalar
    same(k_nb(np.ascontiguousarray(trace[:, :, ::-1][:, :, ::-1])), want)
    same(k_nb(trace[:, ::2]), k_np(trace[:, ::2]))  # strided: the columns path
    same(k_nb(np.empty((0, 6, 3))), k_np(np.empty((0, 6, 3))))


def test_the_generated_loop_has_both_blocks() -> None:
    """The fast lanes (plain compares, NaN flags) and the exact block (numpy's min/max)."""
    _, k_nb = kernels("box")
    source = k_nb._value.source
    assert "_fmn(" in source and "_mn(" in source and "bad_0" in source
    exact = source.split("while b < end:")[1]
    assert "_fmn(" not in exact and "bad_" not in exact


def test_the_split_of_the_numba_time_runs(capsys: pytest.CaptureFixture[str]) -> None:
    """`bench_kernels.py --split` (docs/benchmarks.md cites it), at tiny sizes."""
    from benchmarks import bench_kernels

    assert bench_kernels.main(["--split", "--quick"]) == 0
    table = capsys.readouterr().out
    for part in ("the compiled loop alone", "numpy's min/max in the lanes", "van Herk min"):
        assert part in table
