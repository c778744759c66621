"""The FLOP floor (`mbrl.floor`): FLOP counts of a known network, the rate-setting shape, and a
measured rate that is finite and positive."""

from __future__ import annotations

import itertools

import pytest
import torch

from mbrl.floor import floor_ms, model_flops, sgemm_rate, sgemm_shape


class Net:
    def __init__(self, *widths: int) -> None:
        layers: list[torch.nn.Module] = []
        for a, b in itertools.pairwise(widths):
            layers += [torch.nn.Linear(a, b), torch.nn.ReLU()]
        self.net = torch.nn.Sequential(*layers[:-1])


def test_flops_count_two_per_multiply_add_of_every_layer() -> None:
    # 5 -> 64 -> 64 -> 4: 2 * (5*64 + 64*64 + 64*4) per row
    per_row = 2 * (5 * 64 + 64 * 64 + 64 * 4)
    assert model_flops(Net(5, 64, 64, 4), samples=3000, H=60, iterations=5) == \
        per_row * 3000 * 60 * 5


def test_the_rate_is_set_by_the_widest_hidden_layer() -> None:
    assert sgemm_shape(Net(5, 64, 200, 200, 4), 1000) == (1000, 200, 200)
    # no hidden-to-hidden layer: the first layer sets it
    assert sgemm_shape(Net(5, 4), 10) == (10, 5, 4)


def test_a_network_without_linear_layers_is_refused() -> None:
    class Empty:
        net = torch.nn.Sequential(torch.nn.ReLU())

    with pytest.raises(ValueError, match=r"no nn\.Linear"):
        model_flops(Empty(), 1, 1, 1)


def test_the_floor_is_flops_over_the_rate() -> None:
    net = Net(5, 64, 64, 4)
    given = floor_ms(net, 3000, 60, 5, rate=1e11)
    assert given["floor_ms"] == pytest.approx(model_flops(net, 3000, 60, 5) / 1e11 * 1e3)
    measured = sgemm_rate((64, 16, 16), calls=4, repeats=2)
    assert 0 < measured < float("inf")
