"""The task's spec: a `--spec` choice -> one checked `stlc` spec -> compiled kernels.

What goes in: a task adapter (its schema and its own `.stl` file) and `plan.spec`: a name in
the task's own file ("" = the adapter's `spec_name`, else the file's only spec), or
`FILE.stl[:NAME]`, a spec of your own file over the task's schema.
What comes out: `load_spec` -> the checked `stlc` spec (small, frozen, it pickles), and
`compile_spec` -> its kernel for a backend (numpy scores episodes, torch is the planner's
objective, `mbrl.planning.plan_objective`).

The task's own file is read and checked once per process: an adapter that read it on the way
(a `.stl` task, `mbrl.envs.adapter_for_file`) or a first `load_spec` keeps the checked
program (`TaskAdapter.program`), and later calls take their spec from it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

from mbrl.envs import TaskAdapter


class SpecNotFoundError(LookupError):
    """The plan names a spec the task's `.stl` file does not hold."""


class Kernel(Protocol):
    def __call__(self, trace: Any) -> Any: ...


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
    task's schema (`schema cartpole`) so that its signals are the adapter's. The task's own
    file is read once per adapter (`TaskAdapter.program`).
    """
    import stlc
    from stlc import Diagnostic, StlError

    path, name = split_spec(spec)
    if path is None:
        spec_path, name = adapter.spec_path, name or adapter.spec_name or ""
        if adapter.program is None:
            adapter.program = stlc.load(spec_path)
        program = adapter.program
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


__all__ = ["Kernel", "SpecNotFoundError", "compile_kernel", "compile_spec", "load_spec",
           "split_spec"]
