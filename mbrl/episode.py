"""The episode loop: one closed-loop episode of a planner on the real env.

What goes in: a task adapter, a planner (`reset()`, `act(state, history) -> action`), the numpy
kernel that scores the executed trajectory, and the episode's seed (`env.reset(seed=seed)`).
What comes out: one `EpisodeResult`: the executed states and actions, the vanilla reward, the
kernel's robustness of the executed trajectory at t = 0 (on the steps that ran, the terminal
state included: nothing is invented after an early end), the env's own success (the schema's
`success` key, else the adapter's), whether the env ended it early, wall time and CPU time.
Nothing here knows how the planner was built (`mbrl.planning`) or where the episode runs
(`mbrl.workers`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from mbrl.envs import TaskAdapter
from mbrl.envs.base import env_code
from mbrl.spec import Kernel


class Planner(Protocol):
    def reset(self) -> None: ...
    def act(self, state: np.ndarray, history: np.ndarray | None = None) -> np.ndarray: ...


@dataclass
class EpisodeResult:
    seed: int
    steps: int
    reward: float
    robustness: float
    success: bool | None
    seconds: float
    states: np.ndarray = field(repr=False)
    """(T + 1, S) executed states, the initial one first"""
    actions: np.ndarray = field(repr=False)
    """(T, A) executed planner actions"""
    cpu_seconds: float = 0.0
    """the CPU time of the process that ran the episode (`time.process_time`): with one torch
    thread, the time on one core, which a loaded box does not inflate as it does `seconds`"""
    terminated: bool = False
    """the env ended the episode (`terminated`) before its time limit and the step cap"""
    claims_every_step: bool = False
    """the spec demands something of every step (a top-level `always`, alone or in an `and`)"""

    @property
    def failed_early(self) -> bool:
        """The env ended the episode early, and its own success says that was a failure."""
        return self.terminated and self.success is False

    @property
    def satisfied(self) -> bool:
        """ρ > 0; but not for a spec that demands every step (`always ...`) when the env ended
        the episode early as a failure: the steps it demands never ran (docs/own-task.md)."""
        return self.robustness > 0 and not (self.claims_every_step and self.failed_early)

    def row(self) -> dict[str, Any]:
        return {"seed": self.seed, "steps": self.steps, "reward": self.reward,
                "robustness": self.robustness, "satisfied": self.satisfied,
                "success": self.success, "terminated": self.terminated,
                "seconds": round(self.seconds, 3),
                "seconds_per_step": round(self.seconds / max(self.steps, 1), 4),
                "cpu_seconds": round(self.cpu_seconds, 3),
                "cpu_seconds_per_step": round(self.cpu_seconds / max(self.steps, 1), 5)}


def run_episode(adapter: TaskAdapter, planner: Planner, kernel: Kernel, seed: int, *,
                max_steps: int = 0, history: bool = False,
                on_step: Callable[[], None] | None = None) -> EpisodeResult:
    """One closed-loop episode from `env.reset(seed=seed)` until the env ends it."""
    env = adapter.make_env(seed)
    started, cpu_started = time.perf_counter(), time.process_time()
    try:
        with env_code(adapter.env_id, "reset"):
            obs, info = env.reset(seed=seed)
        planner.reset()
        states = [adapter.state_from_obs(obs)]
        actions: list[np.ndarray] = []
        reward = 0.0
        terminated = False
        while not max_steps or len(actions) < max_steps:
            past = np.stack(states[:-1]) if history and len(states) > 1 else None
            action = np.asarray(planner.act(states[-1], past), dtype=np.float32)
            env_action = adapter.env_action(action)
            with env_code(adapter.env_id, "step"):
                obs, r, terminated, truncated, info = env.step(env_action)
            reward += float(r)
            states.append(adapter.state_from_obs(obs))
            actions.append(action)
            if on_step is not None:
                on_step()
            if terminated or truncated:
                terminated = bool(terminated)  # truncated alone: the time limit, not an end
                break
    finally:
        with env_code(adapter.env_id, "close"):
            env.close()
    seconds, cpu_seconds = time.perf_counter() - started, time.process_time() - cpu_started
    trajectory = np.stack(states)
    rho = float(kernel(adapter.signals(trajectory.astype(np.float64))))
    return EpisodeResult(seed, len(actions), reward, rho,
                         adapter.episode_success(info, trajectory), seconds, trajectory,
                         np.stack(actions).reshape(len(actions), -1), cpu_seconds,
                         bool(terminated), claims_every_step(getattr(kernel, "spec", None)))


def claims_every_step(spec: Any) -> bool:
    """Whether `spec` demands something of every step of an episode: its formula is an
    `always` without an upper bound, alone or as a conjunct of top-level `and`s. Read off
    the checked spec's formula (`stlc.Spec.formula`) by the operator's keyword."""
    todo: list[Any] = [getattr(spec, "formula", None)]
    while todo:
        node = todo.pop()
        if type(node).__name__ == "And":
            todo += [node.left, node.right]
        elif type(node).__name__ == "Temporal" and node.op.keyword == "always":
            interval = node.interval
            if interval is None or interval.hi == float("inf"):
                return True
    return False


__all__ = ["EpisodeResult", "Planner", "claims_every_step", "run_episode"]
