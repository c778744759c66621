"""Parking (Kapoor et al., Sec. IV-D): highway-env's `parking-v0` as the paper ran it.

What goes in: a Box(2) action in [-1, 1] (acceleration, steering), as `parking-v0` takes it.
What comes out: the env `stlc/Parking-v0` and the adapter `ParkingAdapter`. The model state is
`observation` (6) + `desired_goal` (6), each `[x, y, vx, vy, cos h, sin h]` divided by
`[100, 100, 5, 5, 1, 1]` (so the spec's 0.02 is 2 m); `achieved_goal` is the same vector as
`observation` and is left out.

`stlc/Parking-v0` is `parking-v0` with two changes, neither of which changes a number:
- the paper-era configuration. Since highway-env 1.6 `duration` counts seconds (`time` grows by
  1 / policy_frequency = 0.2 s per step) and walls were added; the paper (2022) ran 100 steps
  without walls, so `config={"duration": 20, "add_walls": False}` and `max_episode_steps=100`
  (registered in `mbrl/registration.py`, the one home of the ids and their settings);
- `KinematicsGoalObservation` built with numpy instead of a one-row pandas DataFrame. The env
  computes that observation five times per step (observation, reward, termination, info), so
  pandas dominated the step time. `FastKinematicsGoalObservation` computes the same float64
  values with the same operations; `tests/mbrl/test_tasks_extra.py` checks it equals the stock
  one bit for bit on random rollouts.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np
from highway_env.envs.common.observation import KinematicsGoalObservation
from highway_env.envs.parking_env import ParkingEnv
from highway_env.vehicle.kinematics import Vehicle

from mbrl.envs.base import TaskAdapter

# Each feature as `to_dict` computes it (`Vehicle.to_dict` / `RoadObject.to_dict`): velocity is
# `speed * direction`, and a goal `Landmark` has zero velocity.
_FEATURES: dict[str, Callable[[Any, bool], float]] = {
    "x": lambda o, moving: o.position[0],
    "y": lambda o, moving: o.position[1],
    "vx": lambda o, moving: o.velocity[0] if moving else 0.0,
    "vy": lambda o, moving: o.velocity[1] if moving else 0.0,
    "heading": lambda o, moving: o.heading,
    "cos_h": lambda o, moving: o.direction[0] if moving else np.cos(o.heading),
    "sin_h": lambda o, moving: o.direction[1] if moving else np.sin(o.heading),
}


class FastKinematicsGoalObservation(KinematicsGoalObservation):
    """`KinematicsGoalObservation` without pandas; other features fall back to the stock code."""

    def observe(self) -> dict[str, np.ndarray]:
        vehicle = self.observer_vehicle
        if not vehicle or not all(f in _FEATURES for f in self.features):
            return super().observe()  # type: ignore[no-any-return]
        goal = vehicle.goal
        obs = np.array([_FEATURES[f](vehicle, True) for f in self.features], dtype=np.float64)
        # The goal `Landmark` goes through `RoadObject.to_dict` (no velocity), a car through
        # `Vehicle.to_dict`.
        goal_moving = isinstance(goal, Vehicle)
        desired = np.array([_FEATURES[f](goal, goal_moving) for f in self.features],
                           dtype=np.float64)
        scaled = obs / self.scales
        return OrderedDict([
            ("observation", scaled),
            ("achieved_goal", scaled.copy()),
            ("desired_goal", desired / self.scales),
        ])


class FastParkingEnv(ParkingEnv):
    """`ParkingEnv` whose goal observations are computed by `FastKinematicsGoalObservation`."""

    def define_spaces(self) -> None:
        super().define_spaces()
        config = self.config["observation"]
        if config["type"] == "KinematicsGoal":  # another configured type is kept as it is
            self.observation_type = FastKinematicsGoalObservation(self, **config)
            self.observation_space = self.observation_type.space()
        self.observation_type_parking = FastKinematicsGoalObservation(
            self, **self.PARKING_OBS["observation"])




class ParkingAdapter(TaskAdapter):
    """Park in the goal slot; success is highway-env's `is_success` (position and heading).

    What differs from the generic adapter: only `not_model_inputs` (the schema's env is
    `stlc/Parking-v0`, its `observation_keys` the paper's 12-dim state).
    """

    name = "parking"
    # the paper's spec; specs/parking.stl also holds refined ones: `park_heading` is
    # `is_success` itself (plan it with --no-score-current, docs/results.md)
    spec_name = "park"
    # A goal slot never moves: its velocity entries are always exactly zero.
    not_model_inputs = ("desired_goal[2]", "desired_goal[3]")
