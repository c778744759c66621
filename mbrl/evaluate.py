"""Closed-loop evaluation: K episodes of MPC on the real env, each on its own seed.

What goes in: the task (its name, and the adapter its entry point built), a trained
`DynamicsModel` checkpoint, a `PlanConfig`, the checked spec, and the episode count and seeds
(episode k is reset with `eval_seed + k` and plans with seed `plan_seed + k`).
What comes out: one `EpisodeResult` per episode, in order, with a progress bar over the
control steps. Their report (the summary, `results.json`, the markdown beside the paper's
Table I row, `trajectories.npz`) is `mbrl.report`'s.

The ideas behind it, one module each:

    mbrl.spec      a `--spec` choice -> the checked spec -> kernels   (load_spec, compile_spec)
    mbrl.planning  adapter, model, [plan] -> planner and objective   (make_planner, plan_objective)
    mbrl.episode   planner, env seed -> one EpisodeResult              (run_episode)
    mbrl.workers   EpisodeJobs -> results: here, in a spawn pool, by a mapper  (run_job, run_jobs)

This module re-exports their names (`from mbrl.evaluate import make_planner` keeps working).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from mbrl.config import PlanConfig
from mbrl.envs import TaskAdapter, get_adapter
from mbrl.episode import EpisodeResult, Planner, run_episode
from mbrl.planning import make_planner, plan_objective
from mbrl.spec import (
    Kernel,
    SpecNotFoundError,
    compile_kernel,
    compile_spec,
    load_spec,
    split_spec,
)
from mbrl.workers import EpisodeContext, EpisodeJob, EpisodeMapper, run_job, run_jobs


def evaluate(task: str, checkpoint: str | Path, plan: PlanConfig, *, episodes: int,
             eval_seed: int, workers: int = 1, max_steps: int = 0,
             progress: bool = True, mapper: EpisodeMapper | None = None,
             spec: Any = None, adapter: TaskAdapter | None = None,
             on_episode: Callable[[int, EpisodeResult], None] | None = None,
             policy: str = "mpc") -> list[EpisodeResult]:
    """K episodes (sequential, or in a `spawn` process pool when `workers > 1`; `mapper`,
    e.g. `mbrl.reproduce`'s Ray runner, replaces both and must yield results in job order).

    `adapter` is the task's adapter and `spec` the checked spec the episodes are scored and
    planned by (`load_spec`), both made once by the caller; without them they are made here,
    once. Every job carries them, so no worker builds an adapter or reads the spec file; each
    process compiles the spec once (`mbrl.workers.worker_state`).

    The progress bar counts control steps (an episode of CartPole is 200 plans): in this
    process it ticks after every step, from a pool or a mapper by whole episodes.
    `on_episode(k, result)` is called as each episode finishes, in order (a log line per
    episode, where no bar is drawn). `policy="random"` drives the same seeded episodes with
    the uniform random baseline (`mbrl.planning.RandomPlanner`; `checkpoint` unused).
    """
    from mbrl.progress import bar

    if adapter is None:
        adapter = get_adapter(task)
    if spec is None:
        spec = load_spec(adapter, plan.spec)
    context = EpisodeContext(adapter, str(checkpoint), plan, spec, max_steps, policy)
    jobs = [EpisodeJob(context, eval_seed + k, k) for k in range(episodes)]
    limit = None  # steps per episode, when known: the bar's total
    if progress:
        known = [n for n in (max_steps, adapter.time_limit) if n]
        limit = min(known) if known else None
    steps = bar(total=episodes * limit if limit else None, desc=f"evaluate {task}",
                unit="step", enabled=progress)
    results: list[EpisodeResult] = []
    ticked = [0]  # steps of the running episode already counted (in this process only)

    def tick() -> None:
        ticked[0] += 1
        steps.update()

    try:
        for result in run_jobs(jobs, workers=workers, mapper=mapper, on_step=tick):
            results.append(result)
            steps.update(result.steps - ticked[0])
            ticked[0] = 0
            if limit and steps.total is not None:  # an episode that ended early needs no more
                steps.total -= limit - result.steps
                steps.refresh()
            steps.set_postfix(episodes=f"{len(results)}/{episodes}",
                              last=f"rho={result.robustness:.3g}")
            if on_episode is not None:
                on_episode(len(results) - 1, result)
    finally:
        steps.close()
    return results


__all__ = ["EpisodeContext", "EpisodeJob", "EpisodeMapper", "EpisodeResult", "Kernel",
           "Planner", "SpecNotFoundError", "compile_kernel", "compile_spec", "evaluate",
           "load_spec", "make_planner", "plan_objective", "run_episode", "run_job",
           "split_spec"]
