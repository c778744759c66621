"""`mbrl.fused`: the compiled first/last-layer loops of `predict`, against a float64 reference."""

from __future__ import annotations

import pytest
import torch
from shared_helpers import predict_in_threads

from mbrl import fused
from mbrl.model import DynamicsModel, fused_default

pytestmark = pytest.mark.skipif(not fused.available(), reason="numba is not installed")


def model_with(hidden: tuple[int, ...], state_dim: int = 4, action_dim: int = 2,
               activation: str = "relu", fused_on: bool = True) -> DynamicsModel:
    """Random weights, normalisers far from the identity, one state entry masked out."""
    torch.manual_seed(7)
    mask = [i != 1 for i in range(state_dim)] if state_dim > 1 else None
    model = DynamicsModel(state_dim, action_dim, hidden, activation, mask)
    with torch.no_grad():
        model.in_mean.normal_(0.0, 3.0)
        model.in_std.uniform_(0.1, 10.0)
        model.out_mean.normal_(0.0, 3.0)
        model.out_std.uniform_(0.1, 10.0)
    model.fused = fused_on
    return model.eval()


def error_to_float64(model: DynamicsModel, s: torch.Tensor, a: torch.Tensor) -> float:
    reference = model.double().unfolded_predict(s.double(), a.double()).detach()
    model.float()
    with torch.inference_mode():
        got = model.predict(s, a)
    return float((got.double() - reference).abs().max())


@pytest.mark.parametrize("hidden", [(8,), (16, 8), (64, 64), (33, 31, 17)])
@pytest.mark.parametrize("dims", [(4, 2), (1, 1), (6, 3)])
def test_fused_is_as_accurate_as_eager(hidden: tuple[int, ...], dims: tuple[int, int]) -> None:
    state_dim, action_dim = dims
    model = model_with(hidden, state_dim, action_dim)
    assert model.folded().fused
    s, a = torch.randn(301, state_dim) * 5, torch.randn(301, action_dim)
    fused_error = error_to_float64(model, s, a)
    model.fused = False
    assert not model.folded().fused  # the flag is part of the staleness key
    eager_error = error_to_float64(model, s, a)
    assert fused_error < 1e-4
    assert fused_error <= 2 * eager_error + 1e-6


def test_fused_output_is_fresh_and_rows_are_independent() -> None:
    model = model_with((16, 16))
    s, a = torch.randn(40, 4), torch.randn(40, 2)
    with torch.inference_mode():
        first = model.predict(s, a)
        again = model.predict(s * 0, a)  # the scratch is reused; the first result stays
        expanded = model.predict(s[:1].expand(40, -1), a)  # the planner's first step
        repeated = model.predict(s[:1].repeat(40, 1), a)
        part = model.predict(s[:7], a[:7])
    assert not torch.equal(first, again)
    assert torch.equal(expanded, repeated) and expanded.is_contiguous()
    assert torch.equal(part, first[:7])


def test_a_nan_state_stays_nan_and_other_rows_are_untouched() -> None:
    model = model_with((16, 8))
    s, a = torch.randn(10, 4), torch.randn(10, 2)
    s[3, 0] = float("nan")
    with torch.inference_mode():
        out = model.predict(s, a)
        clean = model.predict(s[[0, 1, 2, 4]], a[[0, 1, 2, 4]])
    assert bool(torch.isnan(out[3]).all())
    assert torch.equal(out[[0, 1, 2, 4]], clean)


def test_only_relu_float32_cpu_is_fused() -> None:
    assert not model_with((8, 8), activation="tanh").folded().fused
    model = model_with((8, 8))
    s, a = torch.randn(5, 4, dtype=torch.float64), torch.randn(5, 2, dtype=torch.float64)
    model.double()
    with torch.inference_mode():  # float64 goes the eager way, and is right
        torch.testing.assert_close(model.predict(s, a), model.unfolded_predict(s, a))


def test_the_environment_switch(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MBRL_PREDICT", "fused")
    assert fused_default() and DynamicsModel(4, 1, (8,)).fused
    monkeypatch.setenv("MBRL_PREDICT", "eager")
    assert not fused_default() and not DynamicsModel(4, 1, (8,)).fused
    monkeypatch.setenv("MBRL_PREDICT", "fast")
    with pytest.raises(ValueError, match="MBRL_PREDICT must be `fused` or `eager`"):
        fused_default()


def test_fused_predict_from_several_threads_at_once() -> None:
    model = model_with((64, 64))
    inputs = [(torch.randn(500, 4), torch.randn(500, 2)) for _ in range(4)]
    with torch.inference_mode():
        expected = [model.predict(s, a) for s, a in inputs]
    got = predict_in_threads(model, inputs, repeats=20)
    for i in range(4):
        assert all(torch.equal(value, expected[i]) for value in got[i])
