"""The worker side of an evaluation: episode jobs, and where they run.

What goes in: an `EpisodeContext`, what every episode of one evaluation shares (the task's
adapter, the checkpoint's path, the `[plan]` settings, the checked spec, the step cap), and one
`EpisodeJob` per episode (its env seed and planner offset). Both pickle: a job travels whole to
a `spawn` pool's worker or to a mapper such as `mbrl.reproduce`'s Ray runner.
What comes out: `run_job(job) -> EpisodeResult`, and `run_jobs(jobs, workers, mapper)`, the
results in job order (in this process, in a local pool, or by the mapper).

A process builds its state once per evaluation, on its first job (`worker_state`: the model
loaded, the spec compiled into the numpy kernel that scores episodes and the planner's torch
objective), keyed by the context's token; the adapter is the one the job carries, so no worker
builds an adapter or reads a spec file. Each episode depends only on its seeds, so the results
are identical wherever the jobs run.
"""

from __future__ import annotations

import multiprocessing
import os
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from mbrl.config import PlanConfig
from mbrl.envs import TaskAdapter
from mbrl.episode import EpisodeResult, run_episode
from mbrl.planning import RandomPlanner, make_planner, plan_objective
from mbrl.spec import Kernel, compile_spec


@dataclass(frozen=True)
class EpisodeContext:
    """What every episode of one evaluation shares (picklable)."""

    adapter: TaskAdapter
    """the task's adapter, built once by the entry point (it pickles with its checked
    program): a worker never builds one"""
    checkpoint: str
    plan: PlanConfig
    spec: Any
    """the checked `stlc` spec (`mbrl.spec.load_spec`): a worker only compiles it"""
    max_steps: int = 0
    policy: str = "mpc"
    """`mpc` (the planner over the checkpoint's model) or `random` (`RandomPlanner`: no
    model, `checkpoint` unused)"""
    token: str = field(default_factory=lambda: uuid.uuid4().hex)
    """one per evaluation: a process's state (`worker_state`) is built once per token"""


@dataclass(frozen=True)
class EpisodeJob:
    """One episode: reset with `seed`, planned with seed `plan.plan_seed + offset`."""

    context: EpisodeContext
    seed: int
    offset: int


@dataclass(frozen=True)
class WorkerState:
    """A process's model and compiled spec for one evaluation."""

    model: Any
    kernel: Kernel
    """the numpy kernel: the exact robustness that scores an episode"""
    objective: Callable[[Any], Any] | None
    """the planner's torch objective, shared by every episode's planner (None for the random
    policy, which has no model and no objective)"""


_STATE: tuple[str, WorkerState] | None = None


def worker_state(context: EpisodeContext) -> WorkerState:
    """This process's state for `context`, made on its first job (only the latest is kept)."""
    global _STATE
    if _STATE is None or _STATE[0] != context.token:
        if context.policy == "random":
            _STATE = (context.token, WorkerState(None, compile_spec(context.spec, "numpy"), None))
            return _STATE[1]
        from mbrl.model import load_checkpoint

        model, _ = load_checkpoint(context.checkpoint)
        plan = context.plan
        objective = plan_objective(context.adapter, context.spec, smooth=plan.smooth,
                                   score_current=plan.score_current)
        _STATE = (context.token,
                  WorkerState(model, compile_spec(context.spec, "numpy"), objective))
    return _STATE[1]


def run_job(job: EpisodeJob, on_step: Callable[[], None] | None = None) -> EpisodeResult:
    context = job.context
    state = worker_state(context)
    planner = (RandomPlanner(context.adapter, context.plan.plan_seed + job.offset)
               if context.policy == "random" else
               make_planner(context.adapter, state.model, context.plan, job.offset,
                            state.objective))
    return run_episode(context.adapter, planner, state.kernel, job.seed,
                       max_steps=context.max_steps, history=context.plan.history,
                       on_step=on_step)


EpisodeMapper = Callable[[Callable[[EpisodeJob], EpisodeResult], Sequence[EpisodeJob]],
                         Iterable[EpisodeResult]]
"""runs `run_job` over the jobs somewhere else (a cluster), yielding results in job order"""


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def run_jobs(jobs: Sequence[EpisodeJob], *, workers: int = 1,
             mapper: EpisodeMapper | None = None,
             on_step: Callable[[], None] | None = None) -> Iterator[EpisodeResult]:
    """The results in job order: by `mapper`, in a `spawn` pool of `workers` processes (one
    torch thread each), or here when `workers <= 1` (only then is `on_step` called, after
    every control step)."""
    if mapper is not None:
        yield from mapper(run_job, jobs)
    elif workers <= 1:
        for job in jobs:
            yield run_job(job, on_step=on_step)
    else:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker) as pool:
            yield from pool.map(run_job, jobs)


__all__ = ["EpisodeContext", "EpisodeJob", "EpisodeMapper", "WorkerState", "run_job",
           "run_jobs", "worker_state"]
