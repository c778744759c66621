"""The planner's quality options: gradient steps, elitism across steps, a local last generation.

Each is checked against what it promises: gradient steps never return a worse plan than the
optimiser found (and do find better ones on a smooth problem), the shifted best plan of the
last step is a lower bound on the next step's best, every returned action lies in the box, and
a fixed seed gives the same episode.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import torch
from shared_helpers import load_benchmark

import stlc
from mbrl.config import PlanConfig
from mbrl.planner import MPCPlanner

SPEC = """signal x: float
signal v: float
spec reach = eventually (x > 0.6) and always (abs(v) < 0.5)
"""
KERNEL = stlc.compile(stlc.check(stlc.parse(SPEC)).spec("reach"), backend="torch")


def linear(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """A double integrator, x' = x + 0.1 v, v' = 0.9 v + 0.1 a: linear and differentiable."""
    x, v = states[:, 0], states[:, 1]
    a = actions[:, 0].to(states.dtype)
    return torch.stack([x + 0.1 * v, 0.9 * v + 0.1 * a], dim=1)


def objective(trace: torch.Tensor) -> torch.Tensor:
    score: torch.Tensor = KERNEL(trace)
    return score


def planner(seed: int = 0, action_map: Any = None, **kwargs: object) -> MPCPlanner:
    defaults: dict[str, object] = dict(horizon=12, iterations=2, samples=8, optimizer="cma-vec")
    config = PlanConfig(**{**defaults, **kwargs})  # type: ignore[arg-type]
    return MPCPlanner(linear, objective, -2.0, 2.0, config, seed=seed, action_map=action_map)


def replayed(plan: np.ndarray, state: np.ndarray,
             action_map: Callable[[torch.Tensor], torch.Tensor] | None = None) -> float:
    """The objective of `plan` (H, A) in env units rolled out from `state`, independently."""
    s = torch.as_tensor(state, dtype=torch.float32)[None]
    a = torch.as_tensor(plan, dtype=torch.float32)
    if action_map is not None:
        a = action_map(a)
    states = [s]
    for t in range(len(plan)):
        states.append(linear(states[-1], a[t][None]))
    return float(objective(torch.stack(states, dim=1))[0])


START = np.array([0.0, 0.0])


@pytest.mark.parametrize("seed", range(4))
def test_gradient_steps_improve_a_cheap_search_and_never_worsen_it(seed: int) -> None:
    plain = planner(seed=seed)
    plain.act(START)
    assert plain.last_plan is not None
    found = plain.last_plan.robustness
    for lr, steps in ((0.05, 20), (5.0, 3)):  # a sensible step size, and one that overshoots
        refined = planner(seed=seed, gradient_steps=steps, gradient_lr=lr)
        refined.act(START)
        assert refined.last_plan is not None
        assert refined.last_plan.robustness >= found
        # the kept score is the plan's own, not a stale one
        assert replayed(refined.last_plan.actions, START) == pytest.approx(
            refined.last_plan.robustness, abs=1e-5)
        if lr == 0.05:  # 8 samples leave room that the gradient finds
            assert refined.last_plan.robustness > found + 1e-3


def test_gradient_steps_run_through_the_action_map_and_stay_in_the_box() -> None:
    def squash(a: torch.Tensor) -> torch.Tensor:  # the applied action: a smooth saturation
        return torch.tanh(a)

    plain = planner(action_map=squash)
    refined = planner(action_map=squash, gradient_steps=20, gradient_lr=0.1)
    for mpc in (plain, refined):
        a = mpc.act(START)
        assert a.shape == (1,) and -2.0 <= a[0] <= 2.0
        assert mpc.last_plan is not None
        assert np.all(np.abs(mpc.last_plan.actions) <= 2.0)
    assert refined.last_plan is not None and plain.last_plan is not None
    assert refined.last_plan.robustness > plain.last_plan.robustness + 1e-3
    assert replayed(refined.last_plan.actions, START, squash) == pytest.approx(
        refined.last_plan.robustness, abs=1e-5)


def test_a_zero_gradient_keeps_the_optimisers_plan() -> None:
    """Behind a sign (CartPole's discrete action) the gradient is zero: nothing changes."""
    def sign(a: torch.Tensor) -> torch.Tensor:
        return torch.where(a > 0, 1.0, -1.0).to(a.dtype)

    plain, refined = planner(action_map=sign), planner(action_map=sign, gradient_steps=5)
    np.testing.assert_array_equal(plain.act(START), refined.act(START))
    assert plain.last_plan is not None and refined.last_plan is not None
    np.testing.assert_array_equal(plain.last_plan.actions, refined.last_plan.actions)


def test_gradient_steps_through_a_learned_model_and_a_history() -> None:
    from mbrl.model import DynamicsModel

    torch.manual_seed(0)
    model = DynamicsModel(2, 1, [8])
    mpc = MPCPlanner(model.predict, objective, -1.0, 1.0, PlanConfig(horizon=6, iterations=1,
                     samples=4, optimizer="cma-vec", history=True, gradient_steps=3))
    history = np.array([[0.0, 0.1], [0.01, 0.1]])
    a = mpc.act(np.array([0.02, 0.1]), history)
    assert -1.0 <= a[0] <= 1.0
    assert mpc.last_plan is not None and mpc.last_plan.trajectory.shape == (3 + 6, 2)
    assert not any(p.grad is not None for p in model.parameters())  # no side effect on it


def episode(mpc: MPCPlanner, steps: int = 6) -> tuple[np.ndarray, list[float], list[float]]:
    """Closed loop on the model itself: actions, the best robustness each step, and what the
    previous step's best plan, shifted, scores from the new state."""
    state, actions, best, shifted = START.copy(), [], [], []
    previous: np.ndarray | None = None
    for _ in range(steps):
        if previous is not None:
            shifted.append(replayed(np.concatenate([previous[1:], previous[-1:]]), state))
        a = mpc.act(state)
        assert mpc.last_plan is not None
        best.append(mpc.last_plan.robustness)
        previous = mpc.last_plan.actions
        actions.append(a)
        s = linear(torch.as_tensor(state, dtype=torch.float32)[None],
                   torch.as_tensor(a, dtype=torch.float32)[None])
        state = s[0].double().numpy()
    return np.array(actions), best, shifted


@pytest.mark.parametrize("optimizer", ["cma", "cma-vec", "cem"])
def test_elitism_never_loses_the_shifted_best_plan(optimizer: str) -> None:
    _, best, shifted = episode(planner(optimizer=optimizer, iterations=1, samples=4,
                                       elitism=True))
    assert all(b >= s - 1e-5 for b, s in zip(best[1:], shifted, strict=True))


def test_without_elitism_the_shifted_best_plan_can_be_lost() -> None:
    """The property above is the option's doing: a search this small loses it without it."""
    _, best, shifted = episode(planner(iterations=1, samples=4))
    assert any(b < s - 1e-4 for b, s in zip(best[1:], shifted, strict=True))


def test_the_local_last_generation_samples_around_the_best_plan() -> None:
    asked: list[torch.Tensor] = []

    def recording(trace: torch.Tensor) -> torch.Tensor:
        asked.append(trace.clone())
        return objective(trace)

    mpc = MPCPlanner(linear, recording, -2.0, 2.0, PlanConfig(horizon=5, iterations=3, samples=50,
                     optimizer="cma-vec", refine_std=0.01))
    mpc.act(START)
    assert mpc.last_plan is not None
    first_two = torch.cat(asked[:2])
    best = first_two[int(torch.argmax(objective(first_two)))]
    # the local generation holds the best plan itself, and stays close to it
    assert torch.equal(asked[2][0], best)
    assert float((asked[2] - best).abs().amax()) < 0.02
    assert float((asked[1] - best).abs().amax()) > 0.02  # the optimiser's spread is wider
    assert mpc.last_plan.robustness == pytest.approx(max(
        float(objective(g).max()) for g in asked))


def test_several_local_generations_climb_from_the_best_plan() -> None:
    asked: list[torch.Tensor] = []

    def recording(trace: torch.Tensor) -> torch.Tensor:
        asked.append(trace.clone())
        return objective(trace)

    mpc = MPCPlanner(linear, recording, -2.0, 2.0, PlanConfig(horizon=5, iterations=4, samples=50,
                     optimizer="cma-vec", refine_std=0.01, refine_generations=9))
    mpc.act(START)
    best = [float(objective(g).max()) for g in asked]
    # never the first generation; after it each generation starts from the best so far
    assert float((asked[0] - asked[0][0]).abs().amax()) > 0.02
    for k in range(1, 4):
        assert float(objective(asked[k][:1])[0]) == pytest.approx(max(best[:k]))
        assert float((asked[k] - asked[k][0]).abs().amax()) < 0.02
    assert best == sorted(best)


@pytest.mark.parametrize("options", [
    dict(gradient_steps=4), dict(elitism=True), dict(refine_std=0.05),
    dict(elitism=True, refine_std=0.05, refine_generations=2, gradient_steps=2)])
def test_fixed_seed_same_episode(options: dict[str, object]) -> None:
    first, best_a, _ = episode(planner(seed=7, **options), steps=4)
    again = planner(seed=7, **options)
    second, best_b, _ = episode(again, steps=4)
    np.testing.assert_array_equal(first, second)
    assert best_a == best_b
    again.reset()
    third, _, _ = episode(again, steps=4)
    np.testing.assert_array_equal(first, third)
    assert np.all(np.abs(first) <= 2.0)


@pytest.mark.parametrize("bad", [dict(gradient_steps=-1), dict(gradient_lr=0.0),
                                 dict(refine_std=-0.1), dict(gradient_lr=float("nan")),
                                 dict(refine_generations=0)])
def test_bad_quality_options_are_rejected(bad: dict[str, object]) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        planner(**bad)


def plan_quality_script() -> object:
    return load_benchmark("cartpole_plan_quality")


def test_the_screens_sign_flip_search_flips_one_to_k_signs() -> None:
    # benchmarks/cartpole_plan_quality.py's `flips=K` (issue 15's discrete local search)
    script: Any = plan_quality_script()
    assert script.parse_setting("f:flips=3,refine_std=0.3") == (
        "f", {"flips": 3, "refine_std": 0.3})
    p = script.with_flips(planner(refine_std=0.3), 3)
    centre = np.array([0.7, -0.2, 0.0, 1.0, -1.0, 0.4, -0.9, 0.1])
    samples = p._around(centre, 500, 1)
    assert samples.shape == (500, 8) and np.array_equal(samples[0], centre)
    flipped = (samples > 0) != (centre > 0)  # the sign action's push, as CartPole maps it
    assert np.all(flipped.sum(axis=1)[1:] >= 1) and np.all(flipped.sum(axis=1) <= 3)
    assert set(flipped.sum(axis=1)[1:]) == {1, 2, 3}
    assert np.all((samples == centre) | (samples == -centre) | ((centre == 0) & (samples == 1)))
    assert np.array_equal(samples, p._around(centre, 500, 1))  # seeded by step and generation
