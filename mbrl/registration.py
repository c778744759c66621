"""One record per task, and the Gymnasium ids this package provides (registered on `import mbrl`).

What goes in: nothing but this table; `register(TaskRecord(...))` adds a task, as Gymnasium's
`register(...)` adds an env. What comes out: `TASKS` (name -> `TaskRecord`), the one home of
every fact about a task that the pipeline, `mbrl reproduce` and the report need: the adapter's
entry point, the shipped spec file, the paper's Table I row, the cheapest measured settings,
whether its success means "no crash", whether its robustness has a proven bound, and the
Gymnasium id this package registers for its env. `mbrl.envs.get_adapter` reads the entry
points, `mbrl.report` the paper rows, `mbrl.reproduce` the rest; the order of `TASKS` is the
order tasks are listed in (`mbrl.envs.available_tasks`), `paper.row` their Table I order.

What goes in: nothing; `import mbrl` calls `register_envs()` (when gymnasium is installed).
What comes out: `gymnasium.make("stlc/ACC-v0")`, `gymnasium.make("stlc/Parking-v0")` and
`gymnasium.make("stlc/AutoTrans-v0")` (an env without a task: `BENCHMARK_ENVS`), or in
one line from a fresh interpreter `gymnasium.make("mbrl:stlc/ACC-v0")` (Gymnasium imports the
module before the colon). Entry points are strings, as highway-env and gymnasium-robotics
register theirs, so registering imports neither highway-env nor the env modules: that happens
in `make`. Linters that flag `import mbrl` as unused are answered by
`gymnasium.register_envs(mbrl)`, Gymnasium 1.x's idiom for it.

The records are the one home of each id's entry point, keyword arguments and time limit; the
env modules (`mbrl/envs/acc.py`, `mbrl/envs/parking.py`) read their ids and constants from here.
Nothing here imports an env, torch or an adapter module: entry points are strings.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

ACC_ID = "stlc/ACC-v0"
"""The adaptive cruise control env (`acc`: highway-env's road, `mbrl/envs/acc.py`).

Examples:
    >>> import gymnasium, mbrl          # `import mbrl` registers the ids
    >>> from mbrl.registration import ACC_ID
    >>> gymnasium.spec(ACC_ID).max_episode_steps
    200
"""
PARKING_ID = "stlc/Parking-v0"
"""highway-env's parking at the paper's settings (`parking`: 100 steps, no walls).

Examples:
    >>> import gymnasium, mbrl
    >>> from mbrl.registration import PARKING_ID
    >>> gymnasium.spec(PARKING_ID).max_episode_steps, gymnasium.spec(PARKING_ID).kwargs
    (100, {'config': {'duration': 20, 'add_walls': False}})
"""
AUTOTRANS_ID = "stlc/AutoTrans-v0"
"""ARCH-COMP's automatic transmission, an env without a task (`mbrl falsify`'s benchmark).

Examples:
    >>> import gymnasium, mbrl
    >>> from mbrl.registration import AUTOTRANS_ID
    >>> gymnasium.spec(AUTOTRANS_ID).entry_point
    'mbrl.envs.autotrans:AutoTransEnv'
"""
ONE_HOT_ID = "stlc/OneHot-v0"
"""Any env with a Discrete(n) observation, observed one-hot (`mbrl.wrappers.one_hot`).

Examples:
    >>> import gymnasium, mbrl
    >>> from mbrl.registration import ONE_HOT_ID
    >>> gymnasium.make(ONE_HOT_ID, env_id="FrozenLake-v1").observation_space
    Box(0.0, 1.0, (16,), float32)
"""

# The paper ran highway-env's parking for 100 steps without walls; since highway-env 1.6
# `duration` counts seconds (0.2 s a step), so 20 s (mbrl/envs/parking.py says more).
PARKING_PAPER_CONFIG: dict[str, Any] = {"duration": 20, "add_walls": False}
PARKING_MAX_EPISODE_STEPS = 100
# The ACC env truncates itself after `duration` (20 s at 10 Hz); the limit makes the length
# visible to callers as `env.spec.max_episode_steps`.
ACC_MAX_EPISODE_STEPS = 200
# The transmission truncates itself after its `horizon` (30 s by default, 50 s at most); the
# limit is the longest episode it offers, 50 s at the default 0.01 s step.
AUTOTRANS_MAX_EPISODE_STEPS = 5000


@dataclass(frozen=True)
class EnvEntry:
    id: str
    entry_point: str
    max_episode_steps: int | None
    kwargs: dict[str, Any] = field(default_factory=dict)
    extra: str = "envs"  # the pip extra that `make` needs


@dataclass(frozen=True)
class PaperRow:
    """A task's row of the paper's Table I (its settings and its reported results)."""

    row: int
    """its place in Table I (1 = the first row): the order of `mbrl reproduce`'s table"""
    n_traj: int
    iterations: int
    samples: int
    horizon: int
    robustness: str
    """as the paper prints it, e.g. `0.069 ± 8e-3`"""
    reward: str
    """the vanilla reward as the paper prints it (`–` where it gives none)"""

    def as_dict(self) -> dict[str, Any]:
        """The row as `results.json` and `summary.json` record it (`paper`)."""
        return {"n_traj": self.n_traj, "iterations": self.iterations, "samples": self.samples,
                "horizon": self.horizon, "robustness": self.robustness, "reward": self.reward}


@dataclass(frozen=True)
class TaskRecord:
    """Everything about one shipped task that is not its code or its schema."""

    name: str
    """the task's name: `mbrl run NAME`, and its schema's (`specs/NAME.schema.toml`)"""
    entry_point: str
    """its adapter class, `"package.module:Class"` (imported only when the task is used)"""
    spec_file: str = ""
    """its spec file among the shipped specs ("" = `NAME.stl`, beside its schema)"""
    paper: PaperRow | None = None
    """its row of the paper's Table I (None: a task the paper does not have)"""
    cheap: dict[str, dict[str, Any]] = field(default_factory=dict)
    """the cheapest settings measured to reach its target (or the best found), as TOML-shaped
    overrides of its Table I config (`mbrl reproduce --settings cheap`; docs/results.md)"""
    crash: bool = False
    """its `success` means "no crash" (`mbrl reproduce` reports a crash rate)"""
    bound: bool = False
    """its robustness has a proven upper bound per start (`mbrl.bounds`; `ρ / bound` rows)"""
    env: EnvEntry | None = None
    """the Gymnasium id this package registers for its env (None: the env is someone else's)"""

    @property
    def spec(self) -> str:
        return self.spec_file or f"{self.name}.stl"


TASKS: dict[str, TaskRecord] = {}
"""name -> record, in the order tasks are listed; `register` adds one"""


def register(record: TaskRecord) -> TaskRecord:
    """Add (or replace) the record of `record.name`."""
    TASKS[record.name] = record
    return record


# Each `cheap` is cited from docs/results.md, the task's section (and the "Measured" notes in
# mbrl/configs/<task>.toml).
register(TaskRecord(
    "cartpole", "mbrl.envs.cartpole:CartPoleAdapter",
    paper=PaperRow(1, 2000, 5, 1000, 10, "0.069 ± 8e-3", "200.0 ± 0"),
    # "cma-vec with 5x3000 samples (2x64, H = 60) ... 27/30": every satisfiable start of
    # 1000-1029; the same rollouts a step as 10 x 1500 with elitism and the last 8 generations
    # local (sigma 0.3), the best of issue 15's screen (CartPole section, "Against the bound")
    cheap={"train": {"hidden": [64, 64]},
           "plan": {"horizon": 60, "iterations": 10, "samples": 1500, "optimizer": "cma-vec",
                    "elitism": True, "refine_std": 0.3, "refine_generations": 8}},
    bound=True))
register(TaskRecord(
    "mountaincar", "mbrl.envs.mountaincar:MountainCarAdapter",
    paper=PaperRow(2, 2000, 2, 1000, 50, "0.047 ± 1e-3", "89.06 ± 4.57"),
    # "cheap: action repeat 20, H=100, 2x200": 100 held-action trajectories, 30/30
    # (trained with the model defaults, not the paper config's 4-epoch budget for 2.0 M steps)
    cheap={"collect": {"n_traj": 100, "action_repeat": 20},
           "train": {"batch_size": 256, "max_epochs": 100, "patience": 10},
           "plan": {"horizon": 100, "iterations": 2, "samples": 200}}))
register(TaskRecord(
    "fetchreach", "mbrl.envs.fetchreach:FetchReachAdapter",
    paper=PaperRow(3, 2000, 7, 500, 10, "0.067 ± 6e-3", "–"),
    cheap={"plan": {"iterations": 3, "samples": 100}}))  # "cheaper": 3 x 100, 30/30 success
register(TaskRecord(
    "parking", "mbrl.envs.parking:ParkingAdapter",
    paper=PaperRow(5, 400, 5, 5, 5, "1.69e-2 ± 3.8e-3", "–"),
    cheap={"plan": {"horizon": 10, "iterations": 5, "samples": 50}},  # "H 10, 5 x 50": 30/30
    env=EnvEntry(PARKING_ID, "mbrl.envs.parking:FastParkingEnv", PARKING_MAX_EPISODE_STEPS,
                 {"config": PARKING_PAPER_CONFIG})))
register(TaskRecord(
    "acc", "mbrl.envs.acc:AccAdapter",
    paper=PaperRow(4, 400, 7, 500, 2, "7.679 ± 5.47", "–"),
    cheap={"plan": {"horizon": 20, "iterations": 3, "samples": 100}},  # "H 20, 3 x 100": 30/30
    crash=True,  # docs/results.md, ACC: crash rate = 1 - success
    env=EnvEntry(ACC_ID, "mbrl.envs.acc:AccEnv", ACC_MAX_EPISODE_STEPS)))


BENCHMARK_ENVS: tuple[EnvEntry, ...] = (
    # ARCH-COMP's automatic transmission (issue 25): an env to falsify specs on, not an MBRL
    # task, so it has no TaskRecord; its schema and specs are specs/autotrans.*
    EnvEntry(AUTOTRANS_ID, "mbrl.envs.autotrans:AutoTransEnv", AUTOTRANS_MAX_EPISODE_STEPS,
             extra="mbrl"),
    # a Discrete(n) observation as n indicators (`env_kwargs = { env_id = "FrozenLake-v1" }`):
    # what `mbrl init` offers for such an env; the wrapped env keeps its own time limit
    EnvEntry(ONE_HOT_ID, "mbrl.wrappers.one_hot:make_one_hot", None, extra="mbrl"),
)
"""the Gymnasium ids of envs that no shipped task drives"""


def paper_tasks() -> tuple[str, ...]:
    """The tasks of Table I, in its order (cartpole ... parking)."""
    rows = sorted((r.paper.row, name) for name, r in TASKS.items() if r.paper is not None)
    return tuple(name for _, name in rows)


def envs() -> tuple[EnvEntry, ...]:
    """The Gymnasium ids of the records and of `BENCHMARK_ENVS`, in the order Gymnasium gets
    them (ACC, AutoTrans, OneHot, Parking)."""
    entries = [r.env for r in TASKS.values() if r.env is not None] + list(BENCHMARK_ENVS)
    return tuple(sorted(entries, key=lambda e: e.id))


def register_envs() -> None:
    """Register every record's Gymnasium id; idempotent, imports no env module.

    Examples:
        >>> import gymnasium, mbrl                  # `import mbrl` has called it already
        >>> from mbrl.registration import register_envs
        >>> register_envs()                         # a second call changes nothing
        >>> sorted(i for i in gymnasium.registry if i.startswith("stlc/"))
        ['stlc/ACC-v0', 'stlc/AutoTrans-v0', 'stlc/OneHot-v0', 'stlc/Parking-v0']
    """
    import gymnasium as gym

    for entry in envs():
        if entry.id not in gym.registry:
            gym.register(id=entry.id, entry_point=entry.entry_point,
                         max_episode_steps=entry.max_episode_steps,
                         kwargs={k: dict(v) if isinstance(v, dict) else v
                                 for k, v in entry.kwargs.items()})
