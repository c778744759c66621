"""The CartPole feasibility bounds (benchmarks/cartpole_feasibility.py) are bounds.

The linearised model must match gym's step near the upright, the LP value must lie above the
robustness of any force sequence simulated on that model, and the nonlinear search must never
report more than a trajectory it simulated.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from shared_helpers import load_benchmark

feas = load_benchmark("cartpole_feasibility")


@pytest.fixture(scope="module")
def env() -> gym.Env:
    warnings.filterwarnings("ignore", message=".*out of date")
    e = gym.make("CartPole-v0")
    yield e
    e.close()


def test_linear_model_matches_gym_near_upright(env: gym.Env) -> None:
    a, b = feas.linear_model(env)
    u = env.unwrapped
    s = np.array([0.01, -0.02, 0.003, 0.01])
    for push, force in ((1, 10.0), (0, -10.0)):
        env.reset(seed=0)
        u.state = s.copy()
        obs, *_ = env.step(push)
        np.testing.assert_allclose(obs, a @ s + b * force, atol=2e-5)
        np.testing.assert_allclose(feas.nonlinear_step(u, s, np.float64(force)), obs, atol=1e-6)


def test_lp_bound_is_above_every_simulated_sequence(env: gym.Env) -> None:
    a, b = feas.linear_model(env)
    s0, _ = env.reset(seed=1004)
    s0 = np.asarray(s0, dtype=np.float64)
    lp, forces = feas.solve_lp(s0, a, b, 10.0)
    free, gain = feas.state_maps(a, b, s0, feas.STEPS)
    # the LP's own forces reach its value on the linear model
    assert feas.margin(free + gain @ forces) == pytest.approx(lp, abs=1e-7)
    rng = np.random.default_rng(0)
    for _ in range(50):  # random bang-bang and continuous sequences stay below it
        f = rng.choice([-10.0, 10.0], feas.STEPS) if _ % 2 else rng.uniform(-10, 10, feas.STEPS)
        assert feas.margin(free + gain @ f) <= lp + 1e-9
    nl = feas.solve_nonlinear(env.unwrapped, s0, forces, 10.0, iters=3)
    assert nl <= lp + 1e-3  # the linearisation is accurate near the upright


def test_milp_bound_refuses_the_known_infeasible_start(env: gym.Env) -> None:
    a, b = feas.linear_model(env)
    s0, _ = env.reset(seed=1017)
    up = feas.solve_milp(np.asarray(s0, dtype=np.float64), a, b, 10.0, time_limit=120.0)
    lp, _ = feas.solve_lp(np.asarray(s0, dtype=np.float64), a, b, 10.0)
    assert up <= lp + 1e-9 and up < 0


def test_mbrl_bound_is_the_exact_bang_bang_optimum_on_a_short_episode(env: gym.Env) -> None:
    """`mbrl.bounds.cartpole_bound` over 8 steps against all 256 sequences of +-10 N."""
    import itertools

    from mbrl import bounds

    a, b = bounds.linear_model(env)
    s0 = bounds.reset_state(1004)
    np.testing.assert_array_equal(s0, env.reset(seed=1004)[0])  # the episode's own start
    free, gain = bounds.state_maps(a, b, s0, 8)
    best = max(feas.margin(free + gain @ np.array(f))
               for f in itertools.product((-10.0, 10.0), repeat=8))
    assert bounds.cartpole_bound(1004, steps=8) == pytest.approx(best, abs=1e-6)
    report = bounds.against_bound([(1004, best / 2), (1004, -0.01)], steps=8)
    assert [e["ratio"] for e in report["per_seed"]] == pytest.approx([0.5, -0.01 / best])
    assert (report["satisfiable"], report["satisfied_of_satisfiable"]) == (2, 1)
