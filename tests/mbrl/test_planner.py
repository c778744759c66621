"""The MPC planner on a toy linear system with hand-written objectives."""

import math

import numpy as np
import pytest
import torch

import mbrl.planner
from mbrl.config import PlanConfig
from mbrl.optim import OPTIMIZERS
from mbrl.planner import MPCPlanner

TARGET = 1.0


def integrator(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """x' = x + 0.1 a, for any number of state dimensions (one action per dimension)."""
    return states + 0.1 * actions


def reach_target(trace: torch.Tensor) -> torch.Tensor:
    """Robustness of `eventually |x - 1| < 0.05`: max over time of 0.05 - |x - 1|."""
    return (0.05 - (trace[..., 0] - TARGET).abs()).amax(dim=-1)


def track_target(trace: torch.Tensor) -> torch.Tensor:
    """Minus the mean distance to the target over the trace: every action counts."""
    return -(trace[..., 0] - TARGET).abs().mean(dim=-1)


def planner(optimizer: str = "cma-vec", seed: int = 3, **kwargs) -> MPCPlanner:
    defaults = dict(horizon=8, iterations=4, samples=64, optimizer=optimizer)
    return MPCPlanner(integrator, reach_target, -1.0, 1.0, PlanConfig(**{**defaults, **kwargs}),
                      seed=seed)


@pytest.mark.parametrize("optimizer", sorted(OPTIMIZERS))
def test_first_action_points_at_the_target(optimizer: str) -> None:
    mpc = MPCPlanner(integrator, track_target, -1.0, 1.0, PlanConfig(horizon=8, iterations=4,
                     samples=64, optimizer=optimizer), seed=3)
    assert mpc.act(np.array([0.0]))[0] > 0.5
    mpc.reset()
    assert mpc.act(np.array([2.0]))[0] < -0.5


@pytest.mark.parametrize("optimizer", sorted(OPTIMIZERS))
def test_closed_loop_reaches_and_holds_the_target(optimizer: str) -> None:
    mpc = MPCPlanner(integrator, track_target, -1.0, 1.0, PlanConfig(horizon=8, iterations=5,
                     samples=128, optimizer=optimizer), seed=3)
    x, xs = np.array([-0.3]), []
    for _ in range(25):
        a = mpc.act(x)
        assert a.shape == (1,) and -1 <= a[0] <= 1
        x = x + 0.1 * a
        xs.append(x[0])
    assert xs[10] > 0.75  # 13 steps at full speed are needed; it does not dawdle
    assert max(abs(x - TARGET) for x in xs[-8:]) < 0.04
    assert mpc.last_plan is not None and mpc.last_plan.robustness > -0.02


def test_each_generation_is_one_batched_call_per_step_and_one_objective_call() -> None:
    calls: dict[str, list[tuple[int, ...]]] = {"dynamics": [], "objective": []}

    def dynamics(s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        calls["dynamics"].append((*s.shape, *a.shape))
        return integrator(s, a)

    def objective(trace: torch.Tensor) -> torch.Tensor:
        calls["objective"].append(tuple(trace.shape))
        return reach_target(trace)

    mpc = MPCPlanner(dynamics, objective, [-1.0, 0.0], [1.0, 2.0], PlanConfig(horizon=6,
                     iterations=3, samples=40, optimizer="cma"))
    mpc.act(np.zeros(2))
    assert calls["dynamics"] == [(40, 2, 40, 2)] * (6 * 3)
    assert calls["objective"] == [(40, 7, 2)] * 3


def test_actions_span_each_dimensions_own_box() -> None:
    seen: list[torch.Tensor] = []

    def dynamics(s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        seen.append(a.clone())
        return integrator(s, a)

    low, high = np.array([-1.0, 2.0]), np.array([1.0, 5.0])
    mpc = MPCPlanner(dynamics, reach_target, low, high, PlanConfig(horizon=4, iterations=2,
                     samples=200, init_std=2.0, optimizer="cma-vec"))
    a = mpc.act(np.zeros(2))
    actions = torch.cat(seen).numpy()
    assert np.all(actions >= low - 1e-6) and np.all(actions <= high + 1e-6)
    # A wide start fills the box: samples reach (near) both ends of each dimension.
    np.testing.assert_allclose(actions.min(0), low, atol=1e-6)
    np.testing.assert_allclose(actions.max(0), high, atol=1e-6)
    assert np.all(a >= low) and np.all(a <= high)


def test_history_is_prepended_only_when_asked() -> None:
    shapes: list[torch.Tensor] = []

    def objective(trace: torch.Tensor) -> torch.Tensor:
        shapes.append(trace.clone())
        return reach_target(trace)

    history = np.array([[5.0], [6.0], [7.0]])
    state = np.array([0.5])
    with_history = MPCPlanner(integrator, objective, -1.0, 1.0, PlanConfig(horizon=4,
                              iterations=1, samples=10, history=True))
    with_history.act(state, history)
    trace = shapes.pop()
    assert trace.shape == (10, 3 + 4 + 1, 1)
    assert torch.equal(trace[:, :3, 0], torch.tensor([[5.0, 6.0, 7.0]]).expand(10, 3))
    assert torch.equal(trace[:, 3, 0], torch.full((10,), 0.5))
    assert with_history.last_plan is not None
    assert with_history.last_plan.trajectory.shape == (8, 1)

    without = MPCPlanner(integrator, objective, -1.0, 1.0, PlanConfig(horizon=4, iterations=1,
                         samples=10))
    without.act(state, history)
    assert shapes.pop().shape == (10, 4 + 1, 1)


def test_history_changes_the_decision_for_eventually() -> None:
    # Already at the target earlier in the episode: `eventually` is satisfied by the history,
    # so every plan scores the same and the robustness equals the history's.
    mpc = planner(history=True)
    mpc.act(np.array([-0.5]), history=np.array([[TARGET]]))
    assert mpc.last_plan is not None
    assert mpc.last_plan.robustness == pytest.approx(0.05)


def test_same_seed_same_episode_and_reset_restarts_it() -> None:
    def episode(mpc: MPCPlanner) -> list[float]:
        x, out = np.array([0.0]), []
        for _ in range(5):
            a = mpc.act(x)
            out.append(float(a[0]))
            x = x + 0.1 * a
        return out

    a, b = planner("cma"), planner("cma")
    first = episode(a)
    assert first == episode(b)
    a.reset()
    assert episode(a) == first
    assert episode(planner("cma", seed=4)) != first


def test_next_step_starts_from_the_shifted_mean(monkeypatch: pytest.MonkeyPatch) -> None:
    made = []
    real = mbrl.planner.make_optimizer

    def spy(name, x0, *args, **kwargs):
        starts.append(np.array(x0))
        made.append(real(name, x0, *args, **kwargs))
        return made[-1]

    starts: list[np.ndarray] = []
    monkeypatch.setattr(mbrl.planner, "make_optimizer", spy)
    mpc = planner(horizon=5)
    mpc.act(np.array([0.0]))
    np.testing.assert_array_equal(starts[0], np.zeros(5))
    mean = made[0].mean.copy()
    mpc.act(np.array([0.1]))
    np.testing.assert_allclose(starts[1], np.r_[mean[1:], mean[-1]])
    mpc.reset()
    mpc.act(np.array([0.1]))
    np.testing.assert_array_equal(starts[2], np.zeros(5))


def test_a_diverging_model_does_not_win() -> None:
    def exploding(s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        out = integrator(s, a)
        return torch.where(a < 0, torch.full_like(out, float("nan")), out)

    mpc = MPCPlanner(exploding, reach_target, -1.0, 1.0, PlanConfig(horizon=4, iterations=3,
                     samples=50, optimizer="cma-vec"))
    assert mpc.act(np.array([2.0]))[0] >= 0  # the target is behind, but negative actions blow up


@pytest.mark.parametrize("optimizer", sorted(OPTIMIZERS))
def test_infinite_robustness_keeps_its_order(optimizer: str) -> None:
    # A bool spec's robustness is +inf where it holds and -inf where it fails.
    def pushes_right(trace: torch.Tensor) -> torch.Tensor:
        moved = trace[:, 1, 0] - trace[:, 0, 0]
        return torch.where(moved > 0.05, torch.inf, -torch.inf)

    mpc = MPCPlanner(integrator, pushes_right, -1.0, 1.0, PlanConfig(horizon=3, iterations=2,
                     samples=20, optimizer=optimizer))
    assert mpc.act(np.array([0.0]))[0] > 0.5
    assert mpc.last_plan is not None and mpc.last_plan.robustness == np.inf


def test_bad_arguments_are_rejected_early() -> None:
    with pytest.raises(ValueError, match="did you mean `cma`"):
        planner("cmaa")
    with pytest.raises(ValueError, match="low < high"):
        MPCPlanner(integrator, reach_target, 1.0, -1.0, PlanConfig(horizon=4, iterations=1,
                   samples=10))
    with pytest.raises(ValueError, match="objective returned shape"):
        MPCPlanner(integrator, lambda t: t.sum(-1), -1.0, 1.0, PlanConfig(horizon=4, iterations=1,
                   samples=10)).act(np.zeros(1))
    with pytest.raises(ValueError, match="dynamics returned shape"):
        MPCPlanner(lambda s, a: s[:1], reach_target, -1.0, 1.0, PlanConfig(horizon=4,
                   iterations=1, samples=10)).act(np.zeros(1))


@pytest.mark.parametrize("optimizer", sorted(OPTIMIZERS))
@pytest.mark.parametrize("score", [math.nan, -math.inf])
def test_every_plan_scoring_nan_or_minus_inf_still_acts(optimizer: str, score: float) -> None:
    # NaN: a diverging model; -inf: a bool spec every plan violates. Both once failed an assert.
    def flat(trace: torch.Tensor) -> torch.Tensor:
        return torch.full(trace.shape[:1], score)

    mpc = MPCPlanner(integrator, flat, -1.0, 1.0, PlanConfig(horizon=3, iterations=2, samples=8,
                     optimizer=optimizer), seed=0)
    action = mpc.act(np.array([0.0]))
    assert action.shape == (1,) and -1 <= action[0] <= 1
    assert mpc.last_plan is not None and mpc.last_plan.robustness == -math.inf


def test_an_action_map_runs_once_a_generation_and_plans_as_mapping_inside_dynamics() -> None:
    def snap(a: torch.Tensor) -> torch.Tensor:  # CartPole's map: the env pushes +-1
        return torch.where(a > 0, 1.0, -1.0).to(a.dtype)

    mapped_shapes: list[tuple[int, ...]] = []

    def counted_snap(a: torch.Tensor) -> torch.Tensor:
        mapped_shapes.append(tuple(a.shape))
        return snap(a)

    inside = MPCPlanner(lambda s, a: integrator(s, snap(a)), track_target, -1.0, 1.0,
                        PlanConfig(horizon=6, iterations=3, samples=32), seed=4)
    outside = MPCPlanner(integrator, track_target, -1.0, 1.0, PlanConfig(horizon=6, iterations=3,
                         samples=32), seed=4, action_map=counted_snap)
    for x in (0.0, 0.4, 2.0):
        assert np.array_equal(inside.act(np.array([x])), outside.act(np.array([x])))
        assert inside.last_plan is not None and outside.last_plan is not None
        assert np.array_equal(inside.last_plan.trajectory, outside.last_plan.trajectory)
        assert np.array_equal(inside.last_plan.actions, outside.last_plan.actions)
    assert mapped_shapes == [(6, 32, 1)] * 9


def test_the_kept_plan_is_not_overwritten_by_later_steps() -> None:
    mpc = planner()
    mpc.act(np.array([0.0]))
    assert mpc.last_plan is not None
    first = mpc.last_plan
    kept = first.trajectory.copy()
    mpc.act(np.array([0.5]))
    assert np.array_equal(first.trajectory, kept)
