"""The task registry: task name -> adapter class, imported lazily (heavy envs stay unimported).

What goes in: a task name such as `"cartpole"`.
What comes out: `get_adapter(name)` -> a `TaskAdapter` instance; `available_tasks()` lists the
names. Unknown names raise `UnknownTaskError` with close matches, as gymnasium's registry does.
A new task registers itself by adding one line to `TASKS` (or calling `register`). A task
whose optional dependencies are missing (`acc`/`parking`: highway-env, `fetchreach`:
gymnasium-robotics and mujoco, every task: gymnasium) raises `mbrl.extras.MissingExtraError`
with the `pip install` line.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.util

from mbrl.envs.base import TaskAdapter
from mbrl.extras import missing_extra

TASKS: dict[str, str] = {
    "cartpole": "mbrl.envs.cartpole:CartPoleAdapter",
    "mountaincar": "mbrl.envs.mountaincar:MountainCarAdapter",
    "fetchreach": "mbrl.envs.fetchreach:FetchReachAdapter",
    "parking": "mbrl.envs.parking:ParkingAdapter",
    "acc": "mbrl.envs.acc:AccAdapter",
}


class UnknownTaskError(ValueError):
    """A task name that is not registered (or whose adapter module is missing)."""


def register(name: str, entry_point: str) -> None:
    """Register `name` -> `"package.module:Class"`."""
    TASKS[name] = entry_point


def _available(name: str) -> bool:
    module = TASKS[name].split(":")[0]
    return importlib.util.find_spec(module) is not None


def available_tasks() -> list[str]:
    """The registered tasks whose adapter module exists."""
    return [name for name in TASKS if _available(name)]


def get_adapter(name: str) -> TaskAdapter:
    if name not in TASKS or not _available(name):
        known = available_tasks()
        close = difflib.get_close_matches(name, known, n=3)
        hint = (f"; did you mean {' or '.join(f'`{c}`' for c in close)}?" if close
                else f"; known tasks: {', '.join(f'`{k}`' for k in known)}")
        raise UnknownTaskError(f"unknown task `{name}`{hint}")
    module_name, cls_name = TASKS[name].split(":")
    try:
        cls = getattr(importlib.import_module(module_name), cls_name)
        adapter = cls()
    except ModuleNotFoundError as exc:  # an optional dependency of this task's env
        missing = missing_extra(exc, by=f"the `{name}` task")
        if missing is None:
            raise
        raise missing from None
    if not isinstance(adapter, TaskAdapter):  # a registered entry point of the wrong kind
        raise UnknownTaskError(f"task `{name}` is registered as `{TASKS[name]}`, which is not "
                               "a TaskAdapter")
    return adapter


__all__ = ["TASKS", "TaskAdapter", "UnknownTaskError", "available_tasks", "get_adapter",
           "register"]
