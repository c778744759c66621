"""The torch kernels' hand-written reverse pass (stlc/backends/torch_reverse.py) gives the
generic autograd kernel's values exactly and its gradients to rounding, ties and NaN included."""

from __future__ import annotations

import dataclasses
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
from stlc.backends.torch_reverse import ReverseValue
from stlc.program import Spec

# a numba-compiled reverse pass costs a compile per formula: fewer examples than elsewhere
FAST = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def spec(formula: ast.Node) -> Spec:
    return Spec("prop", formula, SCHEMA)


def divides_by_zero(node: ast.Node) -> bool:
    if isinstance(node, ast.BinOp) and node.op == "/" and isinstance(node.right, ast.Num) \
            and node.right.value == 0:
        return True
    children = [getattr(node, f.name) for f in dataclasses.fields(node)]  # type: ignore[arg-type]
    children += [c for t in children if isinstance(t, tuple) for c in t]
    return any(divides_by_zero(c) for c in children if isinstance(c, ast.Node))


def value_and_grad(fn: object, batch: np.ndarray,
                   dtype: torch.dtype) -> tuple[torch.Tensor, torch.Tensor]:
    x = torch.from_numpy(batch).to(dtype).requires_grad_(True)
    out = fn(x)  # type: ignore[operator]
    weights = torch.linspace(0.5, 1.5, out.numel(), dtype=dtype).reshape(out.shape)
    (out * weights).sum().backward()
    assert x.grad is not None
    return out.detach(), x.grad


@FAST
@given(reduction_formulas(), st.sampled_from([1, 2, 5, 13]), st.sampled_from([1, 3, 4]),
       st.sampled_from([torch.float64, torch.float32]), st.data())
def test_values_and_gradients_equal_autograd(formula: ast.Node, steps: int, rows: int,
                                             dtype: torch.dtype, data: st.DataObject) -> None:
    kernel = stlc.compile(spec(formula), "torch")
    if isinstance(kernel._value, ReverseValue) and data.draw(st.booleans()):
        kernel._value._cpu = None  # the tensor-op reverse pass (any device), not numba's loop
    batch = np.stack([data.draw(traces(steps)) for _ in range(rows)])
    if data.draw(st.booleans()):
        batch[data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, steps - 1)),
              data.draw(st.integers(0, 2))] = math.nan
    if not isinstance(kernel._value, ReverseValue):
        return  # a constant formula: nothing to differentiate
    generic = kernel._value._generic
    got_v, got_g = value_and_grad(kernel, batch, dtype)
    want_v, want_g = value_and_grad(generic, batch, dtype)
    torch.testing.assert_close(got_v, want_v, rtol=0, atol=0, equal_nan=True)
    if divides_by_zero(formula):
        # An infinite local derivative: 0 * inf = NaN appears wherever a zero gradient meets it,
        # and autograd (which sums a shared node's gradients first) and the reverse pass (one
        # reduction at a time, picked steps only) meet it in different places. Values only.
        return
    # Equal wherever autograd's gradient is a number. Autograd also multiplies the zero
    # gradient of every step a reduction did not pick by that step's local derivative, so a
    # NaN sample there gives 0 * NaN = NaN; the reverse pass never visits those steps: 0.
    known = ~torch.isnan(want_g)
    # (to rounding: a value read twice sums its gradients in another order than autograd)
    tol = 1e-12 if dtype == torch.float64 else 1e-5
    torch.testing.assert_close(got_g[known], want_g[known], rtol=tol, atol=tol)
    assert bool(((got_g[~known] == 0) | torch.isnan(got_g[~known])).all())
    with torch.no_grad():  # and without autograd (numba's fused loop on CPU), the same values
        plain = torch.from_numpy(batch).to(dtype)
        torch.testing.assert_close(kernel(plain), generic(plain), rtol=0, atol=0,
                                   equal_nan=True)
    plain = torch.from_numpy(batch).to(dtype)  # no graph wanted: also the fused loop
    torch.testing.assert_close(kernel(plain), generic(plain), rtol=0, atol=0, equal_nan=True)


def test_cpu_loop_is_used_when_numba_is_installed() -> None:
    pytest.importorskip("numba")
    kernel = stlc.compile(spec(Always(None, ast.Compare("<", ast.Name("x"), ast.Num(1.0)))),
                          "torch")
    assert isinstance(kernel._value, ReverseValue) and kernel._value._cpu is not None
    x = torch.tensor([[[0.5, 0.0, 1.0], [0.25, 0.0, 0.0]]], dtype=torch.float64,
                     requires_grad=True)
    kernel(x).sum().backward()
    assert x.grad is not None
    assert x.grad.tolist() == [[[-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]]  # d(1 - x)/dx at the arg-min


def test_shipped_box_and_reach_specs_take_the_reverse_pass() -> None:
    for name in ("cartpole", "acc", "fetchreach", "mountaincar"):
        for s in stlc.load(f"specs/{name}.stl").specs.values():
            assert isinstance(stlc.compile(s, "torch")._value, ReverseValue), (name, s.name)


def test_gradcheck_on_a_box_spec() -> None:
    formula = Always(None, ast.And(
        ast.Compare("<", ast.Call("abs", (ast.Name("x"),)), ast.Num(0.8)),
        ast.Compare(">", ast.BinOp("*", ast.Name("x"), ast.Name("y")), ast.Num(-1.0))))
    kernel = stlc.compile(spec(formula), "torch")
    assert isinstance(kernel._value, ReverseValue)
    x = torch.from_numpy(np.random.default_rng(3).normal(size=(4, 6, 3))).requires_grad_(True)
    assert torch.autograd.gradcheck(kernel, (x,))


def test_cpu_forward_without_a_graph_is_one_fused_loop() -> None:
    """A call that builds no graph runs numba's fused t = 0 loop on CPU tensors (the generic
    kernel's values: tested above), except for plans with a division, which torch rounds
    differently (`c / x`)."""
    pytest.importorskip("numba")
    from stlc.backends.numba_backend import FusedValue

    def kernel_of(text: str) -> ReverseValue:
        source = "signal x: float\nsignal y: float\nsignal b: bool\nspec s = " + text + "\n"
        value = stlc.compile(stlc.check(stlc.parse(source, "<t>")).spec("s"), "torch")._value
        assert isinstance(value, ReverseValue)
        return value

    assert isinstance(kernel_of("always (abs(x) < 0.5)")._fused, FusedValue)
    assert kernel_of("always (3 / x < 0.5)")._fused is None
    x = torch.linspace(0.5, 8.0, 64, dtype=torch.float64)
    assert not torch.equal(3.0 / x, torch.from_numpy(3.0 / x.numpy())), "no longer differs?"


def test_mappings_and_other_inputs_take_the_generic_kernel() -> None:
    kernel = stlc.compile(spec(Always(None, ast.Compare("<", ast.Name("x"), ast.Num(1.0)))),
                          "torch")
    trace = torch.tensor([[0.5, 0.0, 1.0], [0.25, 0.0, 0.0]], dtype=torch.float64)
    assert float(kernel({"x": trace[:, 0]})) == float(kernel(trace)) == 0.5
