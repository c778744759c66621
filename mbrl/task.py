"""`mbrl.Task`: a spec file (or a shipped task) to a controller, in a few lines of Python.

What goes in: the path of your `.stl` file (its `schema` line finds the schema, which names the
env), or a shipped task's name, and any setting of `mbrl run --help` as a keyword.
What comes out: a `Task` holding the adapter and the settings, whose methods are the pipeline's
stages, in order:

    import mbrl
    task = mbrl.Task.from_spec("my_task/pendulum.stl", n_traj=100, horizon=20)
    data = task.collect()                 # Algorithm 1: random-controller transitions
    model = task.train(data)              # the dynamics model (normalised deltas)
    episodes = task.evaluate(model)       # Algorithm 2: MPC episodes, scored by the spec
    print(task.table(episodes))           # the result row, as `mbrl run` prints it

`task.planner(model)` is the receding-horizon controller itself (`act(state) -> action`), for
your own loop. Nothing is written to disk: `task.save(data, path)` and `mbrl run` do that.

A `Task` is also what the command line resolves once per process and hands down: `mbrl.cli`
builds it (`Task.resolve`: the adapter, with its schema and probe env, made once; the spec file
read and checked once; the settings from the task's config, `--config` and the flags), and
`mbrl.stages`' collect, train and evaluate, the evaluation's jobs and its progress bar all
read it instead of resolving the task's name again. `mbrl reproduce` makes one per run, over
one adapter per task (`Task(adapter, config)`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mbrl.config import RunConfig, apply_overrides, flag_fields, load_config, validate
from mbrl.envs import TaskAdapter, get_adapter


@dataclass
class Task:
    """A task's adapter (env + schema + spec file) and its settings (`RunConfig`).

    The spec is read and checked once (`from_spec`), then compiled once for scoring (`kernel`)
    and once for planning (the torch objective every planner of this task shares).

    Examples:
        >>> import mbrl
        >>> task = mbrl.Task.from_spec("cartpole", n_traj=2)  # or "my_task/pendulum.stl"
        >>> task.name, task.spec.name, task.config.collect.n_traj
        ('cartpole', 'balance', 2)
        >>> task.adapter.schema.names
        ('x', 'x_dot', 'theta', 'theta_dot')
    """

    adapter: TaskAdapter
    config: RunConfig
    spec: Any = None
    """the checked `stlc.Spec` the task optimises (`config.plan.spec` of `adapter`'s file)"""

    def __post_init__(self) -> None:
        from mbrl.spec import load_spec

        if self.spec is None:
            self.spec = load_spec(self.adapter, self.config.plan.spec)
        self._kernel: Any = None
        self._objective: Any = None

    @classmethod
    def resolve(cls, task: str, config: str | Path | None = None,
                overrides: Mapping[str, Any] | None = None) -> Task:
        """The task named `task` (a shipped name or a `.stl` file) with its settings: the
        task's shipped config (or `mbrl/configs/default.toml` for your own file), then the
        TOML file `config`, then `overrides` (`{field: value}`, None = not given), validated;
        the adapter made and the spec checked on the way, each once."""
        adapter = get_adapter(task)  # unknown tasks and unusable schemas fail here, located
        run = load_config(task, config, defaults=cls.config_name(adapter))
        run = validate(apply_overrides(run, dict(overrides or {})))
        return cls(adapter, run)  # a spec that does not check fails here, before any work

    @staticmethod
    def config_name(adapter: TaskAdapter) -> str | None:
        """The shipped config a task starts from: a shipped task's own, None for the generic
        adapter of your own file (`mbrl/configs/default.toml`)."""
        return adapter.name if type(adapter) is not TaskAdapter else None

    @property
    def name(self) -> str:
        """The task as the command line names it (`config.task`)."""
        return self.config.task

    @classmethod
    def from_spec(cls, spec: str | Path, *, config: str | Path | None = None,
                  **settings: Any) -> Task:
        """The task of a `.stl` file, or of a shipped task's name (`"cartpole"`).

        Settings start from the task's shipped config (or `mbrl/configs/default.toml` for
        your own file), then `config` (a TOML file), then `settings`: any field of
        `mbrl run --help` by its name (`n_traj=100`, `horizon=30`, `spec="swing_up"`).
        """
        known = {name for _, name, _, _ in flag_fields()}
        unknown = sorted(set(settings) - known)
        if unknown:
            raise TypeError(f"unknown settings {', '.join(unknown)}; the settings are the "
                            f"fields of `mbrl run --help`: {', '.join(sorted(known))}")
        return cls.resolve(str(spec), config, settings)

    @property
    def kernel(self) -> Any:
        """The spec, compiled for numpy (the exact robustness that scores an episode)."""
        from mbrl.spec import compile_spec

        if self._kernel is None:
            self._kernel = compile_spec(self.spec, "numpy")
        return self._kernel

    def collect(self, *, progress: bool = False) -> Any:
        """Random-controller transitions (`mbrl.data.Dataset`), as `mbrl collect` gathers."""
        from mbrl.data import collect

        c = self.config.collect
        return collect(self.adapter, c.n_traj, c.collect_seed, action_repeat=c.action_repeat,
                       max_steps=c.max_steps or None, progress=progress)

    def save(self, dataset: Any, path: str | Path, *, overwrite: bool = False) -> Path:
        """Write a dataset as `mbrl collect` does (atomic; never over a file unless asked)."""
        from mbrl.data import save_dataset

        return save_dataset(dataset, path, overwrite=overwrite)

    def train(self, dataset: Any, *, progress: bool = False) -> Any:
        """The dynamics model (`mbrl.model.DynamicsModel`) fitted to `dataset`."""
        from mbrl.model import train_model

        result = train_model(dataset, self.config.train, model_action=self.adapter.model_action,
                             model_inputs=list(self.adapter.model_inputs),
                             model_targets=list(self.adapter.model_targets), progress=progress)
        return result.model

    def planner(self, model: Any, *, seed: int = 0) -> Any:
        """The MPC controller over `model`: `planner.act(state)` -> the next action."""
        from mbrl.planning import make_planner, plan_objective

        plan = self.config.plan
        if self._objective is None:
            self._objective = plan_objective(self.adapter, self.spec, smooth=plan.smooth,
                                             score_current=plan.score_current)
        return make_planner(self.adapter, model, plan, seed, objective=self._objective)

    def evaluate(self, model: Any, *, episodes: int | None = None) -> list[Any]:
        """Closed-loop episodes (`mbrl.evaluate.EpisodeResult`) on the evaluation seeds."""
        from mbrl.episode import run_episode

        e, kernel = self.config.evaluate, self.kernel
        count = e.episodes if episodes is None else episodes
        results = []
        for k in range(count):
            seed = e.eval_seed + k
            results.append(run_episode(self.adapter, self.planner(model, seed=seed), kernel,
                                       seed, max_steps=e.episode_steps,
                                       history=self.config.plan.history))
        return results

    def table(self, episodes: list[Any]) -> str:
        """The result row, beside the settings that made it (markdown, as `mbrl run`)."""
        from mbrl.report import markdown_table, summarise

        c = self.config
        cfg = {"n_traj": c.collect.n_traj, "iterations": c.plan.iterations,
               "samples": c.plan.samples, "horizon": c.plan.horizon}
        return markdown_table([("ours", cfg, summarise(episodes))], self.adapter.name)


__all__ = ["Task"]
