"""The task registry: task name -> adapter class, imported lazily (heavy envs stay unimported).

What goes in: a shipped task's name such as `"cartpole"`, or the path of a user's `.stl` file.
What comes out: `get_adapter(task)` -> a `TaskAdapter` instance; `available_tasks()` lists the
names. A `.stl` path is a task of its own: its `schema NAME` line finds the schema beside it
(as `stlc check` does), the schema names the env, and the generic adapter
(`TaskAdapter.from_schema`) drives it; the shipped specs' own files give the shipped tasks.
Unknown names raise `UnknownTaskError` with close matches, as gymnasium's registry does.
A shipped task is one record of `mbrl.registration.TASKS` (its adapter's entry point among
its facts); `register(name, entry_point)` adds a task of your own. A task
whose optional dependencies are missing (`acc`/`parking`: highway-env, `fetchreach`:
gymnasium-robotics and mujoco, every task: gymnasium) raises `mbrl.extras.MissingExtraError`
with the `pip install` line.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.util
from pathlib import Path

from mbrl.envs.base import TaskAdapter
from mbrl.extras import missing_extra
from mbrl.registration import TASKS, TaskRecord


class UnknownTaskError(ValueError):
    """A task name that is not registered (or whose adapter module is missing)."""


def register(name: str, entry_point: str) -> None:
    """Register `name` -> `"package.module:Class"` (a record with no other facts)."""
    from mbrl.registration import register as add

    add(TaskRecord(name, entry_point))


def _available(name: str) -> bool:
    module = TASKS[name].entry_point.split(":")[0]
    return importlib.util.find_spec(module) is not None


def available_tasks() -> list[str]:
    """The registered tasks whose adapter module exists."""
    return [name for name in TASKS if _available(name)]


def is_task_file(task: str) -> bool:
    """Whether `task` names a `.stl` file rather than a shipped task."""
    return task.endswith(".stl") or "/" in task or "\\" in task


def adapter_for_file(path: str | Path) -> TaskAdapter:
    """The adapter of a user's `.stl` file: its schema's env, the generic adapter.

    The file is read and checked first (errors are `StlError`s, located); a file whose schema
    is a shipped task's own gets that task's adapter, so `mbrl run specs/cartpole.stl` is the
    `cartpole` task.
    """
    import stlc
    from stlc import Diagnostic, StlError

    spec_path = Path(path)
    if not spec_path.is_file():
        raise UnknownTaskError(f"no spec file `{spec_path}`" + (
            "" if spec_path.suffix == ".stl" else "; a task is a shipped name "
            f"({', '.join(f'`{k}`' for k in available_tasks())}) or a `.stl` file"))
    program = stlc.load(spec_path)
    schema_path = Path(program.schema.path) if program.schema.path else None
    if schema_path is None or not schema_path.is_file():
        raise StlError([Diagnostic(
            "E0401", "invalid schema: this file declares its signals inline, and `mbrl` needs "
            "a schema file that names the env and where each signal comes from",
            path=str(spec_path),
            help="write NAME.schema.toml beside it and start the file with `schema NAME` "
                 "(`mbrl init ENV_ID --out DIR` writes one)")])
    shipped = TASKS.get(program.schema.name)
    if shipped is not None and _same_file(schema_path, program.schema.name):
        adapter = _instantiate(program.schema.name)
        adapter.spec_path = spec_path
        if spec_path.resolve() != adapter.schema_path.with_name(shipped.spec).resolve():
            adapter.spec_name = None  # the user's file: its only spec, or --spec NAME
    else:
        adapter = TaskAdapter.from_schema(schema_path, spec_path)
    adapter.program = program  # read and checked once: `load_spec` takes its spec from it
    return adapter


def _same_file(schema_path: Path, name: str) -> bool:
    from stlc import find_schema

    shipped = find_schema(name)
    return shipped is not None and shipped.resolve() == schema_path.resolve()


def get_adapter(name: str) -> TaskAdapter:
    """The adapter of a shipped task (`cartpole`) or of a `.stl` file (`my_task/x.stl`)."""
    if is_task_file(name):
        return adapter_for_file(name)
    if name not in TASKS or not _available(name):
        known = available_tasks()
        close = difflib.get_close_matches(name, known, n=3)
        hint = (f"; did you mean {' or '.join(f'`{c}`' for c in close)}?" if close
                else f"; known tasks: {', '.join(f'`{k}`' for k in known)}")
        raise UnknownTaskError(f"unknown task `{name}`{hint}, and not a `.stl` file")
    return _instantiate(name)


def _instantiate(name: str) -> TaskAdapter:
    module_name, cls_name = TASKS[name].entry_point.split(":")
    try:
        cls = getattr(importlib.import_module(module_name), cls_name)
        adapter = cls()
    except ModuleNotFoundError as exc:  # an optional dependency of this task's env
        missing = missing_extra(exc, by=f"the `{name}` task")
        if missing is None:
            raise
        raise missing from None
    if not isinstance(adapter, TaskAdapter):  # a registered entry point of the wrong kind
        raise UnknownTaskError(f"task `{name}` is registered as `{TASKS[name].entry_point}`, "
                               "which is not a TaskAdapter")
    return adapter


__all__ = ["TASKS", "TaskAdapter", "UnknownTaskError", "adapter_for_file", "available_tasks",
           "get_adapter", "is_task_file", "register"]
