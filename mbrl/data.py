"""Random-controller data collection (the paper's Algorithm 1) and the `.npz` dataset format.

What goes in: a `TaskAdapter`, a number of trajectories, a seed, and optionally an action repeat.
What comes out: a `Dataset` of transitions, saved as one `.npz` file holding

- `states`      `(N, S)` float32: the model state before each step (`adapter.state_from_obs`);
- `actions`     `(N, A)` float32: the action in the planner's box (`[action_low, action_high]`),
  before `adapter.model_action`; training applies that map, so a dataset stays valid if it changes;
- `next_states` `(N, S)` float32: the state after the step (for a final step, the observation the
  env returned, not the one after an auto-reset);
- `episode`     `(N,)` int64: which trajectory each transition belongs to (0-based);
- `metadata`    a JSON string: task, env id, seed, counts, action repeat, package versions, time.

Episode `i` is reset with seed `seed + i`; the actions come from `numpy.random.default_rng(seed)`.
The random controller draws each action uniformly from the box. With `action_repeat = k > 1` it
holds each draw for `k` consecutive steps (a uniform action changes every step and its effect
averages out: in MountainCar independent uniform actions never get past x ~ 0.2, held ones climb
the hill, so the model sees the states near the goal that the planner needs).
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time
from dataclasses import dataclass, field
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import numpy as np

from mbrl.envs.base import TaskAdapter

FORMAT_VERSION = 1
_ARRAYS = ("states", "actions", "next_states", "episode")
_PACKAGES = ("stlc", "numpy", "torch", "gymnasium", "mujoco", "gymnasium-robotics",
             "highway-env", "cma")


class DatasetError(Exception):
    """A dataset file that is missing, malformed, or would be overwritten."""


@dataclass
class Dataset:
    states: np.ndarray
    actions: np.ndarray
    next_states: np.ndarray
    episode: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.states.shape[0])

    @property
    def n_episodes(self) -> int:
        return int(self.episode.max()) + 1 if len(self) else 0


def package_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            versions[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            continue
    return versions


def collect(
    adapter: TaskAdapter,
    n_traj: int,
    seed: int = 0,
    *,
    action_repeat: int = 1,
    max_steps: int | None = None,
    progress: bool = True,
) -> Dataset:
    """Run `n_traj` episodes of the uniform random controller and return their transitions."""
    from tqdm import tqdm

    if n_traj < 1:
        raise ValueError("n_traj must be at least 1")
    if action_repeat < 1:
        raise ValueError("action_repeat must be at least 1")
    rng = np.random.default_rng(seed)
    env = adapter.make_env(seed)
    states: list[np.ndarray] = []
    actions: list[np.ndarray] = []
    next_states: list[np.ndarray] = []
    episode: list[int] = []
    started = time.perf_counter()
    try:
        for i in tqdm(range(n_traj), desc=f"collect {adapter.name}", unit="traj",
                      disable=not progress, file=sys.stderr):
            obs, _ = env.reset(seed=seed + i)
            state = adapter.state_from_obs(obs)
            step = 0
            action = adapter.action_low
            while max_steps is None or step < max_steps:
                if step % action_repeat == 0:
                    action = adapter.random_action(rng)
                obs, _, terminated, truncated, _ = env.step(adapter.env_action(action))
                nxt = adapter.state_from_obs(obs)
                states.append(state)
                actions.append(action)
                next_states.append(nxt)
                episode.append(i)
                state = nxt
                step += 1
                if terminated or truncated:
                    break
    finally:
        env.close()
    meta = {
        "format_version": FORMAT_VERSION,
        **adapter.metadata(),
        "seed": seed,
        "n_traj": n_traj,
        "action_repeat": action_repeat,
        "max_steps": max_steps,
        "controller": "uniform random" + (f", each draw held {action_repeat} steps"
                                          if action_repeat > 1 else ""),
        "transitions": len(states),
        "collect_seconds": round(time.perf_counter() - started, 3),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "versions": package_versions(),
    }
    return Dataset(
        np.asarray(states, dtype=np.float32).reshape(-1, adapter.state_dim),
        np.asarray(actions, dtype=np.float32).reshape(-1, adapter.action_dim),
        np.asarray(next_states, dtype=np.float32).reshape(-1, adapter.state_dim),
        np.asarray(episode, dtype=np.int64),
        meta,
    )


def atomic_write(path: Path, write: Any, *, overwrite: bool = False, suffix: str = "") -> None:
    """Call `write(tmp_path)`, then rename onto `path`: a crash never leaves a half file there."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise DatasetError(f"`{path}` already exists; pass --overwrite to replace it")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or ".tmp", dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; the result should look like any file
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_dataset(dataset: Dataset, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write `dataset` to `path` (`.npz`); refuses to replace an existing file unless asked."""
    path = Path(path)

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:  # a file object stops numpy from appending `.npz`
            np.savez(fh, states=dataset.states, actions=dataset.actions,
                     next_states=dataset.next_states, episode=dataset.episode,
                     metadata=np.array(json.dumps(dataset.metadata)))

    atomic_write(path, write, overwrite=overwrite, suffix=".npz")
    return path


def load_dataset(path: str | Path) -> Dataset:
    """Read a dataset written by `save_dataset`, checking its arrays agree with each other."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"no dataset at `{path}`; run `mbrl collect` first")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in (*_ARRAYS, "metadata") if k not in data.files]
            if missing:
                raise DatasetError(f"`{path}` is not an mbrl dataset: missing "
                                   + ", ".join(f"`{k}`" for k in missing))
            arrays = {k: data[k] for k in _ARRAYS}
            meta = json.loads(str(data["metadata"]))
    except (OSError, ValueError) as exc:
        raise DatasetError(f"cannot read dataset `{path}`: {exc}") from None
    n = arrays["states"].shape[0]
    if any(arrays[k].shape[0] != n for k in _ARRAYS) \
            or arrays["states"].shape != arrays["next_states"].shape:
        raise DatasetError(f"`{path}`: arrays disagree in length or width")
    return Dataset(arrays["states"], arrays["actions"], arrays["next_states"],
                   arrays["episode"], meta)
