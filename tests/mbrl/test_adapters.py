"""Conformance checks run over every registered task adapter (gymnasium's test_envs pattern)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

from mbrl.envs import UnknownTaskError, available_tasks, get_adapter
from stlc.schema import Schema, find_schema

TASKS = available_tasks()


def _adapter(name: str):  # type: ignore[no-untyped-def]
    try:
        return get_adapter(name)
    except ImportError as exc:  # an optional env dependency is not installed
        pytest.skip(f"{name}: {exc}")


@pytest.mark.parametrize("name", TASKS)
def test_adapter_agrees_with_its_schema(name: str) -> None:
    adapter = _adapter(name)
    path = find_schema(name)
    assert path is not None
    schema = Schema.load(path)
    assert adapter.schema == schema
    assert adapter.spec_path.is_file()
    env = adapter.make_env(0)
    obs, _ = env.reset(seed=0)
    state = adapter.state_from_obs(obs)
    assert state.shape == (adapter.state_dim,)
    signals = adapter.signals(state)
    # every signal equals the observation entry its schema `source` names
    for k, sig in enumerate(schema.signals):
        assert sig.source_key is not None
        key, index = sig.source_key
        raw = obs if key == "obs" else obs[key]
        assert signals[k] == pytest.approx(float(np.asarray(raw).reshape(-1)[index]))
    # torch gives the same columns, and gradients flow through the selection
    states = torch.tensor(np.stack([state, state]), requires_grad=True)
    picked = adapter.signals(states)
    assert picked.shape == (2, len(schema.signals))
    np.testing.assert_allclose(picked[0].detach().numpy(), signals)
    picked.sum().backward()
    assert states.grad is not None
    env.close()


@pytest.mark.parametrize("name", TASKS)
def test_wrapped_env_passes_check_env(name: str) -> None:
    from gymnasium.utils.env_checker import check_env

    adapter = _adapter(name)
    env = adapter.make_env(0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("name", TASKS)
def test_seeded_rollouts_are_deterministic(name: str) -> None:
    adapter = _adapter(name)

    def rollout(seed: int) -> np.ndarray:
        env = adapter.make_env(seed)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        states = [adapter.state_from_obs(obs)]
        for _ in range(20):
            obs, _, terminated, truncated, _ = env.step(
                adapter.env_action(adapter.random_action(rng)))
            states.append(adapter.state_from_obs(obs))
            if terminated or truncated:
                break
        env.close()
        return np.stack(states)

    np.testing.assert_array_equal(rollout(3), rollout(3))
    assert not np.array_equal(rollout(3), rollout(4))


@pytest.mark.parametrize("name", TASKS)
def test_actions_map_into_the_env_and_model(name: str) -> None:
    adapter = _adapter(name)
    env = adapter.make_env(0)
    rng = np.random.default_rng(0)
    for _ in range(10):
        a = adapter.random_action(rng)
        assert np.all(a >= adapter.action_low) and np.all(a <= adapter.action_high)
        assert env.action_space.contains(adapter.env_action(a))
        m_np = adapter.model_action(a)
        m_t = adapter.model_action(torch.as_tensor(a))
        np.testing.assert_allclose(m_np, m_t.numpy())
    env.close()


def test_cartpole_model_action_is_the_applied_push() -> None:
    adapter = get_adapter("cartpole")
    a = np.array([[-0.7], [0.0], [0.2], [1.0]], dtype=np.float32)
    np.testing.assert_array_equal(adapter.model_action(a)[:, 0], [-1, -1, 1, 1])
    assert [adapter.env_action(x) for x in a] == [0, 0, 1, 1]


def test_unknown_task_suggests_close_matches() -> None:
    with pytest.raises(UnknownTaskError, match="did you mean `cartpole`"):
        get_adapter("cartpol")


def test_an_entry_point_that_is_no_adapter_is_an_error(monkeypatch: pytest.MonkeyPatch) -> None:
    from mbrl.envs import TASKS
    from mbrl.registration import TaskRecord

    monkeypatch.setitem(TASKS, "not-an-adapter",
                        TaskRecord("not-an-adapter", "collections:OrderedDict"))
    with pytest.raises(UnknownTaskError, match="which is not a TaskAdapter"):
        get_adapter("not-an-adapter")
