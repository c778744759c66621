"""The refined (not the paper's) specs of FetchReach and Parking, and what they rely on.

- `reach_and_stay` (FetchReach): on a predicted trace its robustness is the box margin at the
  last predicted step only (why it needs `--horizon 1`, docs/results.md), and a positive value
  implies the env's own success.
- `park_heading` (Parking): highway-env's `is_success` written as a spec, so a positive
  robustness is the env's success, heading included; its `aligned` conjunct changes no verdict
  but keeps a reversed car from being a local optimum of the planner.
- The parking schema's units read right in an explanation (`0.0317 hm`, not `0.0317 100 m`).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

import stlc
from mbrl.envs import get_adapter
from mbrl.evaluate import load_spec, plan_objective
from stlc.explain import render_text_explanation


def _columns(adapter, states: np.ndarray) -> dict[str, np.ndarray]:  # type: ignore[no-untyped-def]
    signals = adapter.signals(states)
    return {name: signals[..., i] for i, name in enumerate(adapter.schema.names)}


# -- FetchReach `reach_and_stay` -----------------------------------------------------------------
def _box_margin(adapter, states: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    c = _columns(adapter, states)
    gaps = [np.abs(c[g] - c[p]) for g, p in (("xg", "x"), ("yg", "y"), ("zg", "z"))]
    margin: np.ndarray = 0.02 - np.max(gaps, axis=0)
    return margin


def test_reach_and_stay_on_a_prediction_is_the_last_steps_margin() -> None:
    adapter = get_adapter("fetchreach")
    objective = plan_objective(adapter, load_spec(adapter, "reach_and_stay"))
    rng = np.random.default_rng(0)
    # planner-shaped traces (N, H + 1, S) around the goal: some steps in the 2 cm box, some out
    states = rng.normal(0.0, 0.03, size=(64, 11, adapter.state_dim))
    value = objective(torch.as_tensor(states, dtype=torch.float64)).numpy()
    margins = _box_margin(adapter, states)
    np.testing.assert_allclose(value, margins[:, -1], rtol=1e-12)
    # ... so a plan that sits in the box for all steps but the last loses to one that only
    # touches it at the last step: the objective is a terminal cost
    stay = np.zeros((1, 11, adapter.state_dim))
    stay[0, -1, adapter.schema.names.index("x")] = 0.03
    touch = np.zeros((1, 11, adapter.state_dim))
    touch[0, :-1, adapter.schema.names.index("x")] = 0.2
    both = torch.as_tensor(np.concatenate([stay, touch]))
    assert objective(both).tolist() == pytest.approx([-0.01, 0.02])


def test_reach_and_stay_satisfied_implies_the_envs_success() -> None:
    pytest.importorskip("gymnasium_robotics")
    adapter = get_adapter("fetchreach")
    env = adapter.make_env(0)
    threshold = env.unwrapped.distance_threshold
    kernel = stlc.compile(load_spec(adapter, "reach_and_stay"), backend="numpy")
    rng = np.random.default_rng(1)
    states = rng.uniform(-0.03, 0.03, size=(2000, 1, adapter.state_dim))
    rho = np.asarray(kernel(adapter.signals(states)))
    c = _columns(adapter, states[:, 0])
    distance = np.sqrt(sum((c[g] - c[p]) ** 2 for g, p in (("xg", "x"), ("yg", "y"),
                                                             ("zg", "z"))))
    assert (rho > 0).sum() > 50  # the sample reaches into the box
    assert np.all(distance[rho > 0] < threshold)


# -- Parking `park_heading` ----------------------------------------------------------------------
def test_park_heading_holds_exactly_where_is_success_does() -> None:
    pytest.importorskip("highway_env")
    adapter = get_adapter("parking")
    env = adapter.make_env(0)
    env.reset(seed=0)
    is_success = env.unwrapped._is_success
    kernel = stlc.compile(load_spec(adapter, "park_heading"), backend="numpy")
    rng = np.random.default_rng(2)
    names = adapter.schema.names
    agree = 0
    for _ in range(400):
        goal_heading = rng.choice([-np.pi / 2, np.pi / 2])
        heading = goal_heading + rng.normal(0.0, 0.5)
        car = np.array([rng.normal(0, 0.01), rng.normal(0, 0.03), 0.0, 0.0,
                        np.cos(heading), np.sin(heading)])
        goal = np.array([0.0, 0.0, 0.0, 0.0, np.cos(goal_heading), np.sin(goal_heading)])
        goal[:2] = rng.uniform(-0.2, 0.2, size=2)
        car[:2] += goal[:2]
        columns = {"x": car[0], "y": car[1], "vx": car[2], "vy": car[3], "cos_h": car[4],
                   "sin_h": car[5], "xg": goal[0], "yg": goal[1], "cos_hg": goal[4],
                   "sin_hg": goal[5]}
        trace = np.array([[columns[n] for n in names]])
        rho = float(kernel(trace))
        success = bool(is_success(car, goal))
        if abs(rho) > 1e-9:  # away from the boundary, where float order could differ
            assert (rho > 0) == success, (columns, rho)
            agree += 1
    assert agree > 350


def test_the_heading_term_traps_a_reversed_car_and_aligned_does_not() -> None:
    # why park_heading has its `aligned` conjunct: for the slots' goal headings (+-90 deg) the
    # weighted distance's |dcos h| + |dsin h| grows when a reversed car turns either way, the
    # cosine of the heading error does not
    goal = -np.pi / 2
    for turn in (-0.3, -0.1, 0.1, 0.3):
        def gap(err: float) -> float:
            h = goal + err
            return float(abs(np.cos(goal) - np.cos(h)) + abs(np.sin(goal) - np.sin(h)))
        assert gap(np.pi + turn) > gap(np.pi)
        assert np.cos(np.pi + turn) > np.cos(np.pi)


def test_parking_units_read_right_in_an_explanation() -> None:
    adapter = get_adapter("parking")
    kernel = stlc.compile(load_spec(adapter, "park"), backend="numpy")
    names = adapter.schema.names
    trace = np.zeros((3, len(names)))
    trace[:, names.index("x")] = [0.0, 0.01, 0.0317]
    trace[:, names.index("xg")] = 0.1
    trace[:, names.index("y")] = -0.14
    trace[:, names.index("yg")] = -0.14
    text = render_text_explanation(kernel.explain(trace))
    assert "0.0317 hm" in text and "0.1 hm" in text
    assert "100 m" not in text
    units = {s.name: s.unit for s in adapter.schema.signals}
    assert units["vx"] == units["vy"] == ""  # 5 m/s has no name; the description says it
