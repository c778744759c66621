"""MountainCarContinuous-v0: the env's own Box(1) action is the planner's box.

What goes in: gymnasium's `MountainCarContinuous-v0` (999 steps; +100 on reaching x >= 0.45,
minus 0.1 a^2 per step; "solved" is an average return of 90).
What comes out: an adapter whose success is the env's goal (x >= 0.45); note the spec's
`x > 0.4` is looser, so positive robustness does not imply the reward.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mbrl.envs.base import TaskAdapter

GOAL_X = 0.45


class MountainCarAdapter(TaskAdapter):
    name = "mountaincar"

    def success(self, info: dict[str, Any], states: np.ndarray) -> bool:
        del info
        return bool(np.any(self.signal(states, "x") >= GOAL_X))
