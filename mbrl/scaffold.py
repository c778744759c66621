"""`mbrl init ENV_ID --out DIR`: a schema and a spec a user starts from, read off the env.

What goes in: a Gymnasium id (any registered id, or `module:Id`), optional keyword arguments
for `gymnasium.make`, and a folder.
What comes out: `DIR/NAME.schema.toml` (the env; `dt` where the env says it, with where it was
read, else a placeholder `stlc check` refuses until it is filled in; one signal per observation
entry with its source and, where the space gives them, its bounds at the space's own precision;
a multi-dimensional Box explained as flattened row-major, named by the env's features where it
has them) and
`DIR/NAME.stl` (a spec over the first signal that checks as written, with commented examples
of the other operators), both new files: nothing that exists is replaced. The signal names are
placeholders (`obs_0`, `observation_3`) to rename into what each entry means; the space does
not say. A Discrete observation is refused with the command that observes it one-hot
(`stlc/OneHot-v0`).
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
from stlc.cli_parser import doc_page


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


DT_PLACEHOLDER = "fill in: seconds per step"
"""What `mbrl init` writes as `dt` when the env does not say its step: a string, which
`stlc check` refuses (located) until the user writes the number or deletes the line."""


def _positive(value: object) -> float | None:
    if isinstance(value, int | float) and not isinstance(value, bool) \
            and math.isfinite(value) and value > 0:
        return float(value)
    return None


def env_dt(env: Any) -> float | None:
    """Seconds per step when the env says (`env_step`); None when it does not."""
    found = env_step(env)
    return None if found is None else found[0]


def env_step(env: Any) -> tuple[float, str] | None:
    """Seconds per step and where the env says it, in this order: its `dt` (MuJoCo's: the
    timestep times the frame skip; Pendulum's, Acrobot's), `tau` (CartPole's), highway-env's
    `1 / config["policy_frequency"]`, then `1 / metadata["render_fps"]` (the rate it is meant
    to be watched at, which a Box2D env steps at); None when it says none of these."""
    unwrapped = getattr(env, "unwrapped", env)
    for attr in ("dt", "tau"):
        try:
            value = _positive(getattr(unwrapped, attr, None))
        except Exception:  # a property that needs a reset first
            value = None
        if value is not None:
            return value, f"the env's `{attr}`"
    config = getattr(unwrapped, "config", None)
    if isinstance(config, dict) and _positive(config.get("policy_frequency")) is not None:
        return 1.0 / float(config["policy_frequency"]), "1 / the env's `policy_frequency`"
    metadata = getattr(env, "metadata", None) or getattr(unwrapped, "metadata", None)
    fps = _positive(metadata.get("render_fps")) if isinstance(metadata, dict) else None
    if fps is not None:
        return 1.0 / fps, "1 / the env's `metadata[\"render_fps\"]`: check it is its step"
    return None


def _number(value: float, dtype: Any) -> float:
    """`value` as the shortest decimal its own precision gives (a float32 bound 0.07 is
    0.07, not 0.07000000029802322)."""
    if np.dtype(dtype) == np.float32:
        return float(str(np.float32(value)))
    return float(value)


def feature_names(env: Any, shape: tuple[int, ...]) -> list[str] | None:
    """The names of the last axis of a 2-D observation when the env has them (highway-env's
    `observation_type.features`: presence, x, y, vx, vy), else None."""
    unwrapped = getattr(env, "unwrapped", env)
    features = getattr(getattr(unwrapped, "observation_type", None), "features", None)
    if len(shape) == 2 and isinstance(features, list | tuple) and len(features) == shape[1] \
            and all(isinstance(f, str) and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", f)
                    for f in features):
        return list(features)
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
    _offer_one_hot(env_id, env.observation_space, env_kwargs)
    try:
        layout = state_layout(env.observation_space)
        ActionMap.of(env.action_space)  # what `collect` would refuse, refused here
    except UnsupportedSpaceError as exc:
        raise ScaffoldError(f"`{env_id}`: {exc}") from None
    step = env_step(env)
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
        f"dt = {step[0]!r}     # seconds per step, from {step[1]}" if step is not None
        else f'dt = "{DT_PLACEHOLDER}"   # the env does not say: write the number (its '
             "documentation has it), or delete this line to count time in steps only",
        f"max_episode_steps = {limit}     # the env's own limit; lower it for shorter episodes"
        if isinstance(limit, int) else "# max_episode_steps = 200",
    ]
    if env_kwargs:
        lines.append(f"env_kwargs = {_toml_value(env_kwargs)}")
    else:
        lines.append("# env_kwargs = { }   # keyword arguments for gymnasium.make")
    lines.append('# success = "info.is_success"   # the env\'s own success: a key of the last '
                 'step\'s info ("not info.crashed")')
    first: tuple[str, tuple[float, float] | None] | None = None
    for key, size in layout:
        bounds = _bounds(env.observation_space, key)
        sub = env.observation_space if key == "obs" else env.observation_space.spaces[key]
        shape = tuple(int(n) for n in sub.shape)
        features = feature_names(env, shape)
        lines += _flattened_note(key, shape, features)
        for i in range(size):
            signal, description = _entry(key, i, shape, features)
            lines += ["", "[[signals]]", f'name = "{signal}"', f'source = "{key}[{i}]"']
            bound = bounds[i]
            if bound is not None:
                bound = (_number(bound[0], sub.dtype), _number(bound[1], sub.dtype))
                lines.append(f"bounds = [{bound[0]!r}, {bound[1]!r}]")
            lines.append(f'description = "{description}"')
            if first is None:
                first = (signal, bound)
    if first is None:
        raise ScaffoldError(f"`{env_id}`: the observation has no entries to name")
    signal, first_bound = first
    limit_value = (_round_up(max(abs(first_bound[0]), abs(first_bound[1])))
                   if first_bound else 1.0)
    spec_lines = [
        f"# A spec for {env_id}; `stlc check {name}.stl` checks it, `mbrl run {name}.stl` plans",
        f"# a controller for it. The language: {doc_page('language')}. Some shapes to start "
        "from:",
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


def _offer_one_hot(env_id: str, space: Any, env_kwargs: dict[str, Any]) -> None:
    """A Discrete(n) observation (one state of n, FrozenLake's) is refused with the command
    that observes it one-hot (`stlc/OneHot-v0`, `mbrl.wrappers.one_hot`): n indicators a
    model can learn, where the state's number means nothing to it."""
    from gymnasium import spaces

    if not isinstance(space, spaces.Discrete) or env_id.endswith("OneHot-v0"):
        return
    kwargs = _toml_value({"env_id": env_id, **env_kwargs})
    raise ScaffoldError(
        f"`{env_id}` observes {space}: a state number, which a dynamics model cannot learn "
        f"as a quantity; observe it one-hot ({int(space.n)} entries, 1 at the state), as "
        f"`mbrl init stlc/OneHot-v0 --env-kwargs '{kwargs}' --name {schema_name(env_id)}` "
        "does")


def _flattened_note(key: str, shape: tuple[int, ...], features: list[str] | None) -> list[str]:
    """The schema comment that says how a multi-dimensional Box became flat sources."""
    if len(shape) < 2:
        return []
    last = shape[-1]
    text = (f"`{key}` is a {' x '.join(map(str, shape))} array, flattened row-major (C order, "
            f"numpy's reshape(-1)): {key}[k] is " + (
                f"row k // {last}, column k % {last}" if len(shape) == 2
                else "index numpy.unravel_index(k, shape)") + ".")
    if features:
        text += (f" The columns are the env's features ({', '.join(features)}), so each "
                 "signal is named FEATURE_ROW.")
    return ["", *textwrap.wrap(text, 96, initial_indent="# ", subsequent_indent="# ")]


def _entry(key: str, i: int, shape: tuple[int, ...],
           features: list[str] | None) -> tuple[str, str]:
    """The placeholder name and the description of flat entry `i` of `key`."""
    if len(shape) < 2:
        return f"{key}_{i}", f"{key} entry {i}"
    index = tuple(int(n) for n in np.unravel_index(i, shape))
    where = f"{key} entry {i}: [{', '.join(map(str, index))}] of the {shape} array"
    if features is not None:
        row, column = index
        return f"{features[column]}_{row}", f"{where}, feature {features[column]} of row {row}"
    return f"{key}_{i}", where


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
        from mbrl.extras import make_error_text

        raise ScaffoldError(f"cannot make `{env_id}`: {make_error_text(env_id, exc)}") from None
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
