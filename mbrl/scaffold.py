"""`mbrl init ENV_ID --out DIR`: a schema and a spec a user starts from, read off the env.

What goes in: a Gymnasium id (any registered id, or `module:Id`), optional keyword arguments
for `gymnasium.make`, and a folder.
What comes out: `DIR/NAME.schema.toml` (the env, `dt` when the env says it, one signal per
observation entry with its source and, where the space gives them, its bounds) and
`DIR/NAME.stl` (a spec over the first signal that checks as written, with commented examples
of the other operators), both new files: nothing that exists is replaced. The signal names are
placeholders (`obs_0`, `observation_3`) to rename into what each entry means; the space does
not say.
"""

from __future__ import annotations

import math
import re
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mbrl.envs.base import env_code, raised_at
from mbrl.envs.spaces import ActionMap, UnsupportedSpaceError, state_layout
from stlc import clear_dead_reservation, publish_text


class ScaffoldError(ValueError):
    """The env cannot be made or described (exit 2)."""


@dataclass(frozen=True)
class Scaffold:
    name: str
    schema_text: str
    spec_text: str


def schema_name(env_id: str) -> str:
    """`Pendulum-v1` -> `pendulum`, `mymod:Robot/Reach-v0` -> `reach`."""
    base = env_id.split(":")[-1].split("/")[-1]
    base = re.sub(r"-v\d+$", "", base)
    name = re.sub(r"[^A-Za-z0-9_]", "_", re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", base)).lower()
    name = re.sub(r"_+", "_", name).strip("_") or "task"
    return name if not name[0].isdigit() else f"env_{name}"


def is_schema_name(name: str) -> bool:
    """Whether `name` can follow `schema` in a spec file (stlc's grammar decides: letters,
    digits and `_`, not starting with a digit, not a reserved word): then it is also a file
    name of one part, with nothing TOML must escape."""
    import stlc

    try:
        decls = stlc.parse(f"schema {name}\n").decls
    except stlc.StlError:
        return False
    return len(decls) == 1 and getattr(decls[0], "name", None) == name


def check_name(name: str) -> str:
    """`name` if `is_schema_name`, else `ScaffoldError` showing it escaped (a newline as `\\n`)."""
    if is_schema_name(name):
        return name
    shown = name.encode("unicode_escape").decode("ascii").replace("`", "\\`")
    raise ScaffoldError(f"--name `{shown}` is not a name a spec can use after `schema`: "
                        "letters, digits and `_`, not starting with a digit, not a reserved "
                        "word such as `always` (it also names the two files)")


def env_dt(env: Any) -> float | None:
    """Seconds per step when the env says (`dt`, MuJoCo's and most classic control's; `tau`)."""
    unwrapped = getattr(env, "unwrapped", env)
    for attr in ("dt", "tau"):
        try:
            value = getattr(unwrapped, attr, None)
        except Exception:  # a property that needs a reset first
            value = None
        if isinstance(value, int | float) and not isinstance(value, bool) \
                and math.isfinite(value) and value > 0:
            return float(value)
    return None


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise ScaffoldError(f"cannot write {value!r} into a schema (TOML has no such value)")


def _bounds(space: Any, key: str) -> list[tuple[float, float] | None]:
    sub = space if key == "obs" else space.spaces[key]
    low = np.asarray(sub.low, dtype=np.float64).reshape(-1)
    high = np.asarray(sub.high, dtype=np.float64).reshape(-1)
    return [(float(lo), float(hi)) if math.isfinite(lo) and math.isfinite(hi) else None
            for lo, hi in zip(low, high, strict=True)]


def describe(env_id: str, env: Any, name: str, env_kwargs: dict[str, Any]) -> Scaffold:
    """The two files' text for an env that is already made."""
    try:
        layout = state_layout(env.observation_space)
        ActionMap.of(env.action_space)  # what `collect` would refuse, refused here
    except UnsupportedSpaceError as exc:
        raise ScaffoldError(f"`{env_id}`: {exc}") from None
    dt = env_dt(env)
    spec = getattr(env, "spec", None)
    limit = getattr(spec, "max_episode_steps", None)
    lines = [
        *textwrap.wrap(f"{env_id}: observation {env.observation_space}, action "
                       f"{env.action_space}.", 96, initial_indent="# ",
                       subsequent_indent="#   "),
        "# Written by `mbrl init`; rename the signals into what they mean (the space does not",
        "# say), and keep each `source`: it is where the adapter reads the signal.",
        f'name = "{name}"',
        f"env = {_toml_value(env_id)}",
        f"dt = {dt!r}" if dt is not None
        else "# dt = 0.05      # seconds per step: the env does not say; set it to use `0.5s`",
        f"max_episode_steps = {limit}     # the env's own limit; lower it for shorter episodes"
        if isinstance(limit, int) else "# max_episode_steps = 200",
    ]
    if env_kwargs:
        lines.append(f"env_kwargs = {_toml_value(env_kwargs)}")
    else:
        lines.append("# env_kwargs = { }   # keyword arguments for gymnasium.make")
    first: tuple[str, tuple[float, float] | None] | None = None
    for key, size in layout:
        bounds = _bounds(env.observation_space, key)
        for i in range(size):
            signal = f"{key}_{i}"
            lines += ["", "[[signals]]", f'name = "{signal}"', f'source = "{key}[{i}]"']
            bound = bounds[i]
            if bound is not None:
                lines.append(f"bounds = [{bound[0]!r}, {bound[1]!r}]")
            lines.append(f'description = "{key} entry {i}"')
            if first is None:
                first = (signal, bound)
    if first is None:
        raise ScaffoldError(f"`{env_id}`: the observation has no entries to name")
    signal, first_bound = first
    limit_value = (_round_up(max(abs(first_bound[0]), abs(first_bound[1])))
                   if first_bound else 1.0)
    spec_lines = [
        f"# A spec for {env_id}; `stlc check {name}.stl` checks it, `mbrl run {name}.stl` plans",
        "# a controller for it. The language: docs/language.md. Some shapes to start from:",
        "#",
        f"#   always ({signal} < 1)                        stay below a threshold",
        f"#   eventually[0, 50] ({signal} > 0.5)           reach within 50 steps",
        f"#   eventually[0, 50] always[0, 10] ({signal} > 0.5)   reach, then stay 10 steps",
        f"#   always (abs({signal}) < 2) and eventually ({signal} > 1)   stay safe and reach",
        f"#   ({signal} < 0) until[0, 20] ({signal} > 1)    stay low until it is high",
        "#",
        "# Time in steps; with `dt` in the schema also in seconds (`[0s, 2.5s]`).",
        f"schema {name}",
        "",
        f"spec stay_in_range = always (abs({signal}) < {limit_value!r})",
    ]
    return Scaffold(name, "\n".join(lines) + "\n", "\n".join(spec_lines) + "\n")


def _round_up(x: float) -> float:
    """A readable bound just above `x` (the space's own bound holds trivially)."""
    if x <= 0:
        return 1.0
    magnitude = 10 ** math.floor(math.log10(x))
    return float(math.ceil(x / magnitude * 2) / 2 * magnitude)


def make_env(env_id: str, env_kwargs: dict[str, Any]) -> Any:
    """`gymnasium.make`, with Gymnasium's own message (close matches, versions) on failure."""
    import gymnasium as gym

    try:
        return gym.make(env_id, **env_kwargs)
    except gym.error.Error as exc:
        raise ScaffoldError(f"cannot make `{env_id}`: {exc}") from None
    except ModuleNotFoundError as exc:
        raise ScaffoldError(f"cannot make `{env_id}`: {exc} (is the package that registers "
                            "it installed?)") from None
    except TypeError as exc:
        raise ScaffoldError(f"cannot make `{env_id}` with these keyword arguments: {exc}") \
            from None
    except MemoryError:
        raise
    except Exception as exc:  # the user's env module or constructor raised
        raise ScaffoldError(f"cannot make `{env_id}`: its code raised {type(exc).__name__}"
                            f"{raised_at(exc)}: {exc}") from None


def init(env_id: str, out: Path, *, name: str | None = None,
         env_kwargs: dict[str, Any] | None = None) -> tuple[Path, Path]:
    """Write `out/NAME.schema.toml` and `out/NAME.stl` for `env_id`; never replaces a file."""
    kwargs = dict(env_kwargs or {})
    if name:
        check_name(name)
    else:
        name = schema_name(env_id)
        if not is_schema_name(name):  # a reserved word, say `Always-v0`
            name = f"{name}_task"
    env = make_env(env_id, kwargs)
    try:
        scaffold = describe(env_id, env, name, kwargs)
    finally:
        with env_code(env_id, "close"):
            env.close()
    schema_path, spec_path = out / f"{name}.schema.toml", out / f"{name}.stl"
    for path in (schema_path, spec_path):  # both checked first: never one file of the pair
        clear_dead_reservation(path)
        if path.exists() or path.is_symlink():
            raise ScaffoldError(f"`{path}` already exists; choose another --out or --name")
    hint = "choose another --out or --name"
    publish_text(schema_path, scaffold.schema_text, hint=hint)
    publish_text(spec_path, scaffold.spec_text, hint=hint)
    return schema_path, spec_path
