"""`mbrl run` resolves its task once: one adapter and one parse of the spec file per process.

The task (adapter with its schema and probe env, checked spec, settings) is made once by
`mbrl.cli` (`mbrl.task.Task.resolve`) and handed to collect, train, evaluate, the progress bar
and the episode jobs; a worker gets it by unpickling its job. Counted here with wrappers around
the adapter's constructor and the loader's parse and check, on an in-process tiny run.
"""

from __future__ import annotations

import pickle
import shutil
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

import stlc.loader
from mbrl.envs import TaskAdapter
from tests.mbrl.mbrl_cli import run_mbrl

ROOT = Path(__file__).resolve().parents[2]
TINY = ("--n-traj", "2", "--max-epochs", "1", "--episodes", "2", "--episode-steps", "3",
        "--samples", "4", "--horizon", "2", "--iterations", "1", "--workers", "1", "--quiet")


@pytest.fixture
def counts(monkeypatch: pytest.MonkeyPatch) -> Iterator[Counter[str]]:
    """How many adapters were built, and how many spec files parsed and checked."""
    seen: Counter[str] = Counter()

    def counting(what: str, real: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            seen[what] += 1
            return real(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(TaskAdapter, "__init__", counting("adapters", TaskAdapter.__init__))
    monkeypatch.setattr(stlc.loader, "parse", counting("parses", stlc.loader.parse))
    monkeypatch.setattr(stlc.loader, "check", counting("checks", stlc.loader.check))
    monkeypatch.setattr(stlc, "parse", counting("parses", stlc.parse))
    yield seen


def test_mbrl_run_of_a_stl_task_builds_one_adapter_and_parses_once(
        counts: Counter[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    shutil.copytree(ROOT / "examples" / "own_tasks" / "pendulum", tmp_path / "pendulum")
    monkeypatch.chdir(tmp_path)
    code, _, err = run_mbrl("run", "pendulum/pendulum.stl", *TINY)
    assert code == 0, err
    assert counts == {"adapters": 1, "parses": 1, "checks": 1}


def test_mbrl_run_of_a_shipped_task_builds_one_adapter_and_parses_once(
        counts: Counter[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = run_mbrl("run", "cartpole", *TINY)
    assert code == 0, err
    assert counts == {"adapters": 1, "parses": 1, "checks": 1}


def test_a_worker_gets_the_task_by_unpickling_its_job(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """What a pool worker or a Ray task does with a job: no adapter built, no file read."""
    from mbrl import workers
    from mbrl.config import PlanConfig, TrainConfig
    from mbrl.data import collect
    from mbrl.model import checkpoint_writer, train_model
    from mbrl.task import Task

    task = Task.resolve(str(ROOT / "examples" / "own_tasks" / "pendulum" / "pendulum.stl"))
    dataset = collect(task.adapter, 2, 0, max_steps=5, progress=False)
    result = train_model(dataset, TrainConfig(hidden=[8], max_epochs=1), progress=False,
                         model_action=task.adapter.model_action)
    checkpoint = tmp_path / "model.pt"
    checkpoint_writer(result.model, {"task": task.adapter.name})(checkpoint)
    plan = PlanConfig(horizon=2, iterations=1, samples=4)
    context = workers.EpisodeContext(task.adapter, str(checkpoint), plan, task.spec, 3)
    jobs = [pickle.loads(pickle.dumps(workers.EpisodeJob(context, 1000 + k, k)))
            for k in range(2)]
    here = workers.run_job(workers.EpisodeJob(context, 1000, 0))

    seen: Counter[str] = Counter()
    real_init, real_parse = TaskAdapter.__init__, stlc.loader.parse

    def init(self: TaskAdapter, *args: Any, **kwargs: Any) -> None:
        seen["adapters"] += 1
        real_init(self, *args, **kwargs)

    def parse(*args: Any, **kwargs: Any) -> Any:
        seen["parses"] += 1
        return real_parse(*args, **kwargs)

    monkeypatch.setattr(TaskAdapter, "__init__", init)
    monkeypatch.setattr(stlc.loader, "parse", parse)
    monkeypatch.setattr(workers, "_STATE", None)  # a fresh process
    there = [workers.run_job(job) for job in jobs]
    assert seen == {}
    assert there[0].robustness == here.robustness  # the same episode wherever it runs
    assert (there[0].states == here.states).all()
