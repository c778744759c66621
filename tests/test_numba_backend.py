"""The numba backend computes the numpy backend's values.

Random formulas of the shapes its fused t = 0 loop takes (pointwise work under `always` /
`eventually` prefixes, `eventually always`, boolean combinations of those) and of every other
shape (which run numpy's plan), on random traces with ties, NaN, float32,
batch shapes that do and do not fill the loop's lanes, and mappings.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from formula_strategies import SCHEMA, formulas, reduction_formulas, traces, window_formulas
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from temporal_nodes import Always

import stlc
from stlc import ast
from stlc.backends import numba_backend, numba_signal
from stlc.program import Spec

pytest.importorskip("numba")

# each fused formula is one numba compile (~0.5 s): fewer examples than the numpy/torch tests
FEW = settings(max_examples=25, deadline=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def spec(formula: ast.Node) -> Spec:
    return Spec("prop", formula, SCHEMA)


def same(got: np.ndarray, want: np.ndarray) -> None:
    np.testing.assert_array_equal(np.asarray(got), np.asarray(want))  # NaN == NaN here


def fused(kernel: stlc.Kernel) -> bool:
    return isinstance(kernel._value, numba_backend.FusedValue)


@FEW
@given(reduction_formulas(), st.sampled_from([1, 2, 5, 13]), st.sampled_from([1, 3, 4, 9]),
       st.data())
def test_fused_value_equals_numpy(formula: ast.Node, steps: int, rows: int,
                                  data: st.DataObject) -> None:
    k_np, k_nb = stlc.compile(spec(formula)), stlc.compile(spec(formula), "numba")
    batch = np.stack([data.draw(traces(steps)) for _ in range(rows)])
    if data.draw(st.booleans()):  # a NaN somewhere
        batch[data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, steps - 1)),
              data.draw(st.integers(0, 2))] = math.nan
    same(k_nb(batch), k_np(batch))
    same(k_nb(batch[0]), k_np(batch[0]))  # one trace: a scalar, as numpy gives
    f32 = batch.astype(np.float32)
    got = k_nb(f32)
    assert got.dtype == np.float32
    same(got, k_np(f32))
    assert fused(k_nb) or k_nb.value_plan.result in {
        i.dest for i in k_nb.value_plan.instrs if i.kind == "const"}


@FEW
@given(formulas(), traces(), st.data())
def test_any_formula_equals_numpy(formula: ast.Node, trace: np.ndarray,
                                  data: st.DataObject) -> None:
    k_np, k_nb = stlc.compile(spec(formula)), stlc.compile(spec(formula), "numba")
    if data.draw(st.booleans()):
        trace = trace.copy()
        trace[data.draw(st.integers(0, trace.shape[0] - 1)), data.draw(st.integers(0, 2))] = \
            math.nan
    batch = np.stack([trace, trace[::-1].copy(), -trace])
    np.testing.assert_allclose(k_nb.signal(batch), k_np.signal(batch), rtol=0, atol=0)
    same(k_nb(batch), k_np(batch))
    mapping = {n: batch[..., i] for i, n in enumerate(SCHEMA.names)}
    same(k_nb(mapping), k_np(batch))  # mappings take the numpy plan


def tiled(kernel: stlc.Kernel) -> bool:
    return isinstance(kernel._signal, numba_signal.FusedSignal)


@settings(FEW, max_examples=15)  # two compiles an example (float64, float32): ~2.5 s each
@given(window_formulas(), st.sampled_from([1, 2, 7, 40, 97, 250]), st.sampled_from([1, 3]),
       st.sampled_from([1, 16, 1000]), st.data())
def test_tiled_signal_equals_numpy(formula: ast.Node, steps: int, rows: int, tile: int,
                                   data: st.DataObject) -> None:
    """Windows (of windows) over states, combined pointwise: the tiled loop, across tile
    boundaries (small tiles), lanes and windows that run past the end, with ties, NaN and
    float32."""
    k_np, k_nb = stlc.compile(spec(formula)), stlc.compile(spec(formula), "numba")
    assert tiled(k_nb)
    k_nb._signal.tile = tile
    batch = np.stack([data.draw(traces(steps)) for _ in range(rows)])
    for _ in range(data.draw(st.integers(0, 3))):  # NaN here and there
        batch[data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, steps - 1)),
              data.draw(st.integers(0, 2))] = math.nan
    same(k_nb.signal(batch), k_np.signal(batch))
    same(k_nb.signal(batch[0]), k_np.signal(batch[0]))
    f32 = batch.astype(np.float32)
    got = k_nb.signal(f32)
    assert got.dtype == np.float32
    same(got, k_np.signal(f32))
    flipped = batch[:, ::-1]  # not contiguous: copied first
    same(k_nb.signal(flipped), k_np.signal(flipped))


def test_tiled_signal_takes_window_specs_and_leaves_the_rest() -> None:
    def compiled(text: str) -> stlc.Kernel:
        source = "signal x: float\nsignal y: float\nspec s = " + text + "\n"
        return stlc.compile(stlc.check(stlc.parse(source, "<test>")).spec("s"), "numba")

    taken = ["always[0,100] (x < 0.5) and eventually[0,50] (y > 0.2)",
             "eventually[5,20] (x > 0) or x > 3", "always (abs(x) < 1)", "x < y",
             "next (x > 0)", "always[3,3] (y > x)", "eventually[0,5] always[0,2] (x > 0)",
             "eventually always (x > 0)", "always[0,4] (x > 0 and next (y > 0))",
             "(x > 0) until[0,20] (y > 0.5)", "historically[0,3] (x > 0)",
             "always[0,3] (x > 0) since (y > 0)", "once[2,5] (x > 0)",
             "(x > 0) until[5,20] (y > 0.5)"]
    # unbounded windows in both directions cannot run in one sweep: the staged loop
    left = ["always (x > 0) and once (y > 0)"]
    assert all(tiled(compiled(t)) for t in taken)
    assert not any(tiled(compiled(t)) for t in left)
    kernel = compiled("always[0,3] (x < 0.125)")
    assert "0.125" not in kernel._signal.source  # constants travel in `k`, not in the code


def test_tiled_signal_keeps_small_tile_buffers_only(monkeypatch: pytest.MonkeyPatch) -> None:
    source = "signal x: float\nsignal y: float\nspec a = always[0,3] (x < 0.5)\n" \
             "spec b = always (x < 0.5)\n"
    program = stlc.check(stlc.parse(source, "<test>"))
    bounded, unbounded = (stlc.compile(program.spec(n), "numba") for n in "ab")
    monkeypatch.setattr(numba_signal, "KEEP_BYTES", 8 * 64)
    trace = np.linspace(0.0, 1.0, 2 * 200).reshape(200, 2)
    bounded._signal.tile = 16
    for _ in range(3):  # one buffer set, taken and given back each call
        same(bounded.signal(trace), stlc.compile(program.spec("a")).signal(trace))
        same(unbounded.signal(trace), stlc.compile(program.spec("b")).signal(trace))
    assert [len(v) for v in bounded._signal._pool._spare.values()] == [1]
    assert not unbounded._signal._pool._spare  # T long (200 steps > 64): freed after each call


def test_shipped_specs_take_the_fused_loops() -> None:
    for name in ("cartpole", "acc", "fetchreach", "mountaincar", "parking"):
        program = stlc.load(f"specs/{name}.stl")
        for s in program.specs.values():
            kernel = stlc.compile(s, "numba")
            assert fused(kernel) and tiled(kernel), (name, s.name)


def test_generated_loop_reads_only_plan_numbers() -> None:
    """The loop source holds column indices and template text only; constants travel in `k`."""
    formula = Always(None, ast.Compare("<", ast.Name("x"), ast.Num(0.123456789)))
    source, consts = numba_backend.fused_source(stlc.compile(spec(formula)).value_plan, 3)
    assert consts == [0.123456789] and "0.123456789" not in source


def test_missing_numba_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    """Also for the loops built after the op table (tests/test_kernels.py checks the op table
    of every backend with an extra)."""
    monkeypatch.setitem(sys.modules, "numba", None)  # `import numba` fails from here on
    for build in (lambda: numba_signal.FusedSignal(None, 1, None),  # type: ignore[arg-type]
                  lambda: stlc.compile(spec(ast.BoolConst(True)), "numba")):
        with pytest.raises(ModuleNotFoundError, match=r"pip install 'stlc\[numba\]'"):
            build()
