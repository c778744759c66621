"""One record per task (`mbrl.registration.TASKS`), read by everything that needs a task's facts.

Each record is checked against what it names (Gymnasium's `test_envs.py` idea: a task is tested
by being registered): its adapter's entry point, its schema and spec file, its Table I row
against the shipped config, its cheap settings as a valid config.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from mbrl.config import from_data, load_config, validate
from mbrl.registration import TASKS, envs, paper_tasks
from stlc import find_schema, shipped_specs_dir


@pytest.mark.parametrize("name", list(TASKS))
def test_each_record_names_what_exists(name: str) -> None:
    record = TASKS[name]
    module, cls = record.entry_point.split(":")
    found = importlib.util.find_spec(module)  # not imported: its env's extra may be missing
    assert found is not None and found.origin is not None
    assert f"class {cls}(" in Path(found.origin).read_text(encoding="utf-8")
    assert find_schema(name) is not None
    assert (shipped_specs_dir() / record.spec).is_file()


@pytest.mark.parametrize("name", [n for n, r in TASKS.items() if r.paper is not None])
def test_the_paper_row_is_the_shipped_config(name: str) -> None:
    paper, config = TASKS[name].paper, load_config(name)
    assert paper is not None
    assert (paper.n_traj, paper.iterations, paper.samples, paper.horizon) == (
        config.collect.n_traj, config.plan.iterations, config.plan.samples, config.plan.horizon)


@pytest.mark.parametrize("name", [n for n, r in TASKS.items() if r.cheap])
def test_the_cheap_settings_are_a_valid_config(name: str) -> None:
    validate(from_data(TASKS[name].cheap, name, load_config(name)))


def test_the_views_derive_from_the_records() -> None:
    from mbrl.envs import available_tasks
    from mbrl.report import paper_row
    from mbrl.reproduce import CHEAP
    from mbrl.reproduce import TASKS as REPRODUCED

    assert REPRODUCED == paper_tasks() == ("cartpole", "mountaincar", "fetchreach", "acc",
                                           "parking")
    assert set(TASKS) >= set(available_tasks())
    assert {n: r.cheap for n, r in TASKS.items() if r.cheap} == CHEAP
    assert paper_row("cartpole") == {"n_traj": 2000, "iterations": 5, "samples": 1000,
                                     "horizon": 10, "robustness": "0.069 ± 8e-3",
                                     "reward": "200.0 ± 0"}
    assert paper_row("pendulum/pendulum.stl") is None
    assert [e.id for e in envs()] == ["stlc/ACC-v0", "stlc/AutoTrans-v0", "stlc/OneHot-v0",
                                      "stlc/Parking-v0"]
    assert [n for n, r in TASKS.items() if r.crash] == ["acc"]
    assert [n for n, r in TASKS.items() if r.bound] == ["cartpole"]
