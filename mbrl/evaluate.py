"""Closed-loop evaluation: K episodes of MPC on the real env, each on its own seed.

What goes in: a task adapter, a trained `DynamicsModel` checkpoint, a `PlanConfig` and an
`EvalConfig` (episode k is reset with `eval_seed + k` and plans with seed `plan_seed + k`).
What comes out: one `EpisodeResult` per episode (executed states, vanilla reward, the numpy
kernel's robustness of the executed trajectory at t = 0, the env's own success, wall time and
CPU time).
Their report (the summary, `results.json`, the markdown beside the paper's Table I row,
`trajectories.npz`) is `mbrl.report`'s.

Episodes are independent, so `evaluate(..., workers=n)` runs them in a local process pool
(`spawn`, one torch thread each); the results are identical to the sequential run because each
episode depends only on its seed. The objective the planner maximises is the task's compiled
torch kernel over the predicted trace's signals (`adapter.signals`, `plan_objective`).

The spec is read and checked once (`load_spec`, by `mbrl.stages.do_evaluate` or `evaluate`)
and travels as the checked `stlc` spec object inside each `EpisodeJob` (it pickles); each
process compiles it once, on its first episode, into the numpy kernel that scores episodes and
the torch objective that every episode's planner shares.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from mbrl.config import PlanConfig
from mbrl.envs import TaskAdapter, get_adapter


class SpecNotFoundError(LookupError):
    """The plan names a spec the task's `.stl` file does not hold."""


class Planner(Protocol):
    def reset(self) -> None: ...
    def act(self, state: np.ndarray, history: np.ndarray | None = None) -> np.ndarray: ...


class Kernel(Protocol):
    def __call__(self, trace: Any) -> Any: ...


@dataclass
class EpisodeResult:
    seed: int
    steps: int
    reward: float
    robustness: float
    success: bool | None
    seconds: float
    states: np.ndarray = field(repr=False)
    """(T + 1, S) executed states, the initial one first"""
    actions: np.ndarray = field(repr=False)
    """(T, A) executed planner actions"""
    cpu_seconds: float = 0.0
    """the CPU time of the process that ran the episode (`time.process_time`): with one torch
    thread, the time on one core, which a loaded box does not inflate as it does `seconds`"""

    @property
    def satisfied(self) -> bool:
        return self.robustness > 0

    def row(self) -> dict[str, Any]:
        return {"seed": self.seed, "steps": self.steps, "reward": self.reward,
                "robustness": self.robustness, "satisfied": self.satisfied,
                "success": self.success, "seconds": round(self.seconds, 3),
                "seconds_per_step": round(self.seconds / max(self.steps, 1), 4),
                "cpu_seconds": round(self.cpu_seconds, 3),
                "cpu_seconds_per_step": round(self.cpu_seconds / max(self.steps, 1), 5)}


def split_spec(spec: str) -> tuple[str | None, str]:
    """`"file.stl:NAME"` -> (`"file.stl"`, `"NAME"`); `"file.stl"` -> (file, ""); `"NAME"` ->
    (None, NAME): a `--spec` is a spec of the task's own file or one of a file of yours."""
    path, _, name = spec.rpartition(":")
    if path.endswith(".stl") and name.isidentifier():
        return path, name
    if spec.endswith(".stl"):
        return spec, ""
    return None, spec


def load_spec(adapter: TaskAdapter, spec: str = "") -> Any:
    """The spec the task optimises, checked against the adapter's schema.

    `spec` is a name in the task's own `.stl` file (default: the adapter's `spec_name`, else
    the file's only spec), or `FILE.stl[:NAME]`, a spec of your own file, which must name the
    task's schema (`schema cartpole`) so that its signals are the adapter's.
    """
    import stlc
    from stlc import Diagnostic, StlError

    path, name = split_spec(spec)
    if path is None:
        spec_path, name = adapter.spec_path, name or adapter.spec_name or ""
    else:
        spec_path = Path(path)
        if not spec_path.is_file():
            raise SpecNotFoundError(f"--spec: no spec file `{spec_path}`")
    program = stlc.load(spec_path)
    if path is not None and (program.schema.name != adapter.schema.name
                             or program.schema.names != adapter.schema.names):
        raise StlError([Diagnostic(
            "E0406", f"`{spec_path}` is over schema `{program.schema.name}`, but task "
            f"`{adapter.name}` has schema `{adapter.schema.name}` ({adapter.schema_path})",
            path=str(spec_path),
            help=f"start the file with `schema {adapter.schema.name}` to use its signals")])
    try:
        return program.spec(name or None)
    except KeyError as exc:
        raise SpecNotFoundError(f"{spec_path}: {exc.args[0]}") from None


def compile_spec(spec: Any, backend: str = "numpy", smooth: float = 0.0) -> Kernel:
    """A checked spec (`load_spec`) compiled; `smooth` 0 is the exact min/max."""
    import stlc

    kernel: Kernel = stlc.compile(spec, backend=backend, smooth=smooth or None)  # type: ignore[arg-type]
    return kernel


def compile_kernel(adapter: TaskAdapter, spec_name: str = "", backend: str = "numpy",
                   smooth: float = 0.0) -> Kernel:
    """`load_spec` then `compile_spec`: the spec named as `--spec` takes it, compiled."""
    return compile_spec(load_spec(adapter, spec_name), backend, smooth)


def plan_objective(adapter: TaskAdapter, spec: Any, *, smooth: float = 0.0,
                   score_current: bool = True) -> Callable[[Any], Any]:
    """What the planner maximises (`plan.smooth`, `plan.score_current`): `spec` compiled for
    torch, over the signals of a batch of predicted traces `(N, H + 1, S)` (the executed
    history before them with `plan.history`)."""
    kernel = compile_spec(spec, "torch", smooth)

    # trace[:, 0] is the current state: already fixed, so with `score_current=False` the
    # fitness ranks plans by what they can still change
    first = 0 if score_current else 1

    def objective(trace: Any) -> Any:
        return kernel(adapter.signals(trace[:, first:]))

    return objective


def make_planner(adapter: TaskAdapter, model: Any, plan: PlanConfig, seed: int,
                 objective: Callable[[Any], Any] | None = None) -> Planner:
    """The paper's MPC: the model fed the applied action, scored by `objective` (default: the
    plan's spec, read and compiled now, `plan_objective`)."""
    from mbrl.planner import MPCPlanner

    if objective is None:
        objective = plan_objective(adapter, load_spec(adapter, plan.spec), smooth=plan.smooth,
                                   score_current=plan.score_current)

    # The applied action (clipped, or a Discrete action's point) is elementwise, so it is
    # mapped once a generation (`action_map`) rather than once a step of the rollout.
    planner: Planner = MPCPlanner(model.predict, objective, adapter.action_low,
                                  adapter.action_high, plan.horizon, plan.iterations,
                                  plan.samples, optimizer=plan.optimizer,
                                  seed=plan.plan_seed + seed, include_history=plan.history,
                                  action_map=adapter.model_action, init_std=plan.init_std,
                                  elitism=plan.elitism, refine_std=plan.refine_std,
                                  refine_generations=plan.refine_generations,
                                  gradient_steps=plan.gradient_steps,
                                  gradient_lr=plan.gradient_lr)
    return planner


def run_episode(adapter: TaskAdapter, planner: Planner, kernel: Kernel, seed: int, *,
                max_steps: int = 0, history: bool = False,
                on_step: Callable[[], None] | None = None) -> EpisodeResult:
    """One closed-loop episode from `env.reset(seed=seed)` until the env ends it."""
    env = adapter.make_env(seed)
    started, cpu_started = time.perf_counter(), time.process_time()
    try:
        obs, info = env.reset(seed=seed)
        planner.reset()
        states = [adapter.state_from_obs(obs)]
        actions: list[np.ndarray] = []
        reward = 0.0
        while not max_steps or len(actions) < max_steps:
            past = np.stack(states[:-1]) if history and len(states) > 1 else None
            action = np.asarray(planner.act(states[-1], past), dtype=np.float32)
            obs, r, terminated, truncated, info = env.step(adapter.env_action(action))
            reward += float(r)
            states.append(adapter.state_from_obs(obs))
            actions.append(action)
            if on_step is not None:
                on_step()
            if terminated or truncated:
                break
    finally:
        env.close()
    seconds, cpu_seconds = time.perf_counter() - started, time.process_time() - cpu_started
    trajectory = np.stack(states)
    rho = float(kernel(adapter.signals(trajectory.astype(np.float64))))
    return EpisodeResult(seed, len(actions), reward, rho, adapter.success(info, trajectory),
                         seconds, trajectory, np.stack(actions).reshape(len(actions), -1),
                         cpu_seconds)


@dataclass(frozen=True)
class EpisodeJob:
    """Everything a worker process needs for one episode (picklable)."""

    task: str
    checkpoint: str
    plan: PlanConfig
    seed: int
    offset: int
    max_steps: int
    spec: Any
    """the checked `stlc` spec (`load_spec`), read once by `evaluate`'s caller: a worker never
    reads or checks the spec file, it only compiles the spec it is handed"""


@cache
def _worker_state(task: str, checkpoint: str, spec: Any, smooth: float,
                  score_current: bool) -> tuple[TaskAdapter, Any, Kernel, Callable[[Any], Any]]:
    """A process's adapter, model and compiled spec, made on its first episode: the numpy
    kernel that scores an episode and the planner's torch objective. Keyed by the spec's value
    (a frozen dataclass), so another spec is compiled anew."""
    from mbrl.model import load_checkpoint

    adapter = get_adapter(task)
    model, _ = load_checkpoint(checkpoint)
    objective = plan_objective(adapter, spec, smooth=smooth, score_current=score_current)
    return adapter, model, compile_spec(spec, "numpy"), objective


def run_job(job: EpisodeJob, on_step: Callable[[], None] | None = None) -> EpisodeResult:
    adapter, model, kernel, objective = _worker_state(
        job.task, job.checkpoint, job.spec, job.plan.smooth, job.plan.score_current)
    planner = make_planner(adapter, model, job.plan, job.offset, objective)
    return run_episode(adapter, planner, kernel, job.seed, max_steps=job.max_steps,
                       history=job.plan.history, on_step=on_step)


EpisodeMapper = Callable[[Callable[[EpisodeJob], EpisodeResult], Sequence[EpisodeJob]],
                         Iterable[EpisodeResult]]
"""runs `run_job` over the jobs somewhere else (a cluster), yielding results in job order"""


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def evaluate(task: str, checkpoint: str | Path, plan: PlanConfig, *, episodes: int,
             eval_seed: int, workers: int = 1, max_steps: int = 0,
             progress: bool = True, mapper: EpisodeMapper | None = None,
             spec: Any = None) -> list[EpisodeResult]:
    """K episodes (sequential, or in a `spawn` process pool when `workers > 1`; `mapper`,
    e.g. `mbrl.reproduce`'s Ray runner, replaces both and must yield results in job order).

    `spec` is the checked spec the episodes are scored and planned by (`load_spec`); without
    it, `plan.spec` is read and checked here, once. Every job carries it, so no worker reads
    the spec file; each process compiles it once (`_worker_state`).

    The progress bar counts control steps (an episode of CartPole is 200 plans): in this
    process it ticks after every step, from a pool or a mapper by whole episodes.
    """
    from mbrl.progress import bar

    if spec is None:
        spec = load_spec(get_adapter(task), plan.spec)
    jobs = [EpisodeJob(task, str(checkpoint), plan, eval_seed + k, k, max_steps, spec)
            for k in range(episodes)]
    limit = None  # steps per episode, when known: the bar's total
    if progress:
        known = [n for n in (max_steps, get_adapter(task).time_limit) if n]
        limit = min(known) if known else None
    steps = bar(total=episodes * limit if limit else None, desc=f"evaluate {task}",
                unit="step", enabled=progress)
    results: list[EpisodeResult] = []

    def finished(result: EpisodeResult, ticked: int) -> None:
        results.append(result)
        steps.update(result.steps - ticked)
        if limit and steps.total is not None:  # an episode that ended early needs no more
            steps.total -= limit - result.steps
            steps.refresh()
        steps.set_postfix(episodes=f"{len(results)}/{episodes}",
                          last=f"rho={result.robustness:.3g}")

    try:
        if mapper is not None:
            for result in mapper(run_job, jobs):
                finished(result, 0)
        elif workers <= 1:
            for job in jobs:
                ticked = [0]

                def tick(ticked: list[int] = ticked) -> None:
                    ticked[0] += 1
                    steps.update()

                result = run_job(job, on_step=tick)
                finished(result, ticked[0])
        else:
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(workers, mp_context=context,
                                     initializer=_init_worker) as pool:
                for result in pool.map(run_job, jobs):
                    finished(result, 0)
    finally:
        steps.close()
    return results


__all__ = ["EpisodeResult", "evaluate", "make_planner", "run_episode"]
