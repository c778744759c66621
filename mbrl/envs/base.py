"""Task adapters: one gymnasium environment, its signal schema, and the maps between them.

What goes in: a schema file (`env`, `env_kwargs`, `max_episode_steps`, `observation_keys`, and
a `source` per signal) and the `.stl` file of the task's spec; for a shipped task, its name
(`specs/<name>.schema.toml` and `specs/<name>.stl`).
What comes out: a `TaskAdapter` that the whole MBRL pipeline talks to:

- `make_env(seed)` -> a gymnasium env (the caller resets it with `env.reset(seed=...)`);
- `state_from_obs(obs)` -> the flat model state, `(S_state,)` float32. A Box observation is the
  state itself (flattened); a Dict observation is the concatenation of the schema's
  `observation_keys` in order, or of every key in the space's order (for Fetch:
  `observation` (10) + `achieved_goal` (3) + `desired_goal` (3), the paper's 16-dim state);
- `signals(states)` -> `(..., S_signals)` in schema order, for numpy arrays or torch tensors
  (plain indexing, so gradients flow). Every index comes from a signal's `source`, e.g.
  `desired_goal[2]`: no observation index is written anywhere else;
- `env_action(a)` / `model_action(a)`: the planner searches the continuous box
  `[action_low, action_high]`; `env_action` turns a point of it into what `env.step` takes,
  `model_action` into what the dynamics model is fed (the action the env really applied):
  a Box action as it is (clipped), Discrete(n) as n bins of [-1, 1] (`mbrl.envs.spaces`);
- `model_inputs`: a boolean mask over the state, False for entries the model must not see as
  inputs (an ever-growing position, say); it still predicts their deltas;
- `success(info, states)` -> the env's own notion of success for one finished episode
  (`info["is_success"]` when the env reports it), or None; `episode_success` is what an
  episode reports: the schema's `success` key (`"not info.crashed"`) when it has one, else that.

A schema that cannot drive its env (no `env`, an id Gymnasium does not know, a module that
cannot be imported or raises, a constructor that raises, an action or observation space the
planner cannot search, a `source` that is not in the observation) is an E0401 located at the
line that says so, raised before anything is collected. An env whose `reset` or `step` raises
later is an `mbrl.errors.EnvError` (`env_code`), naming the env, the call and the line.

State entries are named like schema sources (`obs[3]`, `observation[0]`), so a subclass marks a
non-input entry by the same string the schema would use.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from mbrl.envs.spaces import ActionMap, UnsupportedSpaceError, flatten_observation, state_layout
from mbrl.errors import EnvError
from mbrl.extras import missing_extra
from mbrl.registration import TASKS
from stlc import (
    NO_SPAN,
    Diagnostic,
    Schema,
    Source,
    Span,
    StlError,
    find_schema,
    shipped_specs_dir,
)
from stlc.cli_parser import doc_page


def raised_at(exc: BaseException) -> str:
    """` at FILE:LINE`, the innermost frame that raised `exc` (the user's code), or ``."""
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    return f" at {Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else ""


@contextlib.contextmanager
def env_code(env_id: str, call: str) -> Iterator[None]:
    """Run one call into the env (`reset`, `step`): whatever the env's code raises becomes
    `EnvError` naming the env, the call and where it raised (exit 2, not a traceback)."""
    try:
        yield
    except (MemoryError, EnvError):
        raise
    except Exception as exc:
        raise EnvError(f"the env `{env_id}` raised {type(exc).__name__} in `{call}`"
                       f"{raised_at(exc)}: {exc}") from exc


class TaskAdapter:
    """One env and its schema; subclasses exist only where a task genuinely differs.

    Everything an adapter needs comes from the schema file: the env (`env`, `env_kwargs`,
    `max_episode_steps`), the state layout (the observation space, or `observation_keys` for a
    Dict), each signal's `source`, and the action map (`mbrl.envs.spaces.ActionMap`: Box or
    Discrete(n)). `TaskAdapter.from_schema(path)` is a working adapter for any env. A shipped
    task's subclass sets `name` (its shipped schema) and overrides only what differs: its
    notion of success, an action dimension that does nothing, entries not fed to the model.
    """

    name: str = ""
    """The schema's name; a subclass names its shipped schema (`specs/<name>.schema.toml`)."""
    not_model_inputs: tuple[str, ...] = ()
    """State entries (named like sources: `obs[0]`) that are not fed to the dynamics model."""
    spec_name: str | None = None
    """Which spec of the task's `.stl` file it optimises; None means the file's only spec."""
    program: Any = None
    """The checked `stlc` program of `spec_path`, once read (by `mbrl.envs.adapter_for_file`
    for a `.stl` task, else by the first `mbrl.spec.load_spec`): the file is read and checked
    once per adapter, and the adapter pickles with it."""

    def __init__(self, schema_path: str | Path | None = None,
                 spec_path: str | Path | None = None) -> None:
        if schema_path is None:
            found = find_schema(self.name)
            if found is None:
                raise StlError([Diagnostic(
                    "E0402", f"no schema file for task `{self.name}`",
                    help=f"add `{self.name}.schema.toml` to {shipped_specs_dir()}")])
            schema_path = found
        path = Path(schema_path)
        self.schema: Schema = Schema.load(path)
        self.schema_path: Path = path
        self.name = self.schema.name
        record = TASKS.get(self.name)
        self.spec_path: Path = (Path(spec_path) if spec_path is not None
                                else path.with_name(record.spec if record else
                                                    f"{self.name}.stl"))
        if not self.schema.env:
            self._fail(["the schema names no `env`; `mbrl` needs the Gymnasium id to "
                        "build (`env = \"Pendulum-v1\"`)"], "name")
        self.env_id: str = self.schema.env
        self.max_episode_steps: int | None = self.schema.max_episode_steps

        probe = self._make_env()
        try:
            self.observation_space = probe.observation_space
            self.action_space = probe.action_space
            self.blocks: tuple[tuple[str, int], ...] = self._state_blocks()
            spec = getattr(probe, "spec", None)
            self.time_limit: int | None = getattr(spec, "max_episode_steps", None)
            try:
                self.actions: ActionMap = ActionMap.of(self.action_space)
            except UnsupportedSpaceError as exc:
                self._fail([str(exc)], "env")
            low, high = self._action_box()
            self.action_low: np.ndarray = np.asarray(low, dtype=np.float32)
            self.action_high: np.ndarray = np.asarray(high, dtype=np.float32)
            self.actions = replace(self.actions, low=self.action_low, high=self.action_high)
        finally:
            with env_code(self.env_id, "close"):
                probe.close()

        self.state_labels: tuple[str, ...] = tuple(
            f"{key}[{i}]" for key, size in self.blocks for i in range(size))
        where = {label: i for i, label in enumerate(self.state_labels)}
        errors: list[tuple[str, str]] = []
        indices = []
        for sig in self.schema.signals:
            if sig.source is None:
                errors.append((f"signal `{sig.name}` has no `source`; `mbrl` needs one to "
                               "read it from the observation", f'name = "{sig.name}"'))
            elif sig.source not in where:
                errors.append((f"signal `{sig.name}` reads `{sig.source}`, which is not in the "
                               f"`{self.env_id}` observation ({self._layout()})",
                               f'"{sig.source}"'))
            else:
                indices.append(where[sig.source])
        # the class's entries (a shipped task's) and the schema's own
        self.not_model_inputs = tuple(dict.fromkeys(
            (*self.not_model_inputs, *self.schema.not_model_inputs)))
        self.not_model_targets: tuple[str, ...] = self.schema.not_model_targets
        for key, labels in (("not_model_inputs", self.not_model_inputs),
                            ("not_model_targets", self.not_model_targets)):
            for label in labels:
                if label not in where:
                    errors.append((f"`{key}` names `{label}`, which is not in the state "
                                   f"({self._layout()})", f'"{label}"'))
        if errors:
            raise StlError([self._diagnostic(message, needle) for message, needle in errors],
                           self._sources())
        self.signal_index: np.ndarray = np.asarray(indices, dtype=np.int64)
        self.model_inputs: np.ndarray = np.array(
            [label not in self.not_model_inputs for label in self.state_labels])
        self.model_targets: np.ndarray = np.array(
            [label not in self.not_model_targets for label in self.state_labels])

    @classmethod
    def from_schema(cls, schema_path: str | Path,
                    spec_path: str | Path | None = None) -> TaskAdapter:
        """The generic adapter of any env, from its schema file alone."""
        return cls(schema_path, spec_path)

    def _state_blocks(self) -> tuple[tuple[str, int], ...]:
        """The state layout: the class's `state_keys`, the schema's `observation_keys`, or all."""
        try:
            layout = state_layout(self.observation_space)
        except UnsupportedSpaceError as exc:
            self._fail([str(exc)], "env")
        keys = self.schema.observation_keys
        if not keys:
            return layout
        sizes = dict(layout)
        unknown = [k for k in keys if k not in sizes or (k == "obs" and len(layout) == 1)]
        if unknown:
            self._fail([f"`observation_keys` names {', '.join(f'`{k}`' for k in unknown)}, "
                        f"not a key of the `{self.env_id}` observation "
                        f"({', '.join(f'`{k}`' for k in sizes)})"], "observation_keys")
        return tuple((k, sizes[k]) for k in keys)

    # -- located schema errors -------------------------------------------------------------------
    def _sources(self) -> list[Source]:
        try:
            return [Source(str(self.schema_path), self.schema_path.read_text(encoding="utf-8"))]
        except (OSError, UnicodeDecodeError):
            return []

    def _diagnostic(self, message: str, needle: str) -> Diagnostic:
        """E0401 at the first line of the schema file holding `needle` (none: the file)."""
        span = NO_SPAN
        sources = self._sources()
        if needle and sources:
            text = sources[0].text
            at = text.find(needle)
            if at >= 0:
                line = text.count("\n", 0, at) + 1
                column = at - (text.rfind("\n", 0, at) + 1) + 1
                span = Span(at, at + len(needle), line, column, line, column + len(needle))
        return Diagnostic("E0401", f"invalid schema: {message}", span, path=str(self.schema_path),
                          help=f"see {doc_page('own-task')} for what a schema needs to drive "
                               "an env")

    def _fail(self, messages: list[str], key: str) -> NoReturn:
        needle = {"env": "env =", "name": "name =", "observation_keys": "observation_keys ="}[key]
        raise StlError([self._diagnostic(m, needle) for m in messages], self._sources())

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
        """Build the raw env from the schema's `env`, `env_kwargs` and `max_episode_steps`."""
        import gymnasium as gym

        kwargs = dict(self.schema.env_kwargs)
        if self.max_episode_steps is not None:
            kwargs["max_episode_steps"] = self.max_episode_steps
        try:
            return gym.make(self.env_id, **kwargs)
        except gym.error.Error as exc:  # unknown ids, with Gymnasium's close matches
            from mbrl.extras import make_error_text

            self._fail([f"cannot make `{self.env_id}`: {make_error_text(self.env_id, exc)}"],
                       "env")
        except TypeError as exc:  # keyword arguments the env does not take
            self._fail([f"cannot make `{self.env_id}` with `env_kwargs` "
                        f"{dict(self.schema.env_kwargs)}: {exc}"], "env")
        except MemoryError:
            raise
        except ModuleNotFoundError as exc:  # an extra of ours (pip line), or the user's module
            missing = missing_extra(exc, by=f"`{self.env_id}`")
            if missing is not None:
                raise missing from None
            self._fail([f"cannot make `{self.env_id}`: {exc} (is the package that registers "
                        "it installed?)"], "env")
        except Exception as exc:  # the user's env module or constructor raised
            self._fail([f"cannot make `{self.env_id}`: its code raised "
                        f"{type(exc).__name__}{raised_at(exc)}: {exc}"], "env")

    def make_env(self, seed: int | None = None) -> Any:
        """A fresh env with its action space seeded; reset it with `env.reset(seed=...)`."""
        env = self._make_env()
        if seed is not None:
            env.action_space.seed(seed)
        return env

    def _action_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The planner's continuous action box (`ActionMap`: the env's Box, or [-1, 1])."""
        return self.actions.low, self.actions.high

    def random_action(self, rng: np.random.Generator) -> np.ndarray:
        """One uniform sample of the planner's box (the random controller of Algorithm 1)."""
        return rng.uniform(self.action_low, self.action_high).astype(np.float32)

    # -- observations, signals, actions ----------------------------------------------------------
    def state_from_obs(self, obs: Any) -> np.ndarray:
        """The flat state of one observation; `EnvError` when the env returned one that does
        not fit its own observation space (a missing key, another size, not numbers)."""
        try:
            state = flatten_observation(obs, self.blocks)
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            raise EnvError(f"the env `{self.env_id}` returned an observation that does not fit "
                           f"its observation space ({self._layout()}): "
                           f"{type(exc).__name__}: {exc}") from exc
        if state.size != self.state_dim:
            raise EnvError(f"the env `{self.env_id}` returned an observation of {state.size} "
                           f"entries; its observation space has {self.state_dim} "
                           f"({self._layout()})")
        return state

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
        """What `env.step` receives for a point of the planner's box (`ActionMap.env_action`:
        a Discrete index, or the point clipped to the box, in the space's shape)."""
        return self.actions.env_action(action)

    def model_action(self, action: Any) -> Any:
        """What the dynamics model is fed for a planner action: the action the env applies."""
        return self.actions.model_action(action)

    def success(self, info: dict[str, Any], states: np.ndarray) -> bool | None:
        """The env's own success for a finished episode (`states` is `(T+1, S_state)`):
        `info["is_success"]` at the last step when the env reports it (Gymnasium-Robotics and
        highway-env do), else None (unknown)."""
        del states
        if "is_success" not in info:
            return None
        return bool(np.asarray(info["is_success"]).reshape(-1)[0] > 0.5)

    def episode_success(self, info: dict[str, Any], states: np.ndarray) -> bool | None:
        """The episode's success as reported: the schema's `success` key when it has one
        (`info.KEY` or `not info.KEY` of the last step's `info`; None when that `info` lacks
        the key), else `success` (the env's `is_success`, or a shipped task's own notion)."""
        if not self.schema.success:
            return self.success(info, states)
        negated, _, key = self.schema.success.rpartition(" ")
        key = key.removeprefix("info.")
        if key not in info:
            return None
        value = bool(np.asarray(info[key]).reshape(-1)[0])
        return not value if negated else value

    def metadata(self) -> dict[str, Any]:
        """What a dataset or result records about the task it came from."""
        return {"task": self.name, "env_id": self.env_id,
                "env_kwargs": repr(dict(self.schema.env_kwargs)),
                "state_labels": list(self.state_labels),
                "signals": list(self.schema.names),
                "model_inputs": [bool(m) for m in self.model_inputs]}

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} env={self.env_id!r} S={self.state_dim}>"
