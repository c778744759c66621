"""The generic adapter's view of an env's spaces: layouts, action maps, refusals."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces
from hypothesis import given
from hypothesis import strategies as st

from mbrl.envs.spaces import ActionMap, UnsupportedSpaceError, flatten_observation, state_layout


def test_box_and_dict_layouts() -> None:
    assert state_layout(spaces.Box(-1, 1, (3,))) == (("obs", 3),)
    assert state_layout(spaces.Box(-1, 1, (2, 2))) == (("obs", 4),)
    d = spaces.Dict({"observation": spaces.Box(-1, 1, (10,)),
                     "desired_goal": spaces.Box(-1, 1, (3,))})
    layout = state_layout(d)
    assert dict(layout) == {"observation": 10, "desired_goal": 3}
    obs = {key: np.full(size, i, np.float64) for i, (key, size) in enumerate(layout)}
    flat = flatten_observation(obs, layout)
    assert flat.dtype == np.float32 and flat.shape == (13,)
    assert flat[0] == 0 and flat[-1] == len(layout) - 1


@pytest.mark.parametrize("space", [
    spaces.Discrete(3),
    spaces.Tuple((spaces.Box(-1, 1, (1,)),)),
    spaces.Dict({"a": spaces.Discrete(2)}),
])
def test_unsupported_observations_say_what_is_supported(space: spaces.Space) -> None:
    with pytest.raises(UnsupportedSpaceError, match="supported: observations: a Box"):
        state_layout(space)


@pytest.mark.parametrize("space", [
    spaces.Box(-np.inf, np.inf, (2,)),
    spaces.MultiDiscrete([2, 3]),
    spaces.MultiBinary(2),
    spaces.Discrete(1),
])
def test_unsupported_actions_are_refused(space: spaces.Space) -> None:
    with pytest.raises(UnsupportedSpaceError):
        ActionMap.of(space)


def test_box_actions_are_clipped_and_shaped() -> None:
    low, high = np.array([-2.0, 0.0], np.float32), np.array([2.0, 1.0], np.float32)
    m = ActionMap.of(spaces.Box(low, high))
    np.testing.assert_array_equal(m.env_action(np.array([3.0, -1.0])), [2.0, 0.0])
    np.testing.assert_array_equal(m.model_action(np.array([[3.0, 0.5]])), [[2.0, 0.5]])
    got = m.model_action(torch.tensor([[-3.0, 2.0]]))
    assert got.tolist() == [[-2.0, 1.0]]


def test_two_actions_are_cartpoles_mapping() -> None:
    m = ActionMap.of(spaces.Discrete(2))
    a = np.array([-1.0, -0.3, 0.0, 1e-6, 0.7, 1.0], dtype=np.float32)
    assert [m.env_action(np.array([x])) for x in a] == [0, 0, 0, 1, 1, 1]
    np.testing.assert_array_equal(m.model_action(a), np.where(a > 0, 1.0, -1.0))
    assert m.model_action(a).dtype == np.float32
    t = torch.tensor(a)
    assert torch.equal(m.model_action(t), torch.where(t > 0, 1.0, -1.0))


@given(n=st.integers(2, 9), start=st.integers(-3, 3),
       a=st.floats(-1.5, 1.5, allow_nan=False))
def test_discrete_env_and_model_agree(n: int, start: int, a: float) -> None:
    """The model is fed exactly the point of the action the env receives, the nearest one."""
    m = ActionMap.of(spaces.Discrete(n, start=start))
    k = m.env_action(np.array([a])) - start
    assert 0 <= k < n
    point = m.model_action(np.array([a]))[0]
    assert point == pytest.approx(m.points()[k])
    distances = np.abs(m.points() - np.clip(a, -1, 1))
    assert distances[k] == pytest.approx(distances.min())
    assert float(m.model_action(torch.tensor([a], dtype=torch.float64))[0]) == pytest.approx(point)
