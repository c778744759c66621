"""The planner factory: a task's adapter, a model and the `[plan]` settings -> an MPC planner.

What goes in: a task adapter, a trained dynamics model (`predict(state, action)`), the
`PlanConfig` (`[plan]`, `[plan.options]`) and the episode's offset (its planner seed is
`plan.plan_seed + offset`); the objective, compiled once per process (`plan_objective`).
What comes out: `make_planner(...)` -> an `mbrl.planner.MPCPlanner` built from the one config
object, fed the applied action (`adapter.model_action`, mapped once a generation), scored by
the objective; `plan_objective(adapter, spec)` -> the spec compiled for torch over the
predicted trace's signals (`adapter.signals`); `RandomPlanner`, the uniform random baseline
of `mbrl evaluate --policy random`, which needs no model.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from mbrl.config import PlanConfig
from mbrl.envs import TaskAdapter
from mbrl.episode import Planner
from mbrl.spec import compile_spec, load_spec


def plan_objective(adapter: TaskAdapter, spec: Any, *, smooth: float = 0.0,
                   score_current: bool = True) -> Callable[[Any], Any]:
    """What the planner maximises (`plan.smooth`, `plan.score_current`): `spec` compiled for
    torch, over the signals of a batch of predicted traces `(N, H + 1, S)` (the executed
    history before them with `plan.history`)."""
    kernel = compile_spec(spec, "torch", smooth)

    # trace[:, 0] is the current state: already fixed, so with `score_current=False` the
    # fitness ranks plans by what they can still change
    first = 0 if score_current else 1

    def objective(trace: Any) -> Any:
        return kernel(adapter.signals(trace[:, first:]))

    return objective


def make_planner(adapter: TaskAdapter, model: Any, plan: PlanConfig, seed: int,
                 objective: Callable[[Any], Any] | None = None) -> Planner:
    """The paper's MPC: the model fed the applied action, scored by `objective` (default: the
    plan's spec, read and compiled now, `plan_objective`); `seed` is the episode's offset."""
    from mbrl.planner import MPCPlanner

    if objective is None:
        objective = plan_objective(adapter, load_spec(adapter, plan.spec), smooth=plan.smooth,
                                   score_current=plan.score_current)

    # The applied action (clipped, or a Discrete action's point) is elementwise, so it is
    # mapped once a generation (`action_map`) rather than once a step of the rollout.
    if plan.particles == 0:  # as many as the model's members (an ensemble), else one
        from dataclasses import replace

        plan = replace(plan, particles=int(getattr(model, "members", 1)))
    planner: Planner = MPCPlanner(model.predict, objective, adapter.action_low,
                                  adapter.action_high, plan, seed=plan.plan_seed + seed,
                                  action_map=adapter.model_action)
    return planner


class RandomPlanner:
    """The built-in baseline (`mbrl evaluate --policy random`): a uniform sample of the
    planner's action box at every step (`adapter.random_action`, Algorithm 1's random
    controller), its generator reseeded with `seed` at each `reset`, so an episode depends only
    on its seeds, as an MPC episode does."""

    def __init__(self, adapter: TaskAdapter, seed: int) -> None:
        self.adapter, self.seed = adapter, seed
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def act(self, state: np.ndarray, history: np.ndarray | None = None) -> np.ndarray:
        del state, history
        return self.adapter.random_action(self.rng)


POLICIES = ("mpc", "random")
"""what drives an evaluation's episodes: the planner over the trained model, or the uniform
random baseline (no model)"""


__all__ = ["POLICIES", "RandomPlanner", "make_planner", "plan_objective"]
