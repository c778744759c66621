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

`load_dataset(path, adapter)` trusts nothing in the file: it opens the zip once, refuses
encrypted or non-`.npy` members and headers whose shape does not fit the member's size, and
checks every array against the others and against the task adapter (2-D real
`states`/`actions`/`next_states` with the adapter's widths, at least two rows, a JSON-object
`metadata` of that task) from the headers alone, before reading any array; then it reads each
array once into its declared size and checks the values are finite in float32. Any failure
is one `DatasetError` naming the file and what is wrong. `save_dataset` publishes with
`stlc.files.publish`: atomic, and never over an existing file unless asked (of two concurrent
writers exactly one wins).
"""

from __future__ import annotations

import json
import platform
import time
import zipfile
import zlib
from dataclasses import dataclass, field
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import numpy as np

from mbrl.envs.base import TaskAdapter, env_code
from mbrl.progress import bar
from stlc import publish

FORMAT_VERSION = 1
_ARRAYS = ("states", "actions", "next_states", "episode")
_PACKAGES = ("stlc", "numpy", "torch", "gymnasium", "mujoco", "gymnasium-robotics",
             "highway-env", "cma")


class DatasetError(Exception):
    """A dataset file that is missing, unreadable, malformed, or not for the task."""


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
        for i in bar(range(n_traj), desc=f"collect {adapter.name}", unit="traj",
                     enabled=progress):
            with env_code(adapter.env_id, "reset"):
                obs, _ = env.reset(seed=seed + i)
            state = adapter.state_from_obs(obs)
            step = 0
            action = adapter.action_low
            while max_steps is None or step < max_steps:
                if step % action_repeat == 0:
                    action = adapter.random_action(rng)
                env_action = adapter.env_action(action)
                with env_code(adapter.env_id, "step"):
                    obs, _, terminated, truncated, _ = env.step(env_action)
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
        with env_code(adapter.env_id, "close"):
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


def _write_npz(dataset: Dataset, tmp: Path) -> None:
    with open(tmp, "wb") as fh:  # a file object stops numpy from appending `.npz`
        np.savez(fh, states=dataset.states, actions=dataset.actions,
                 next_states=dataset.next_states, episode=dataset.episode,
                 metadata=np.array(json.dumps(dataset.metadata)))


def save_dataset(dataset: Dataset, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write `dataset` to `path` (`.npz`), atomically; refuses an existing file unless asked
    (`stlc.files.OutputError`)."""
    path = Path(path)
    publish(path, lambda tmp: _write_npz(dataset, tmp), overwrite=overwrite)
    return path


MAX_METADATA_CHARS = 1 << 20
"""the metadata is a few hundred characters of JSON; more is not a dataset of ours"""


_BOMB_RATIO, _BOMB_FLOOR = 1000, 64 << 20
"""a member inflating more than 1000:1 to over 64 MiB is a zip bomb, not recorded states"""


@dataclass(frozen=True)
class _Member:
    """One `.npy` member as its headers declare it (zip's central directory, then the `.npy`
    header): what every check before reading needs, and where its data starts."""

    name: str
    info: zipfile.ZipInfo
    shape: tuple[int, ...]
    dtype: np.dtype[Any]
    fortran: bool
    offset: int

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def nbytes(self) -> int:
        return int(np.prod(self.shape, dtype=object)) * self.dtype.itemsize


def _member(archive: zipfile.ZipFile, name: str, where: str) -> _Member:
    """One `.npy` member's declared shape and type, checked against its size; no data read."""
    try:
        info = archive.getinfo(f"{name}.npy")
    except KeyError:
        raise DatasetError(f"{where}: `{name}` is not an `.npy` array") from None
    if info.flag_bits & 0x1:
        raise DatasetError(f"{where}: `{name}` is encrypted")
    if info.file_size > _BOMB_FLOOR and info.file_size > _BOMB_RATIO * info.compress_size:
        raise DatasetError(f"{where}: `{name}` would inflate {info.compress_size} bytes to "
                           f"{info.file_size} (more than {_BOMB_RATIO}:1); not a dataset")
    with archive.open(info) as fh:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version in ((2, 0), (3, 0)):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
        else:
            raise DatasetError(f"{where}: `{name}` has an unknown `.npy` version {version}")
        offset = fh.tell()
    member = _Member(name, info, tuple(shape), dtype, bool(fortran), offset)
    if dtype.hasobject:
        raise DatasetError(f"{where}: `{name}` holds Python objects, not numbers")
    if member.nbytes > info.file_size - offset:
        raise DatasetError(f"{where}: `{name}` is truncated (its header promises more "
                           "data than the member holds)")
    return member


_CHUNK = 1 << 20


def _read_member(archive: zipfile.ZipFile, member: _Member, where: str) -> np.ndarray:
    """The member's data, read in chunks into one array of its declared size (no copies)."""
    array = np.empty(int(np.prod(member.shape, dtype=object)), dtype=member.dtype)
    if array.nbytes:
        raw = array.view(np.uint8)
        with archive.open(member.info) as fh:
            fh.seek(member.offset)
            done = 0
            while done < raw.size:
                chunk = fh.read(min(_CHUNK, raw.size - done))
                if not chunk:
                    raise DatasetError(f"{where}: `{member.name}` is truncated")
                raw[done:done + len(chunk)] = np.frombuffer(chunk, dtype=np.uint8)
                done += len(chunk)
    return array.reshape(member.shape, order="F" if member.fortran else "C")


def _check_matrix(m: _Member, width: int | None, what: str, where: str) -> None:
    """The checks of a 2-D real array that its header answers (before reading it)."""
    if m.ndim != 2:
        raise DatasetError(f"{where}: `{m.name}` must be 2-D (rows x {what}), not "
                           f"{m.ndim}-D {m.shape}")
    if not (np.issubdtype(m.dtype, np.floating) or np.issubdtype(m.dtype, np.integer)) \
            or m.dtype == np.bool_:
        raise DatasetError(f"{where}: `{m.name}` must hold real numbers, not {m.dtype}")
    if width is not None and m.shape[1] != width:
        raise DatasetError(f"{where}: `{m.name}` has {m.shape[1]} columns, but the task has "
                           f"{width} {what}")


def _finite_float32(a: np.ndarray, name: str, where: str) -> np.ndarray:
    """`a` as float32, refused when an entry is not finite there (NaN, inf, or beyond float32's
    range: a float64 1e300 or a float128 would become inf)."""
    with np.errstate(all="ignore"):  # the overflow of a cast is refused below, not warned
        b = a.astype(np.float32, copy=False)
        finite = np.isfinite(b)
    if not finite.all():
        row, col = (int(i) for i in np.argwhere(~finite)[0])
        raise DatasetError(f"{where}: `{name}` holds {a[row, col]} at row {row}, column {col}; "
                           "a dataset must be finite")
    return b


def load_dataset(path: str | Path, adapter: TaskAdapter | None = None) -> Dataset:
    """Read a dataset written by `save_dataset`, checking its arrays agree with each other
    and, given `adapter`, with the task (`DatasetError` otherwise).

    Everything the headers answer (every member's shape, type and size, the widths, the
    lengths) is checked before any array is read, and each array is then read once into an
    array of its declared size: the memory taken is the declared size of the five arrays, plus
    a float32 copy of an array stored in another type."""
    path = Path(path)
    where = f"`{path}`"
    if not path.exists():
        raise DatasetError(f"no dataset at {where}; run `mbrl collect` first")
    if not path.is_file():
        raise DatasetError(f"{where} is not a regular file")
    try:
        with zipfile.ZipFile(path) as archive:
            names = {n.removesuffix(".npy") for n in archive.namelist()}
            missing = [k for k in (*_ARRAYS, "metadata") if k not in names]
            if missing:
                raise DatasetError(f"{where} is not an mbrl dataset: missing "
                                   + ", ".join(f"`{k}`" for k in missing))
            members = {k: _member(archive, k, where) for k in (*_ARRAYS, "metadata")}
            meta = _metadata(archive, members["metadata"], adapter, where)
            _check_members(members, adapter, where)
            arrays = {k: _read_member(archive, members[k], where) for k in _ARRAYS}
    except DatasetError:
        raise
    except zipfile.BadZipFile:
        raise DatasetError(f"{where} is not an `.npz` dataset (empty, truncated or not a zip "
                           "file)") from None
    except OSError as exc:
        raise DatasetError(f"cannot read {where}: {exc.strerror or exc}") from None
    except (ValueError, EOFError, RuntimeError, NotImplementedError, zlib.error) as exc:
        # numpy's header parser and zipfile's decompressors on a damaged member
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DatasetError(f"{where} is damaged: {why}") from None
    states = _finite_float32(arrays["states"], "states", where)
    actions = _finite_float32(arrays["actions"], "actions", where)
    next_states = _finite_float32(arrays["next_states"], "next_states", where)
    episode = arrays["episode"]
    if episode.min() < 0:
        raise DatasetError(f"{where}: `episode` numbers must not be negative")
    return Dataset(states, actions, next_states, episode.astype(np.int64, copy=False), meta)


def _metadata(archive: zipfile.ZipFile, member: _Member, adapter: TaskAdapter | None,
              where: str) -> dict[str, Any]:
    """The metadata member (one JSON string of at most `MAX_METADATA_CHARS`), read and checked
    against the task."""
    if member.shape != () or member.dtype.kind != "U" \
            or member.dtype.itemsize > 4 * MAX_METADATA_CHARS:
        raise DatasetError(f"{where}: `metadata` must be one JSON string")
    meta_array = _read_member(archive, member, where)
    try:
        meta = json.loads(str(meta_array))
    except ValueError:
        meta = None
    if not isinstance(meta, dict):
        raise DatasetError(f"{where}: `metadata` is not a JSON object")
    task = adapter.name if adapter is not None else None
    if task is not None and "task" not in meta:
        raise DatasetError(f"{where}: its metadata names no task; not made by `mbrl collect`")
    if task is not None and meta["task"] != task:
        raise DatasetError(f"{where} holds data for task `{meta['task']}`, not `{task}`")
    return meta


def _check_members(members: dict[str, _Member], adapter: TaskAdapter | None,
                   where: str) -> None:
    """Every check the headers answer: shapes, types, widths, lengths, at least two rows."""
    state_dim = adapter.state_dim if adapter is not None else None
    action_dim = adapter.action_dim if adapter is not None else None
    states, actions = members["states"], members["actions"]
    next_states, episode = members["next_states"], members["episode"]
    _check_matrix(states, state_dim, "state entries", where)
    _check_matrix(actions, action_dim, "action entries", where)
    _check_matrix(next_states, states.shape[1], "state entries", where)
    if episode.ndim != 1 or not np.issubdtype(episode.dtype, np.integer):
        raise DatasetError(f"{where}: `episode` must be a 1-D array of integers")
    n = states.shape[0]
    if any(m.shape[0] != n for m in (actions, next_states, episode)):
        raise DatasetError(f"{where}: arrays disagree in length (states {n}, actions "
                           f"{actions.shape[0]}, next_states {next_states.shape[0]}, episode "
                           f"{episode.shape[0]})")
    if n < 2:
        raise DatasetError(f"{where} holds {n} transition{'s' if n != 1 else ''}; training "
                           "needs at least 2 (one to fit, one to validate)")


def read_episodes(path: str | Path, state_dim: int | None = None,
                  action_dim: int | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """The `(states (T + 1, S), actions (T, A))` of every episode in an `mbrl evaluate`
    folder's `trajectories.npz`, float32, in order; each member's header is checked (size,
    shape, type, the widths given, one more state than actions) before any data is read, and
    the data is read in chunks into arrays of the declared size (`DatasetError` otherwise)."""
    path = Path(path)
    where = f"`{path}`"
    episodes = []
    try:
        with zipfile.ZipFile(path) as archive:
            count = sum(1 for name in archive.namelist() if name.endswith("_states.npy"))
            members = []
            for k in range(count):  # every header first: nothing read before all are checked
                s_m = _member(archive, f"ep{k}_states", where)
                a_m = _member(archive, f"ep{k}_actions", where)
                _check_matrix(s_m, state_dim, "state entries", where)
                _check_matrix(a_m, action_dim, "action entries", where)
                if s_m.shape[0] != a_m.shape[0] + 1:
                    raise DatasetError(f"{where}: episode {k} has {s_m.shape[0]} states for "
                                       f"{a_m.shape[0]} actions (needs one more state)")
                members.append((s_m, a_m))
            for s_m, a_m in members:
                episodes.append(
                    (_finite_float32(_read_member(archive, s_m, where), s_m.name, where),
                     _finite_float32(_read_member(archive, a_m, where), a_m.name, where)))
    except DatasetError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise DatasetError(f"cannot read the episodes of {where}: {exc}") from None
    return episodes


def add_episodes(base: Dataset, trajectories: str | Path, repeat: int = 1) -> Dataset:
    """`base` and the executed episodes of an `mbrl evaluate` folder (its `trajectories.npz`,
    `read_episodes`), each `repeat` times, as new episodes after `base`'s (so the episode-wise
    validation split keeps working): the data of an on-policy round (`mbrl run` with
    `collect.rounds` > 1)."""
    parts = [(base.states, base.actions, base.next_states, base.episode)]
    episode = int(base.episode.max()) + 1 if len(base.episode) else 0
    added = 0
    for states, actions in read_episodes(trajectories, base.states.shape[1],
                                         base.actions.shape[1]):
        for _ in range(repeat):
            ids = np.full(len(actions), episode, dtype=base.episode.dtype)
            parts.append((states[:-1], actions, states[1:], ids))
            episode += 1
            added += len(actions)
    states, actions, next_states, episodes = (np.concatenate(c) for c in zip(*parts, strict=True))
    metadata = {**base.metadata, "transitions": len(states),
                "on_policy_transitions": int(base.metadata.get("on_policy_transitions", 0))
                + added}
    return Dataset(states, actions, next_states, episodes, metadata)
