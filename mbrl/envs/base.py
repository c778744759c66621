"""Task adapters: one gymnasium environment, its signal schema, and the maps between them.

What goes in: a task name whose schema (`specs/<name>.schema.toml`) and spec (`specs/<name>.stl`)
ship with stlc, and a subclass saying how to build the env and how its observation is laid out.
What comes out: a `TaskAdapter` that the whole MBRL pipeline talks to:

- `make_env(seed)` -> a gymnasium env (the caller resets it with `env.reset(seed=...)`);
- `state_from_obs(obs)` -> the flat model state, `(S_state,)` float32. A Box observation is the
  state itself; a dict observation is the concatenation of its `state_keys` in order (for Fetch:
  `observation` (10) + `achieved_goal` (3) + `desired_goal` (3), the paper's 16-dim state);
- `signals(states)` -> `(..., S_signals)` in schema order, for numpy arrays or torch tensors
  (plain indexing, so gradients flow). Every index comes from a signal's `source`, e.g.
  `desired_goal[2]`: no observation index is written anywhere else;
- `env_action(a)` / `model_action(a)`: the planner searches the continuous box
  `[action_low, action_high]`; `env_action` turns a point of it into what `env.step` takes,
  `model_action` into what the dynamics model is fed (the action the env really applied);
- `model_inputs`: a boolean mask over the state, False for entries the model must not see as
  inputs (an ever-growing position, say); it still predicts their deltas;
- `success(info, states)` -> the env's own notion of success for one finished episode, or None.

State entries are named like schema sources (`obs[3]`, `observation[0]`), so a subclass marks a
non-input entry by the same string the schema would use.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from stlc.diagnostics import Diagnostic, StlError
from stlc.schema import Schema, find_schema, shipped_specs_dir


class TaskAdapter:
    """Base class of every task; subclasses set the class attributes and override what differs.

    A subclass must set `name` (= the schema's name) and `env_id`; it sets `state_keys` when the
    observation is a dict, and overrides `env_action` / `model_action` when the env's action space
    is not the planner's box (CartPole's Discrete(2)).
    """

    name: ClassVar[str]
    env_id: ClassVar[str]
    env_kwargs: ClassVar[dict[str, Any]] = {}
    """Extra keyword arguments for `gymnasium.make` (e.g. highway-env's `config`)."""
    max_episode_steps: ClassVar[int | None] = None
    """Override the registered time limit; None keeps the env's own."""
    state_keys: ClassVar[tuple[tuple[str, int], ...] | None] = None
    """For dict observations: `(key, size)` blocks concatenated into the state, in order.
    None means a Box observation, read whole as `obs`."""
    not_model_inputs: ClassVar[tuple[str, ...]] = ()
    """State entries (named like sources: `obs[0]`) that are not fed to the dynamics model."""
    spec_name: ClassVar[str | None] = None
    """Which spec of `specs/<name>.stl` the task optimises; None means the file's only spec."""

    def __init__(self) -> None:
        path = find_schema(self.name)
        if path is None:
            raise StlError([Diagnostic(
                "E0402", f"no schema file for task `{self.name}`",
                help=f"add `{self.name}.schema.toml` to {shipped_specs_dir()}")])
        self.schema: Schema = Schema.load(path)
        self.schema_path: Path = path
        self.spec_path: Path = path.with_name(f"{self.name}.stl")

        probe = self._make_env()
        try:
            self.observation_space = probe.observation_space
            self.action_space = probe.action_space
            blocks = self.state_keys
            if blocks is None:
                shape = probe.observation_space.shape
                assert shape is not None and len(shape) == 1, "Box observations must be 1-D"
                blocks = (("obs", int(shape[0])),)
            self.blocks: tuple[tuple[str, int], ...] = blocks
            spec = getattr(probe, "spec", None)
            self.time_limit: int | None = getattr(spec, "max_episode_steps", None)
            low, high = self._action_box()
            self.action_low: np.ndarray = np.asarray(low, dtype=np.float32)
            self.action_high: np.ndarray = np.asarray(high, dtype=np.float32)
        finally:
            probe.close()

        self.state_labels: tuple[str, ...] = tuple(
            f"{key}[{i}]" for key, size in self.blocks for i in range(size))
        where = {label: i for i, label in enumerate(self.state_labels)}
        errors = []
        indices = []
        for sig in self.schema.signals:
            if sig.source is None:
                errors.append(f"signal `{sig.name}` has no `source`; the `{self.name}` adapter "
                              "needs one to read it")
            elif sig.source not in where:
                errors.append(f"signal `{sig.name}` reads `{sig.source}`, which is not in the "
                              f"`{self.name}` state ({self._layout()})")
            else:
                indices.append(where[sig.source])
        for label in self.not_model_inputs:
            if label not in where:
                errors.append(f"`not_model_inputs` names `{label}`, which is not in the state "
                              f"({self._layout()})")
        if errors:
            raise StlError([Diagnostic("E0401", f"invalid schema: {e}", path=str(path))
                            for e in errors])
        self.signal_index: np.ndarray = np.asarray(indices, dtype=np.int64)
        self.model_inputs: np.ndarray = np.array(
            [label not in self.not_model_inputs for label in self.state_labels])

    # -- sizes ---------------------------------------------------------------------------------
    @property
    def state_dim(self) -> int:
        return len(self.state_labels)

    @property
    def action_dim(self) -> int:
        return int(self.action_low.shape[0])

    @property
    def dt(self) -> float | None:
        return self.schema.dt

    def _layout(self) -> str:
        return ", ".join(f"{k}[0..{n - 1}]" for k, n in self.blocks)

    # -- the environment -----------------------------------------------------------------------
    def _make_env(self) -> Any:
        """Build the raw env; subclasses with custom envs (ACC) override this."""
        import gymnasium as gym

        kwargs = dict(self.env_kwargs)
        if self.max_episode_steps is not None:
            kwargs["max_episode_steps"] = self.max_episode_steps
        return gym.make(self.env_id, **kwargs)

    def make_env(self, seed: int | None = None) -> Any:
        """A fresh env with its action space seeded; reset it with `env.reset(seed=...)`."""
        env = self._make_env()
        if seed is not None:
            env.action_space.seed(seed)
        return env

    def _action_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The planner's continuous action box; the env's own Box by default."""
        space = self.action_space
        return np.asarray(space.low), np.asarray(space.high)

    def random_action(self, rng: np.random.Generator) -> np.ndarray:
        """One uniform sample of the planner's box (the random controller of Algorithm 1)."""
        return rng.uniform(self.action_low, self.action_high).astype(np.float32)

    # -- observations, signals, actions ----------------------------------------------------------
    def state_from_obs(self, obs: Any) -> np.ndarray:
        if self.state_keys is None:
            return np.asarray(obs, dtype=np.float32).reshape(-1)
        return np.concatenate(
            [np.asarray(obs[key], dtype=np.float32).reshape(-1) for key, _ in self.blocks])

    def signals(self, states: Any) -> Any:
        """`(..., S_state)` -> `(..., S_signals)` in schema order; numpy or torch (autograd)."""
        if isinstance(states, np.ndarray):
            return states[..., self.signal_index]
        import torch

        return states.index_select(-1, torch.as_tensor(self.signal_index, device=states.device))

    def signal(self, states: Any, name: str) -> Any:
        """One named signal of `states`, `(..., S_state)` -> `(...)`."""
        return states[..., int(self.signal_index[self.schema.index(name)])]

    def env_action(self, action: np.ndarray) -> Any:
        """What `env.step` receives for a point of the planner's box (clipped to it)."""
        return np.clip(np.asarray(action, dtype=np.float32), self.action_low, self.action_high)

    def model_action(self, action: Any) -> Any:
        """What the dynamics model is fed for a planner action: the action the env applies."""
        if isinstance(action, np.ndarray):
            return np.clip(action, self.action_low, self.action_high)
        import torch

        low = torch.as_tensor(self.action_low, dtype=action.dtype, device=action.device)
        high = torch.as_tensor(self.action_high, dtype=action.dtype, device=action.device)
        return torch.clamp(action, low, high)

    def success(self, info: dict[str, Any], states: np.ndarray) -> bool | None:
        """The env's own success for a finished episode (`states` is `(T+1, S_state)`)."""
        del info, states
        return None

    def metadata(self) -> dict[str, Any]:
        """What a dataset or result records about the task it came from."""
        return {"task": self.name, "env_id": self.env_id, "env_kwargs": repr(self.env_kwargs),
                "state_labels": list(self.state_labels),
                "signals": list(self.schema.names),
                "model_inputs": [bool(m) for m in self.model_inputs]}

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} env={self.env_id!r} S={self.state_dim}>"
