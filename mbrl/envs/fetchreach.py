"""FetchReach (Kapoor et al., Sec. IV-E): gymnasium-robotics' `FetchReach-v4` on mujoco.

What goes in: `FetchReach-v4` (gymnasium-robotics 1.4.2, mujoco pinned to 3.11.0 by the `envs`
extra; 3.12+ breaks `set_joint_qpos`). 50 steps of dt = 20 substeps x 2 ms = 0.04 s; Box(4)
actions, of which the fourth (gripper) is ignored because FetchReach blocks the gripper.
What comes out: an adapter whose state is the paper's 16 numbers, `observation` (10: gripper
position, the two finger joints, the gripper displacement per step, the finger velocities per
step) + `achieved_goal` (3, the gripper position again) + `desired_goal` (3). The planner
searches only the three effective dimensions (dx, dy, dz), and the env receives a zero fourth;
success is the env's `info["is_success"]` (distance < 0.05 m) at the last step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mbrl.envs.base import TaskAdapter
from mbrl.extras import require


class FetchReachAdapter(TaskAdapter):
    name = "fetchreach"
    # the paper's spec; specs/fetchreach.stl also holds `reach_and_stay` (plan it with
    # --horizon 1: on a finite trace `eventually always` is its last step, docs/results.md)
    spec_name = "reach"

    def _make_env(self) -> Any:
        # gymnasium-robotics registers the Fetch envs on import; mujoco simulates them
        require("mujoco", extra="envs", by="the `fetchreach` task")
        require("gymnasium_robotics", extra="envs", by="the `fetchreach` task")
        return super()._make_env()

    def _action_box(self) -> tuple[np.ndarray, np.ndarray]:
        low, high = super()._action_box()
        return low[:3], high[:3]  # the gripper dimension does nothing in FetchReach

    def env_action(self, action: np.ndarray) -> np.ndarray:
        moved = super().env_action(np.asarray(action, dtype=np.float32).reshape(-1)[:3])
        return np.concatenate([moved, np.zeros(1, dtype=np.float32)])

