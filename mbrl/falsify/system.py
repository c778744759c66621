"""The system under test: a batch of candidates in, the real simulated state trajectories out.

What goes in: a task adapter (its env, made from the schema), the decoded candidates of
`mbrl.falsify.space` (input signals `(B, T, A)` and parameters `{name: (B,)}`), the run's
seed, and for a closed loop a fixed controller.
What comes out: one `(T_i + 1, S_state)` float64 state trajectory per candidate, the initial
state first, in the adapter's state layout (`adapter.signals` maps it to the schema's columns).

**The falsification protocol**, what an env offers a falsifier (all of it optional; the
unwrapped env, `env.unwrapped`, is asked):

- `falsify_parameters`: `{name: (low, high)}`, the initial-state entries, env constants and
  disturbances a falsifier may choose. The step loop passes the chosen values to
  `env.reset(seed=seed, options={"falsify": {name: value}})`.
- `simulate_batch(actions, parameters) -> states`: a whole batch at once, `actions` a
  `(B, T, A)` float64 array of env actions (inside the action box), `parameters` `{name:
  (B,)}`; it returns `(B, T + 1, S_state)`, exactly what the step loop would record for each
  candidate after `reset(seed=...)`. Its presence says "this env can simulate a batch of input
  signals": a CMA-ES population is then one call. `BATCH_SIMULATORS` names such a function for
  an env whose class does not have the method (`env id -> "module:function"`, called as
  `function(env, actions, parameters)` with the unwrapped env first, as a method would be:
  `mbrl.falsify.simulators` holds the shipped ones).

Without `simulate_batch`, and always with a controller, candidates run one by one through the
ordinary Gymnasium loop (`StepLoop`): `reset(seed=seed)` (the same seed for every candidate,
so only the free things vary), then `env.step(adapter.env_action(a))` until the horizon or
the env ends the episode (a shorter trace).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any, Protocol

import numpy as np

from mbrl.envs import TaskAdapter
from mbrl.envs.base import env_code, raised_at
from mbrl.errors import EnvError

BATCH_SIMULATORS: dict[str, str] = {
    "stlc/AutoTrans-v0": "mbrl.falsify.simulators:autotrans",
}
"""env id -> `"module:function"`, `function(env, actions, parameters) -> states` (the unwrapped
env, then `simulate_batch`'s arguments), for an env whose class has no `simulate_batch` of
this signature; a new batch simulator is its function and one line here"""

Parameters = Mapping[str, np.ndarray]
BatchSimulator = Callable[[np.ndarray, Parameters], np.ndarray]


class Controller(Protocol):
    """A fixed closed-loop controller: `reset()` before an episode, `act(state) -> action`
    (a point of the planner's box, as `mbrl.episode.Planner`)."""

    def reset(self) -> None: ...
    def act(self, state: np.ndarray) -> np.ndarray: ...


def free_parameters(adapter: TaskAdapter) -> Mapping[str, Any]:
    """The env's `falsify_parameters` (empty when it declares none)."""
    env = adapter.make_env()
    try:
        declared = getattr(env.unwrapped, "falsify_parameters", None) or {}
        return dict(declared)
    finally:
        env.close()


def batch_simulator(adapter: TaskAdapter) -> BatchSimulator | None:
    """The env's batch simulator: `BATCH_SIMULATORS[env id]` bound to the unwrapped env,
    else the unwrapped env's `simulate_batch` (on an env kept open for the process), else
    None."""
    env = adapter.make_env()
    entry = BATCH_SIMULATORS.get(adapter.env_id)
    if entry is not None:
        module, attr = entry.split(":")
        function = getattr(importlib.import_module(module), attr)
        unwrapped = env.unwrapped
        return lambda actions, parameters: function(unwrapped, actions, parameters)
    method = getattr(env.unwrapped, "simulate_batch", None)
    if method is None:
        env.close()
        return None
    simulate: BatchSimulator = method
    return simulate


class BatchLoop:
    """Candidates simulated as one batch by the env's `simulate_batch`."""

    batched = True

    def __init__(self, simulate: BatchSimulator) -> None:
        self._simulate = simulate

    def run(self, actions: np.ndarray | None, parameters: Parameters,
            seed: int) -> list[np.ndarray]:
        del seed  # a batch simulator is deterministic in its inputs
        assert actions is not None  # a controller always takes the step loop
        states = np.asarray(self._simulate(actions, parameters), dtype=np.float64)
        if states.ndim != 3 or states.shape[:2] != (actions.shape[0], actions.shape[1] + 1):
            raise RuntimeError(f"simulate_batch returned shape {states.shape} for "
                               f"{actions.shape[0]} candidates of {actions.shape[1]} steps; "
                               "expected (B, T + 1, S_state)")
        return list(states)


class StepLoop:
    """Candidates one by one through `env.reset` / `env.step` (one env, kept open)."""

    batched = False

    def __init__(self, adapter: TaskAdapter, steps: int,
                 controller: Controller | None = None) -> None:
        self.adapter, self.steps, self.controller = adapter, steps, controller
        self._env: Any = None

    def run(self, actions: np.ndarray | None, parameters: Parameters,
            seed: int) -> list[np.ndarray]:
        count = len(actions) if actions is not None else len(next(iter(parameters.values())))
        return [self._one(None if actions is None else actions[i],
                          {k: float(v[i]) for k, v in parameters.items()}, seed)
                for i in range(count)]

    def _one(self, actions: np.ndarray | None, parameters: dict[str, float],
             seed: int) -> np.ndarray:
        adapter = self.adapter
        if self._env is None:
            self._env = adapter.make_env(seed)
        env = self._env
        options = {"falsify": parameters} if parameters else None
        with env_code(adapter.env_id, "reset"):
            obs, _ = env.reset(seed=seed, options=options)
        states = [adapter.state_from_obs(obs)]
        if self.controller is not None:
            self.controller.reset()
        for t in range(self.steps):
            if actions is not None:
                action = actions[t]
            else:
                assert self.controller is not None
                action = np.asarray(self.controller.act(states[-1]), dtype=np.float64)
            env_action = adapter.env_action(np.asarray(action, dtype=np.float32))
            with env_code(adapter.env_id, "step"):
                obs, _, terminated, truncated, _ = env.step(env_action)
            states.append(adapter.state_from_obs(obs))
            if terminated or truncated:
                break
        return np.stack(states).astype(np.float64)

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None


class FunctionController:
    """`module:function` as a controller: `function(state) -> action`, stateless."""

    def __init__(self, function: Callable[[np.ndarray], Any], name: str = "") -> None:
        self._function = function
        self._name = name or getattr(function, "__qualname__", "the controller")

    def reset(self) -> None:
        pass

    def act(self, state: np.ndarray) -> np.ndarray:
        """The function's action; whatever it raises (or returns that is not numbers) is
        `EnvError` naming it and the line that raised (exit 2)."""
        try:
            return np.asarray(self._function(state), dtype=np.float64)
        except (MemoryError, EnvError):
            raise
        except Exception as exc:
            raise EnvError(f"--controller `{self._name}` raised {type(exc).__name__}"
                           f"{raised_at(exc)}: {exc}") from exc


__all__ = ["BATCH_SIMULATORS", "BatchLoop", "Controller", "FunctionController", "StepLoop",
           "batch_simulator", "free_parameters"]
