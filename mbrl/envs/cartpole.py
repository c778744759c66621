"""CartPole-v0: the planner's continuous a in [-1, 1] becomes push-right iff a > 0.

What goes in: gymnasium's `CartPole-v0` (200 steps, +1 reward per step, Discrete(2) actions).
What comes out: an adapter whose model is fed the sign-mapped action (+1 push right, -1 push
left), which is exactly what the env applies, so the model never sees an action it cannot learn
from (a = 0.3 and a = 1 are the same push).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from mbrl.envs.base import TaskAdapter

THETA_LIMIT = 12 * 2 * math.pi / 360  # gymnasium's termination angle
X_LIMIT = 2.4


class CartPoleAdapter(TaskAdapter):
    name = "cartpole"
    env_id = "CartPole-v0"

    def _make_env(self) -> Any:
        import gymnasium  # noqa: F401  (first: its import installs a filter that beats ours)

        with warnings.catch_warnings():  # v0 is the paper's env (200 steps), on purpose
            warnings.filterwarnings("ignore", message=".*CartPole-v0 is out of date.*")
            return super()._make_env()

    def _action_box(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([-1.0]), np.array([1.0])

    def env_action(self, action: np.ndarray) -> int:
        return int(np.asarray(action).reshape(-1)[0] > 0)

    def model_action(self, action: Any) -> Any:
        if isinstance(action, np.ndarray):
            return np.where(action > 0, 1.0, -1.0).astype(action.dtype)
        import torch

        return torch.where(action > 0, 1.0, -1.0).to(action.dtype)

    def success(self, info: dict[str, Any], states: np.ndarray) -> bool:
        """Balanced for the whole time limit without leaving the track."""
        del info
        steps = len(states) - 1
        x, theta = self.signal(states, "x"), self.signal(states, "theta")
        return bool(steps >= (self.time_limit or 200)
                    and np.all(np.abs(x) <= X_LIMIT) and np.all(np.abs(theta) <= THETA_LIMIT))
