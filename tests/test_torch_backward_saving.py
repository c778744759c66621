"""The torch reverse pass's compiled forward (`stlc.backends.torch_reverse.saving_source`):
under autograd, a CPU trace's t = 0 value, per-trace values and picks come from one numba loop
instead of one torch op an instruction. Everything it hands the backward must equal, bit for
bit, what the torch forward computed before (so the gradients are exactly the same), ties,
NaN, infinities and signed zeros included; a division keeps the torch forward."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from formula_strategies import SCHEMA, reduction_formulas, traces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from temporal_nodes import Always

import stlc
from stlc import ast
from stlc.backends.torch_reverse import ReverseValue, _CpuPass, _Saved
from stlc.program import Spec

pytest.importorskip("numba")

# one numba compile of each loop per formula: few examples
FEW = settings(max_examples=20, deadline=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SPECIAL = (math.nan, math.inf, -math.inf, 0.0, -0.0)


def reverse_value(formula: ast.Node) -> ReverseValue | None:
    value = stlc.compile(Spec("prop", formula, SCHEMA), "torch")._value
    return value if isinstance(value, ReverseValue) else None


def same_bits(got: np.ndarray, want: np.ndarray) -> bool:
    """Equal values, NaN where NaN, and the same sign on zeros (a NaN's sign bit means
    nothing: `inf - inf` sets it on one CPU path and not another)."""
    numbers = ~np.isnan(want)
    return bool(got.shape == want.shape and np.array_equal(got, want, equal_nan=True)
                and (np.signbit(got[numbers]) == np.signbit(want[numbers])).all())


@FEW
@given(reduction_formulas(), st.sampled_from([1, 2, 5, 13]), st.sampled_from([1, 3, 6]),
       st.sampled_from([torch.float64, torch.float32]), st.data())
def test_compiled_forward_saves_what_the_torch_forward_did(
        formula: ast.Node, steps: int, rows: int, dtype: torch.dtype,
        data: st.DataObject) -> None:
    rv = reverse_value(formula)
    if rv is None or rv._cpu is None or rv._cpu.saving is None:
        return  # constant formulas; divisions keep the torch forward (tested below)
    batch = np.stack([data.draw(traces(steps)) for _ in range(rows)])
    for _ in range(data.draw(st.integers(0, 3))):  # a few special values anywhere
        at = (data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, steps - 1)),
              data.draw(st.integers(0, 2)))
        batch[at] = data.draw(st.sampled_from(SPECIAL))
    trace = torch.from_numpy(batch).to(dtype)
    value, saved = rv.forward(trace)
    assert isinstance(saved, _Saved)
    want_value, (upper, picks) = rv._torch_forward(trace)
    want = rv._cpu.pack(trace, upper, picks)
    assert same_bits(value.numpy(), want_value.numpy())
    assert same_bits(saved.upper, want.upper)
    assert np.array_equal(saved.picks, want.picks)
    g = torch.linspace(0.5, 1.5, rows, dtype=dtype)
    assert same_bits(rv.backward(trace, saved, g).numpy(),
                     rv._cpu.backward(trace, want, g).numpy())


def box() -> ast.Node:
    """G(|x| < 0.8 and x * y > -1), the shape of the shipped box specs."""
    return Always(None, ast.And(
        ast.Compare("<", ast.Call("abs", (ast.Name("x"),)), ast.Num(0.8)),
        ast.Compare(">", ast.BinOp("*", ast.Name("x"), ast.Name("y")), ast.Num(-1.0))))


def gradient(kernel: object, trace: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    x = trace.detach().clone().requires_grad_(True)
    out = kernel(x)  # type: ignore[operator]
    (out * torch.linspace(0.5, 1.5, out.numel(), dtype=x.dtype).reshape(out.shape)).sum() \
        .backward()
    assert x.grad is not None
    return out.detach(), x.grad


@pytest.mark.parametrize("lead", [(), (1,), (2, 3)])
def test_any_leading_shape_gives_the_generic_values_and_gradients(lead: tuple[int, ...]) -> None:
    rv = reverse_value(box())
    assert rv is not None and rv._cpu is not None and rv._cpu.saving is not None
    trace = torch.from_numpy(np.random.default_rng(5).normal(size=(*lead, 7, 3)))
    got_v, got_g = gradient(rv, trace)
    want_v, want_g = gradient(rv._generic, trace)
    assert got_v.shape == want_v.shape == lead and got_g.shape == trace.shape
    torch.testing.assert_close(got_v, want_v, rtol=0, atol=0)
    torch.testing.assert_close(got_g, want_g, rtol=1e-12, atol=1e-12)


def test_a_trace_changed_in_place_after_the_forward_is_refused() -> None:
    rv = reverse_value(box())
    assert rv is not None
    x = torch.zeros((2, 4, 3), dtype=torch.float64, requires_grad=True)
    y = x * 1.0  # a non-leaf, so it may be changed in place
    out = rv(y).sum()
    with torch.no_grad():
        y += 1.0
    with pytest.raises(RuntimeError, match="modified by an inplace operation"):
        out.backward()


def test_a_division_keeps_the_torch_forward_and_its_gradients() -> None:
    formula = Always(None, ast.Compare("<", ast.BinOp("/", ast.Num(3.0), ast.Name("x")),
                                           ast.Num(0.5)))
    rv = reverse_value(formula)
    assert rv is not None and rv._cpu is not None and rv._cpu.saving is None
    trace = torch.from_numpy(np.random.default_rng(6).uniform(0.5, 8.0, size=(4, 6, 3)))
    got_v, got_g = gradient(rv, trace)
    want_v, want_g = gradient(rv._generic, trace)
    torch.testing.assert_close(got_v, want_v, rtol=0, atol=0)
    torch.testing.assert_close(got_g, want_g, rtol=1e-12, atol=1e-12)


def test_every_element_of_the_gradient_is_written() -> None:
    """The loop fills an uninitialised buffer (zeroing each trace's rows itself): memory just
    freed with other numbers in it must not show through."""
    rv = reverse_value(box())
    assert rv is not None and rv._cpu is not None
    trace = torch.from_numpy(np.random.default_rng(7).normal(size=(5, 9, 3)))
    _, saved = rv.forward(trace)
    g = torch.ones(5, dtype=torch.float64)
    for _ in range(3):
        junk = np.full(trace.shape, 7.0)  # likely the very block the gradient gets next
        del junk
        grad = rv.backward(trace, saved, g)
        assert int((grad != 0).sum()) <= 2 * 5  # one picked step a trace, x and y at most
        assert not bool((grad == 7.0).any())
    assert isinstance(rv._cpu, _CpuPass)
