"""Experiment configuration: one dataclass per stage, a docstring under every field (CleanRL).

What goes in: a task's TOML file (`mbrl/configs/<task>.toml`, the paper's Table I values as
defaults) or a user's own file with the same sections, then command-line overrides.
What comes out: a `RunConfig` whose sections go to `collect`, `train_model`, the planner and
`evaluate`. The field docstrings are read from this source to become the `--help` of every
flag, so the documentation cannot drift from the code. Nothing here imports torch, so
`mbrl --help` works without the `mbrl` extra.

File format::

    task = "cartpole"
    [collect]   # CollectConfig fields
    [train]     # TrainConfig fields (the dynamics model, `mbrl.model`)
    [plan]      # PlanConfig fields
    [plan.options]  # the optimiser's own options (`mbrl.optim`: each declares its own)
    [evaluate]  # EvalConfig fields

Unknown sections or keys, values of the wrong type or out of range (non-finite numbers,
negative seeds, unknown activations), a `task` other than the command's, and a file that is not
UTF-8 TOML (or nested too deeply, or over 1 MiB) are errors (`ConfigError`) naming the file and
the key, with close matches.
"""

from __future__ import annotations

import ast
import difflib
import inspect
import itertools
import math
import os
import stat
import textwrap
import tomllib
import typing
from dataclasses import asdict, dataclass, field, fields, replace
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any


class ConfigError(Exception):
    """A config file or override that does not fit the config dataclasses."""


ACTIVATIONS = ("relu", "tanh", "silu")
"""the hidden activations `mbrl.model.DynamicsModel` knows"""

@dataclass
class TrainConfig:
    """How the dynamics model is built and trained."""

    hidden: list[int] = field(default_factory=lambda: [200, 200])
    """hidden layer widths of the MLP (the paper: two layers of 200)"""
    activation: str = "relu"
    """hidden activation: relu, tanh or silu"""
    lr: float = 1e-3
    """Adam learning rate"""
    weight_decay: float = 0.0
    """Adam weight decay"""
    batch_size: int = 256
    """mini-batch size"""
    max_epochs: int = 100
    """upper bound on passes over the training split"""
    patience: int = 10
    """stop after this many epochs without a better validation loss"""
    min_epochs: int = 0
    """never stop early before this many epochs (a model still learning slowly)"""
    ensemble: int = 1
    """members of a probabilistic ensemble (PETS, `mbrl.ensemble`; 1 = the deterministic MLP)"""
    normalise: str = "std"
    """how inputs and deltas are scaled: `std` (mean, standard deviation) or `robust` (median,
    1.4826 x median absolute deviation: a few outlier transitions do not squash the rest)"""
    val_fraction: float = 0.1
    """share of the transitions held out for validation"""
    train_seed: int = 0
    """seed of the split, the initial weights and the batch order"""


@dataclass
class CollectConfig:
    """Algorithm 1: the random controller that produces the training data."""

    n_traj: int = 2000
    """number of random-controller trajectories (Table I: N_traj)"""
    collect_seed: int = 0
    """seed of the actions; trajectory i is reset with collect_seed + i"""
    action_repeat: int = 1
    """hold each uniform random action for this many steps (1 = the paper's controller)"""
    max_steps: int = 0
    """cut each trajectory after this many steps (0 = the env's own time limit)"""
    rounds: int = 1
    """`mbrl run` only: on-policy rounds. Round 1 trains on the random data; each later round
    runs `onpolicy_episodes` MPC episodes with the last round's model (seeds of their own, never
    the evaluation's), adds their transitions to the data and trains again (1 = the paper)"""
    onpolicy_episodes: int = 10
    """MPC episodes each on-policy round adds (`rounds` > 1)"""
    onpolicy_repeat: int = 1
    """copies of each on-policy episode in the data (the random data can dwarf them)"""


@dataclass
class PlanConfig:
    """Algorithm 2: receding-horizon MPC over the learned model.

    Examples:
        >>> from mbrl.config import PlanConfig
        >>> plan = PlanConfig(horizon=30, optimizer="cma-vec", options={"sampler": "numpy"})
        >>> plan.horizon, plan.iterations, plan.samples           # the rest are the defaults
        (30, 5, 1000)
    """

    horizon: int = 10
    """planning horizon H in steps (Table I: H)"""
    iterations: int = 5
    """optimiser generations per control step (Table I: N_iter)"""
    samples: int = 1000
    """action sequences sampled per generation (Table I: N_samples)"""
    optimizer: str = "cma"
    """optimiser behind the planner: cma (pycma) or another name mbrl.optim knows"""
    history: bool = False
    """score the executed history followed by the prediction, not the prediction alone"""
    spec: str = ""
    """which spec to optimise: a name in the task's own .stl file ("" = its only spec), or
    FILE.stl[:NAME], a spec of your own file over the task's schema"""
    score_current: bool = True
    """score the current state with the H predictions (the paper); --no-score-current scores the
    predictions alone, so a margin the current state has already lost cannot flatten the fitness"""
    smooth: float = 0.0
    """soft min/max temperature of the planner's objective (0 = the exact robustness, as in the
    paper; evaluation always scores the exact one)"""
    plan_seed: int = 0
    """seed of the optimiser (each episode adds its own seed)"""
    init_std: float = 0.5
    """the optimiser's initial step size in the normalised action box [-1, 1]"""
    elitism: bool = False
    """put the previous step's best plan, shifted by one step, into the first generation, so a
    step's best plan is never worse under the model than the last one shifted"""
    refine_std: float = 0.0
    """run the last `refine_generations` generations as a local search around the best plan so
    far, with this step size in the normalised box (0 = every generation from the optimiser)"""
    refine_generations: int = 1
    """how many of the last generations `refine_std` makes local (never the first)"""
    gradient_steps: int = 0
    """after the generations, this many Adam steps on the best plan with the objective's gradient
    through the model; kept only where the robustness rises (0 = none)"""
    gradient_lr: float = 0.05
    """Adam's learning rate for `gradient_steps`, in the normalised action box [-1, 1]"""
    particles: int = 0
    """rollouts per candidate, whose robustness is averaged (PETS' trajectory sampling: with an
    ensemble each particle follows one member; 0 = the model's member count, 1 for the MLP)"""
    options: dict[str, Any] = field(default_factory=dict)
    """the optimiser's own options by name (`[plan.options]`; each optimiser declares its own,
    docs/mbrl.md); no flag: set them in a config file"""


@dataclass
class EvalConfig:
    """Evaluation: K closed-loop episodes on distinct seeds."""

    episodes: int = 30
    """number of evaluation episodes K (the paper: 30)"""
    eval_seed: int = 1000
    """episode k is reset with eval_seed + k (far from the collection seeds)"""
    workers: int = 1
    """episodes run in parallel in this many local processes (1 = in this process)"""
    episode_steps: int = 0
    """cut each episode after this many steps (0 = the env's own time limit)"""


SECTIONS: dict[str, type[Any]] = {
    "collect": CollectConfig, "train": TrainConfig, "plan": PlanConfig, "evaluate": EvalConfig,
}


@dataclass
class RunConfig:
    """Everything one `mbrl run` needs."""

    task: str
    collect: CollectConfig = field(default_factory=CollectConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    plan: PlanConfig = field(default_factory=PlanConfig)
    evaluate: EvalConfig = field(default_factory=EvalConfig)

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data; `plan.options` only where there are some, so a config
        without them gives the same record (`results.json`, `stages.json`) as before them."""
        data = asdict(self)
        if not data["plan"]["options"]:
            del data["plan"]["options"]
        return data

    def to_toml(self) -> str:
        """The resolved config as TOML (written into every run directory)."""
        lines = [f'task = "{self.task}"']
        for section in SECTIONS:
            lines.append(f"\n[{section}]")
            tables = []
            for key, value in asdict(getattr(self, section)).items():
                if isinstance(value, dict):  # a sub-table (`[plan.options]`), when not empty
                    tables += [f"\n[{section}.{key}]"] * bool(value) + [
                        f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()]
                else:
                    lines.append(f"{key} = {_toml_value(value)}")
            lines += tables
        return "\n".join(lines) + "\n"


def _toml_key(key: str) -> str:
    bare = key and all(c.isascii() and (c.isalnum() or c in "-_") for c in key)
    return key if bare else _toml_value(key)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}"
                                for k, v in value.items()) + " }" if value else "{}"
    return repr(value)


@cache
def field_docs(cls: type[Any]) -> dict[str, str]:
    """The docstring under each field of a dataclass, read from its source."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, after in itertools.pairwise(body):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)):
            docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def field_types(cls: type[Any]) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in fields(cls)}


def coerce(value: Any, kind: Any, where: str) -> Any:
    """Check (and widen int -> float) one value against a field type."""
    origin = typing.get_origin(kind)
    if origin is list:
        (item,) = typing.get_args(kind)
        if not isinstance(value, list):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        return [coerce(v, item, where) for v in value]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if kind is int and isinstance(value, bool):
        raise ConfigError(f"{where}: expected an integer, got {value!r}")
    if not isinstance(value, kind):
        raise ConfigError(f"{where}: expected {kind.__name__}, got {value!r}")
    return value


def _suggest(name: str, known: list[str]) -> str:
    close = difflib.get_close_matches(name, known, n=1)
    return f"; did you mean `{close[0]}`?" if close else \
        f"; expected one of {', '.join(f'`{k}`' for k in known)}"


def from_data(data: dict[str, Any], where: str, base: RunConfig | None = None) -> RunConfig:
    """Apply TOML-shaped data onto `base` (or the defaults), checking every key and type."""
    task = data.get("task", base.task if base else None)
    if not isinstance(task, str):
        raise ConfigError(f"{where}: `task` must be a task name such as \"cartpole\"")
    config = base or RunConfig(task)
    config = replace(config, task=task)
    for key, value in data.items():
        if key == "task":
            continue
        if key not in SECTIONS:
            raise ConfigError(f"{where}: unknown section `{key}`{_suggest(key, [*SECTIONS])}")
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: `{key}` must be a table (`[{key}]`)")
        cls = SECTIONS[key]
        types = field_types(cls)
        changes = {}
        for name, v in value.items():
            if name not in types:
                raise ConfigError(f"{where}: unknown key `{key}.{name}`"
                                  + _suggest(name, list(types)))
            if typing.get_origin(types[name]) is dict:  # `[plan.options]`: a table
                if not isinstance(v, dict):
                    raise ConfigError(f"{where}: `{key}.{name}` must be a table "
                                      f"(`[{key}.{name}]`)")
                changes[name] = dict(v)
                continue
            changes[name] = coerce(v, types[name], f"{where}: `{key}.{name}`")
        config = replace(config, **{key: replace(getattr(config, key), **changes)})
        if key == "plan" and "options" in value:
            config = replace(config, plan=replace(
                config.plan, options=_checked_options(config.plan, f"{where}: ")))
    return config


def _checked_options(plan: PlanConfig, where: str = "") -> dict[str, Any]:
    """`plan.options` checked against what `plan.optimizer` declares (`mbrl.optim`), as a
    `ConfigError` naming the key; an unknown optimizer is `validate`'s to report."""
    from mbrl.optim import OPTIMIZERS, check_optimizer

    if plan.optimizer not in OPTIMIZERS:
        return plan.options
    try:
        return check_optimizer(plan.optimizer, plan.options)
    except ValueError as exc:
        raise ConfigError(f"{where}`plan.options`: {exc}") from None


DEFAULT_CONFIG = "default"
"""the shipped config of a task without one of its own (`mbrl/configs/default.toml`)"""


def default_config_path(task: str) -> Path | None:
    """`mbrl/configs/TASK.toml` for a shipped task, else None."""
    if not task.isidentifier():
        return None
    candidate = Path(str(resources.files("mbrl") / "configs" / f"{task}.toml"))
    return candidate if candidate.is_file() else None


def load_config(task: str | None = None, path: str | Path | None = None, *,
                defaults: str | None = None) -> RunConfig:
    """The task's shipped defaults, then the user's file on top (either may be absent).

    `defaults` names the shipped config to start from (default: the task's own); a task with
    none, such as a user's `.stl` file, starts from `mbrl/configs/default.toml`. A file whose
    `task` names another task than `task` is an error (`ConfigError`), not silently applied to
    the wrong task or ignored.
    """
    config: RunConfig | None = None
    if path is not None:
        data = _read(Path(path))
        named = data.get("task")
        if named is not None and not isinstance(named, str):
            raise ConfigError(f"{path}: `task` must be a task name such as \"cartpole\"")
        if task is not None and named is not None and named != task:
            raise ConfigError(f"{path}: the file is for task `{named}`, but the command names "
                              f"`{task}`; remove `task` from the file or run it for `{named}`")
        task = task or named
        if not isinstance(task, str):
            raise ConfigError(f"{path}: name the task (`task = \"cartpole\"`) or pass it")
    if task is None:
        raise ConfigError("no task given")
    shipped = default_config_path(defaults or task) or default_config_path(DEFAULT_CONFIG)
    config = from_data(_read(shipped), str(shipped)) if shipped else RunConfig(task)
    config = replace(config, task=task)
    if path is not None:
        config = from_data(data, str(path), config)
        config = replace(config, task=task)
    return config


def config_sources(task: str, path: str | Path | None = None, *,
                   defaults: str | None = None) -> list[str]:
    """Where `load_config` takes its settings from, in order (for `mbrl run` to print)."""
    shipped = default_config_path(defaults or task)
    sources = [f"mbrl/configs/{shipped.name}" if shipped else
               f"mbrl/configs/{DEFAULT_CONFIG}.toml (the defaults of a task without its own)"]
    if path is not None:
        sources.append(str(path))
    return sources


MAX_CONFIG_BYTES = 1 << 20
"""a config file is a few hundred bytes; anything above 1 MiB is not one"""


def _read(path: Path) -> dict[str, Any]:
    """The TOML table of `path`; every way a file can be unreadable is a `ConfigError`."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):  # a FIFO or a device would block or run on
            raise ConfigError(f"cannot read config `{path}`: not a regular file")
        with open(path, "rb") as fh:
            raw = fh.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"cannot read config `{path}`: {exc.strerror or exc}") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{path}: larger than {MAX_CONFIG_BYTES >> 20} MiB; not a config file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                          f"{exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{path}: invalid TOML: nested too deeply") from None


def flag_fields() -> list[tuple[str, str, Any, str]]:
    """`(section, field, type, doc)` for every config field; each becomes `--field-name`."""
    out = []
    for section, cls in SECTIONS.items():
        docs = field_docs(cls)  # type: ignore[arg-type]  # classes are hashable
        for name, kind in field_types(cls).items():
            if typing.get_origin(kind) is not dict:  # a table (`[plan.options]`) has no flag
                out.append((section, name, kind, docs.get(name, "")))
    names = [n for _, n, _, _ in out]
    assert len(names) == len(set(names)), "config field names must be unique across sections"
    return out


def apply_overrides(config: RunConfig, overrides: dict[str, Any]) -> RunConfig:
    """`{field: value}` for flag values the user gave (None = not given)."""
    for section, name, _, _ in flag_fields():
        value = overrides.get(name)
        if value is not None:
            config = replace(config, **{section: replace(getattr(config, section),
                                                         **{name: value})})
    return config


_POSITIVE = ("n_traj", "action_repeat", "batch_size", "max_epochs", "horizon", "iterations",
             "episodes", "workers", "refine_generations", "rounds", "onpolicy_episodes",
             "ensemble",
             "onpolicy_repeat")

RUN_ONLY = ("rounds", "onpolicy_episodes", "onpolicy_repeat")
"""settings only `mbrl run` acts on (no flag on the other commands; `mbrl reproduce`, whose
configs are the shipped ones, runs one round)"""
_NON_NEGATIVE = ("max_steps", "patience", "min_epochs", "particles", "episode_steps",
                 "weight_decay", "smooth",
                 "collect_seed", "train_seed", "plan_seed", "eval_seed", "refine_std",
                 "gradient_steps")


NORMALISERS = ("std", "robust")
"""`train.normalise`'s choices (`mbrl.model.DynamicsModel.set_normalisers`)"""

MAX_WIDTH = 65536
"""the widest hidden layer accepted: two such layers already hold 4 * 2^32 bytes of weights"""


def validate(config: RunConfig) -> RunConfig:
    """Range checks the types cannot express; every problem in one `ConfigError`."""
    problems = []
    for section in SECTIONS:
        for key, value in asdict(getattr(config, section)).items():
            if isinstance(value, float) and not math.isfinite(value):
                problems.append(f"`{section}.{key}` must be a finite number, not {value}")
                continue
            if key in _POSITIVE and value < 1:
                problems.append(f"`{section}.{key}` must be at least 1, not {value}")
            if key in _NON_NEGATIVE and value < 0:
                problems.append(f"`{section}.{key}` must not be negative, not {value}")
    if config.plan.history and not config.plan.score_current:
        problems.append("`plan.history` needs `plan.score_current` (the history ends at the "
                        "current state)")
    if config.plan.samples < 2:
        problems.append(f"`plan.samples` must be at least 2, not {config.plan.samples}")
    if not 0 < config.train.val_fraction < 1:
        problems.append("`train.val_fraction` must be between 0 and 1")
    if not config.train.lr > 0:
        problems.append("`train.lr` must be positive")
    for key in ("init_std", "gradient_lr"):
        if not getattr(config.plan, key) > 0:
            problems.append(f"`plan.{key}` must be positive")
    if any(not 1 <= h <= MAX_WIDTH for h in config.train.hidden):
        problems.append(f"`train.hidden` widths must be between 1 and {MAX_WIDTH}")
    if config.train.normalise not in NORMALISERS:
        problems.append(f"`train.normalise` must be one of {', '.join(NORMALISERS)}, not "
                        f"`{config.train.normalise}`")
    if config.train.activation not in ACTIVATIONS:
        close = difflib.get_close_matches(config.train.activation, ACTIVATIONS, n=1)
        problems.append(f"`train.activation`: unknown activation `{config.train.activation}` "
                        f"(known: {', '.join(ACTIVATIONS)})"
                        + (f"; did you mean `{close[0]}`?" if close else ""))
    from mbrl.optim import check_optimizer_name

    try:
        check_optimizer_name(config.plan.optimizer)
    except ValueError as exc:
        problems.append(f"`plan.optimizer`: {exc}")
    else:
        try:  # again after the flags: `--optimizer` may name one without these options
            config = replace(config, plan=replace(config.plan,
                                                  options=_checked_options(config.plan)))
        except ConfigError as exc:
            problems.append(str(exc))
    if problems:
        raise ConfigError("; ".join(problems))
    return config
