"""FetchReach, ACC and Parking: what the shared conformance tests (test_adapters.py) do not cover.

The shared tests already run schema agreement, `check_env`, seeded determinism and action maps
over every registered adapter; here: the facts each of these three tasks relies on (layouts,
time limits, the ACC env's own dynamics), and that the numpy parking observation equals the
stock pandas one bit for bit.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from mbrl.envs import get_adapter
from mbrl.registration import PARKING_ID, PARKING_PAPER_CONFIG

highway_env = pytest.importorskip("highway_env")


# -- ACC -----------------------------------------------------------------------------------------
def _acc_env(**config: object):  # type: ignore[no-untyped-def]
    import gymnasium as gym

    import mbrl.envs.acc  # noqa: F401  (registers stlc/ACC-v0)

    return gym.make("stlc/ACC-v0", config=dict(config) if config else None)


def test_acc_env_passes_check_env() -> None:
    from gymnasium.utils.env_checker import check_env

    env = _acc_env()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped)
    assert env.spec is not None and env.spec.max_episode_steps == 200
    assert env.observation_space.shape == (6,)
    assert env.action_space.shape == (1,)


def test_acc_observation_matches_the_vehicles_and_the_schema() -> None:
    adapter = get_adapter("acc")
    assert adapter.state_labels[0] == "obs[0]" and not adapter.model_inputs[0]
    assert adapter.model_inputs[1:].all()
    env = adapter.make_env(0)
    obs, _ = env.reset(seed=5)
    u = env.unwrapped
    prev_v_rel = obs[4]
    for a in (1.0, -1.0, 0.5):
        obs, _, terminated, _, info = env.step(np.array([a], dtype=np.float32))
        ego, lead = u.vehicle, u.lead
        expected = {"x_ego": ego.position[0], "v_ego": ego.speed, "a_ego": 5.0 * a,
                    "d_rel": lead.position[0] - ego.position[0],
                    "v_rel": lead.speed - ego.speed, "a_rel": (lead.speed - ego.speed) - prev_v_rel}
        for name, value in expected.items():
            assert adapter.signal(adapter.state_from_obs(obs)[None], name)[0] == \
                pytest.approx(value, abs=1e-4), name
        prev_v_rel = obs[4]
        assert not terminated and not info["crashed"]
    # one integration step per action: highway-env moves with the old speed, then updates it
    x0, v0 = obs[0], obs[1]
    obs, *_ = env.step(np.array([0.4], dtype=np.float32))
    assert obs[0] == pytest.approx(x0 + 0.1 * v0)
    assert obs[1] == pytest.approx(v0 + 0.1 * 2.0)


def test_acc_terminates_on_collision_and_truncates_after_200_steps() -> None:
    env = _acc_env()
    env.reset(seed=0)
    for _ in range(200):  # full throttle into the lead car
        obs, reward, terminated, truncated, info = env.step(np.ones(1, dtype=np.float32))
        if terminated:
            break
    assert terminated and info["crashed"] and reward < 0
    assert obs[3] < 5.5  # the cars touch at a centre distance of one car length
    # a gentle controller that keeps its distance runs the whole 20 s
    env = _acc_env(initial_gap=(40.0, 40.0), initial_relative_speed=(0.0, 0.0))
    obs, _ = env.reset(seed=1)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated) and steps < 300:
        gap_error = obs[3] - 35.0
        a = np.clip(0.05 * gap_error + 0.5 * obs[4], -1, 1)
        obs, _, terminated, truncated, info = env.step(np.array([a], dtype=np.float32))
        steps += 1
    assert truncated and not terminated and steps == 200


def test_acc_lead_car_is_erratic_but_seeded() -> None:
    def lead_speeds(seed: int) -> np.ndarray:
        env = _acc_env()
        env.reset(seed=seed)
        speeds = []
        for _ in range(200):
            env.step(np.zeros(1, dtype=np.float32))
            speeds.append(env.unwrapped.lead.speed)
        return np.array(speeds)

    np.testing.assert_array_equal(lead_speeds(7), lead_speeds(7))
    assert not np.array_equal(lead_speeds(7), lead_speeds(8))
    accel = np.concatenate([np.diff(lead_speeds(seed)) / 0.1 for seed in range(4)])
    # hard braking, gentle braking, cruising and accelerating all occur
    assert accel.min() < -3.5 and accel.max() > 1.0
    assert np.any(np.abs(accel) < 1e-9) and np.any((accel < -0.5) & (accel > -2.5))


# -- Parking -------------------------------------------------------------------------------------
def test_numpy_parking_observation_equals_the_stock_one() -> None:
    """Same seed, same actions: every observation, reward and flag is identical, bit for bit."""
    import gymnasium as gym


    stock = gym.make("parking-v0", config=dict(PARKING_PAPER_CONFIG), max_episode_steps=100)
    fast = gym.make(PARKING_ID)
    assert type(fast.unwrapped.observation_type).__name__ == "FastKinematicsGoalObservation"
    rng = np.random.default_rng(0)
    compared = 0
    for seed in range(3):
        obs_s, _ = stock.reset(seed=seed)
        obs_f, _ = fast.reset(seed=seed)
        for _ in range(60):
            for key in ("observation", "achieved_goal", "desired_goal"):
                np.testing.assert_array_equal(obs_f[key], obs_s[key])
                assert obs_f[key].dtype == obs_s[key].dtype == np.float64
            # the env's second observer (reward, termination, is_success) too
            for key, value in fast.unwrapped.observation_type_parking.observe().items():
                np.testing.assert_array_equal(
                    value, stock.unwrapped.observation_type_parking.observe()[key])
            compared += 1
            action = rng.uniform(-1, 1, size=2).astype(np.float32)
            obs_s, r_s, te_s, tr_s, info_s = stock.step(action)
            obs_f, r_f, te_f, tr_f, info_f = fast.step(action)
            assert (r_f, te_f, tr_f, info_f["is_success"]) == (r_s, te_s, tr_s,
                                                               info_s["is_success"])
            if te_s or tr_s:
                break
    assert compared > 100


def test_parking_paper_config_and_state_layout() -> None:
    adapter = get_adapter("parking")
    env = adapter.make_env(0)
    u = env.unwrapped
    assert u.config["duration"] == 20 and u.config["add_walls"] is False
    assert adapter.time_limit == 100 and u.config["policy_frequency"] == 5
    assert not any(type(o).__name__ == "Obstacle" for o in u.road.objects)
    obs, _ = env.reset(seed=2)
    state = adapter.state_from_obs(obs)
    assert state.shape == (12,)
    np.testing.assert_allclose(state[:6], obs["observation"], rtol=1e-6)
    np.testing.assert_allclose(state[6:], obs["desired_goal"], rtol=1e-6)
    goal = u.vehicle.goal
    # the schema's hectometre scaling: 0.02 in the spec is 2 m
    assert adapter.signal(state[None], "xg")[0] == pytest.approx(goal.position[0] / 100)
    assert adapter.signal(state[None], "yg")[0] == pytest.approx(goal.position[1] / 100)
    assert list(adapter.model_inputs[8:10]) == [False, False]  # the goal's zero velocity
    steps = 0
    while True:
        _, _, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
        steps += 1
        if terminated or truncated:
            break
    assert truncated and steps == 100


# -- FetchReach ----------------------------------------------------------------------------------
def test_fetchreach_layout_dt_and_success() -> None:
    pytest.importorskip("gymnasium_robotics")
    adapter = get_adapter("fetchreach")
    assert adapter.state_dim == 16 and adapter.action_dim == 3
    assert adapter.time_limit == 50
    env = adapter.make_env(0)
    u = env.unwrapped
    assert u.dt == pytest.approx(adapter.dt)
    obs, _ = env.reset(seed=0)
    state = adapter.state_from_obs(obs)
    grip = u._utils.get_site_xpos(u.model, u.data, "robot0:grip")
    np.testing.assert_allclose(adapter.signals(state)[:3], grip, rtol=1e-6)
    np.testing.assert_allclose(state[10:13], grip, rtol=1e-6)  # achieved_goal
    np.testing.assert_allclose(adapter.signals(state)[-3:], u.goal, rtol=1e-6)
    action = adapter.env_action(np.array([1.0, 0.0, 0.0], dtype=np.float32))
    assert action.shape == (4,) and action[3] == 0.0
    obs2, _, _, _, info = env.step(action)
    s2 = adapter.state_from_obs(obs2)
    # the "velocity" entries are the displacement over one 0.04 s step (up to integration)
    moved = s2[0] - state[0]
    assert moved > 0.01
    assert adapter.signal(s2[None], "vx")[0] == pytest.approx(moved, rel=0.3)
    assert adapter.success(info, np.stack([state, s2])) is False
    # success is the env's own distance test
    assert adapter.success({"is_success": np.float32(1.0)}, np.stack([state, s2])) is True


# -- a tiny run of each task through the real CLI ------------------------------------------------
@pytest.mark.parametrize("task", ["acc", "parking", "fetchreach"])
def test_tiny_run_through_the_cli(task: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import io
    import json

    from mbrl.cli import main

    if task == "fetchreach":
        pytest.importorskip("gymnasium_robotics")
    out, err = io.StringIO(), io.StringIO()
    run_dir = tmp_path / task
    code = main(["run", task, "--run-dir", str(run_dir), "--n-traj", "3", "--max-steps", "20",
                 "--hidden", "16", "--max-epochs", "2", "--horizon", "2", "--iterations", "1",
                 "--samples", "4", "--episodes", "1", "--episode-steps", "4", "--quiet"],
                out, err)
    assert code == 0, err.getvalue()
    report = json.loads((run_dir / "eval/results.json").read_text())
    (episode,) = report["episodes"]
    assert 1 <= episode["steps"] <= 4
    assert np.isfinite(episode["robustness"])
    assert episode["success"] in (True, False)
    assert "paper (Table I, 30 runs)" in out.getvalue()
