"""Adaptive cruise control (Kapoor et al., Sec. IV-C) on highway-env: `stlc/ACC-v0`.

What goes in: a Box(1) action in [-1, 1], the ego car's longitudinal acceleration scaled to
[-5, 5] m/s^2 (highway-env's `ContinuousAction`, longitudinal only).
What comes out: a Box(6) observation `(x_ego, v_ego, a_ego, d_rel, v_rel, a_rel)` in the order of
`specs/acc.schema.toml`; `terminated` on a collision (`info["crashed"]`), `truncated` after
`duration` seconds.

The scene is built from highway-env's own parts: one straight `StraightLane` road, two
kinematic `Vehicle`s, and `Road.step`'s polygon collision check. The lead ("ado") car follows an
erratic piecewise-constant acceleration schedule drawn from the env's `np_random` (so `reset(seed=)`
fixes the whole episode); it brakes harder than it accelerates and prefers hard braking when the
ego car is close, to provoke a crash. The simulation runs at the policy frequency (one
integration step per action), which is what makes this env fast.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.envs.common.action import ContinuousAction
from highway_env.envs.common.observation import ObservationType
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.graphics import VehicleGraphics
from highway_env.vehicle.kinematics import Vehicle

from mbrl.envs.base import TaskAdapter

# Lead-car behaviour, one constant-acceleration segment at a time:
# (name, probability, acceleration range [m/s^2], duration range [s]). The speed change per
# segment averages about zero, so the lead car wanders over its speed range instead of drifting
# to one end; hard braking comes in short bursts (brake checks).
_LEAD_MODES: tuple[tuple[str, float, tuple[float, float], tuple[float, float]], ...] = (
    ("accelerate", 0.35, (0.5, 3.0), (1.0, 3.0)),
    ("cruise", 0.20, (0.0, 0.0), (0.5, 2.0)),
    ("brake", 0.30, (-2.5, -0.5), (1.0, 3.0)),
    ("hard_brake", 0.15, (-5.0, -3.5), (0.5, 1.0)),
)
# Below this gap (m) the lead car is twice as likely to start a hard-braking segment.
_PROVOKE_GAP = 25.0


class AccObservation(ObservationType):
    """The six ACC signals read straight from the two vehicles (no pandas)."""

    def __init__(self, env: AccEnv, **kwargs: Any) -> None:
        super().__init__(env)
        self.acc_env = env

    def space(self) -> spaces.Box:
        return spaces.Box(-np.inf, np.inf, shape=(6,), dtype=np.float64)

    def observe(self) -> np.ndarray:
        env = self.acc_env
        ego, lead = env.vehicle, env.lead
        if ego is None or lead is None:
            return np.zeros(6)
        return np.array([
            ego.position[0],
            ego.speed,
            ego.action["acceleration"],
            lead.position[0] - ego.position[0],
            lead.speed - ego.speed,
            env.a_rel,
        ], dtype=np.float64)


class AccEnv(AbstractEnv):
    """One lane, an ego car under longitudinal control, an erratic lead car ahead of it.

    `d_rel` is centre to centre along the lane, so the cars touch at `Vehicle.LENGTH` = 5 m.
    The vanilla reward is 1 for every step with 15 < d_rel < 50 m (the spec's band) and
    `collision_reward` on a crash; the paper reports no vanilla reward for this task.
    """

    lead: Vehicle | None
    a_rel: float

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        config: dict[str, Any] = super().default_config()
        config.update({
            "simulation_frequency": 10,  # = policy frequency: one integration step per action
            "policy_frequency": 10,
            "duration": 20.0,  # [s]; 200 steps
            "acceleration_range": (-5.0, 5.0),  # ego [m/s^2]
            "ego_speed": (20.0, 30.0),  # [m/s], uniform at reset
            "initial_gap": (10.0, 70.0),  # [m], uniform at reset
            "initial_relative_speed": (-5.0, 5.0),  # lead minus ego [m/s]
            "lead_speed_range": (10.0, 35.0),  # the lead car stops changing speed outside it
            "collision_reward": -10.0,
            "screen_width": 800,
            "screen_height": 150,
            "centering_position": [0.3, 0.5],
            "scaling": 7.0,
        })
        return config

    def __init__(self, config: dict[str, Any] | None = None,
                 render_mode: str | None = None) -> None:
        self.lead = None
        self.a_rel = 0.0
        self._lead_accel = 0.0
        self._lead_steps_left = 0
        super().__init__(config, render_mode)

    def define_spaces(self) -> None:
        self.observation_type = AccObservation(self)
        self.action_type = ContinuousAction(
            self, acceleration_range=tuple(self.config["acceleration_range"]),
            longitudinal=True, lateral=False, speed_range=(0.0, Vehicle.MAX_SPEED),
        )
        self.observation_space = self.observation_type.space()
        self.action_space = self.action_type.space()

    def _reset(self) -> None:
        rng = self.np_random
        net = RoadNetwork.straight_road_network(lanes=1, length=10_000.0, speed_limit=40.0)
        self.road = Road(network=net, np_random=rng,
                         record_history=self.config["show_trajectories"])
        lane = self.road.network.get_lane(("0", "1", 0))
        v_ego = float(rng.uniform(*self.config["ego_speed"]))
        gap = float(rng.uniform(*self.config["initial_gap"]))
        v_lead = v_ego + float(rng.uniform(*self.config["initial_relative_speed"]))
        x0 = 50.0
        ego = self.action_type.vehicle_class(self.road, lane.position(x0, 0), 0.0, v_ego)
        ego.color = VehicleGraphics.EGO_COLOR
        lead = Vehicle(self.road, lane.position(x0 + gap, 0), 0.0, v_lead)
        self.road.vehicles = [ego, lead]
        self.vehicle = ego
        self.lead = lead
        self.a_rel = 0.0
        self._lead_accel = 0.0
        self._lead_steps_left = 0

    def _drive_lead(self) -> None:
        """Pick the lead car's acceleration for this step (a new segment when one runs out)."""
        assert self.lead is not None and self.vehicle is not None
        rng = self.np_random
        if self._lead_steps_left <= 0:
            probs = np.array([mode[1] for mode in _LEAD_MODES])
            if self.lead.position[0] - self.vehicle.position[0] < _PROVOKE_GAP:
                probs[-1] *= 2.0
            mode = int(rng.choice(len(_LEAD_MODES), p=probs / probs.sum()))
            _, _, accel_range, seconds_range = _LEAD_MODES[mode]
            self._lead_accel = float(rng.uniform(*accel_range))
            seconds = float(rng.uniform(*seconds_range))
            self._lead_steps_left = max(1, round(seconds * self.config["policy_frequency"]))
        self._lead_steps_left -= 1
        accel = self._lead_accel
        v_lo, v_hi = self.config["lead_speed_range"]
        if (self.lead.speed >= v_hi and accel > 0) or (self.lead.speed <= v_lo and accel < 0):
            accel = 0.0
        self.lead.act({"acceleration": accel, "steering": 0.0})

    def _v_rel(self) -> float:
        assert self.lead is not None and self.vehicle is not None
        return float(self.lead.speed - self.vehicle.speed)

    def _simulate(self, action: Any = None) -> None:
        before = self._v_rel()
        self._drive_lead()
        super()._simulate(action)
        self.a_rel = self._v_rel() - before

    def _reward(self, action: Any) -> float:
        assert self.vehicle is not None and self.lead is not None
        if self.vehicle.crashed:
            return float(self.config["collision_reward"])
        gap = self.lead.position[0] - self.vehicle.position[0]
        return 1.0 if 15.0 < gap < 50.0 else 0.0

    def _is_terminated(self) -> bool:
        return bool(self.vehicle is not None and self.vehicle.crashed)

    def _is_truncated(self) -> bool:
        return bool(self.time >= self.config["duration"] - 1e-9)




class AccAdapter(TaskAdapter):
    """Follow the lead car; success is an episode without a crash.

    The ego position `x_ego` grows without bound over an episode, so the dynamics model does not
    see it as an input (it still predicts its delta, which depends only on the speed).
    """

    name = "acc"
    not_model_inputs = ("obs[0]",)

    def success(self, info: dict[str, Any], states: np.ndarray) -> bool:
        del states
        return not bool(info.get("crashed", False))
