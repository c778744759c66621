"""CartPole-v0: the generic adapter, with the paper's success and a quiet `make`.

What goes in: gymnasium's `CartPole-v0` (200 steps, +1 reward per step, Discrete(2) actions).
What comes out: the generic Discrete(2) mapping (`mbrl.envs.spaces.ActionMap`): the planner's
a in [-1, 1] pushes right iff a > 0, and the model is fed +1 / -1, exactly what the env
applies. What differs, and is why this class exists: success is "balanced for the whole time
limit without leaving the track" (the env has no `is_success`), and `CartPole-v0` is made on
purpose (the paper's 200-step env) without Gymnasium's out-of-date warning.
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

    def _make_env(self) -> Any:
        import gymnasium  # noqa: F401  (first: its import installs a filter that beats ours)

        with warnings.catch_warnings():  # v0 is the paper's env (200 steps), on purpose
            warnings.filterwarnings("ignore", message=".*CartPole-v0 is out of date.*")
            return super()._make_env()

    def success(self, info: dict[str, Any], states: np.ndarray) -> bool:
        """Balanced for the whole time limit without leaving the track."""
        del info
        steps = len(states) - 1
        x, theta = self.signal(states, "x"), self.signal(states, "theta")
        return bool(steps >= (self.time_limit or 200)
                    and np.all(np.abs(x) <= X_LIMIT) and np.all(np.abs(theta) <= THETA_LIMIT))
