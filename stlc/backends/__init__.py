"""The backend registry: one table of every backend `stlc.compile` knows, and what each needs.

What goes in: a backend's name (and a soft min/max temperature or None).
What comes out: its `BackendInfo` entry (`get`), its op table (`make_ops`), and the names of the
backends (`NAMES`) and of those `stlc compile` can write as standalone modules
(`STANDALONE`). A missing optional dependency is a `ModuleNotFoundError` printing the exact
`pip install` line.

A new backend is one file (its op table, and optionally fast paths) and one line in `TABLE`
(and its name in the `BackendName` literal, for the type checker); the differential tests run
every backend listed here, and `tests/test_op_table.py` checks that its op table has every
method the IR's array column names (`stlc.backends.window.CODE_FOR_OP`). Entries name
their code as "module:attribute" strings, imported only when that backend is asked for, so
this module imports neither torch nor numba.

Fast paths (`fast`): `hook(value_plan, signal_plan, n_signals, value, signal)` returns the
`(value, signal)` pair the kernel calls, each either the generic function it was given (the
plan's straight-line code over the op table) or a faster one computing the same values on
the inputs it takes and calling the generic one for the rest. Kernels ask for them only with
exact min/max (`smooth=None`).
"""

from __future__ import annotations

import importlib
import importlib.util
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, TypeAlias

BackendName: TypeAlias = Literal["numpy", "torch", "numba"]
"""The backends' names, for the type checker (a test checks it against `TABLE`)."""
StandaloneName: TypeAlias = Literal["numpy", "torch"]
"""The backends `stlc compile` writes modules for (a test checks it against `TABLE`)."""


@dataclass(frozen=True, slots=True)
class BackendInfo:
    """One backend: where its code is, what it needs, and what it offers beyond an op table."""

    name: str
    ops: str
    """Its op table, as "module:Class", built as `Class(smooth)`."""
    extra: str | None = None
    """The pip extra (`stlc[extra]`) installing the module of the same name it imports; None:
    it needs only numpy."""
    fast: str | None = None
    """Its fast paths hook (see the module docstring), as "module:function", or None."""
    standalone: bool = False
    """Whether `stlc compile` can write a module for it: the op table's file then holds the
    `# codegen: begin ops` ... `# codegen: end ops` section copied into that module, which
    depends on the standard library and the package named `name`."""
    notes: tuple[str, ...] = ()
    """What a written module's docstring says of its arrays besides "float32/float64 are kept"."""

    @property
    def missing(self) -> str:
        """The message for a missing dependency."""
        return f"the {self.name} backend needs {self.extra}: pip install 'stlc[{self.extra}]'"

    def installed(self) -> bool:
        """Whether its dependency can be imported (without importing it)."""
        return self.extra is None or importlib.util.find_spec(self.extra) is not None


TABLE: tuple[BackendInfo, ...] = (
    BackendInfo("numpy", "stlc.backends.numpy_backend:NumpyOps", standalone=True),
    BackendInfo("torch", "stlc.backends.torch_backend:TorchOps", extra="torch",
                fast="stlc.backends.torch_reverse:fast_paths", standalone=True,
                notes=("tensors stay on their device and are differentiable",)),
    # numpy's values with compiled loops where they pay (stlc/backends/numba_backend.py)
    BackendInfo("numba", "stlc.backends.numba_backend:NumbaOps", extra="numba",
                fast="stlc.backends.numba_backend:fast_paths"),
)

NAMES: tuple[str, ...] = tuple(b.name for b in TABLE)
STANDALONE: tuple[str, ...] = tuple(b.name for b in TABLE if b.standalone)


def get(name: object) -> BackendInfo:
    """The entry called `name`, or ValueError listing the known ones."""
    for backend in TABLE:
        if backend.name == name:
            return backend
    raise ValueError(f"unknown backend {name!r}; expected one of "
                     + ", ".join(repr(n) for n in NAMES))


def check_smooth(smooth: object) -> None:
    """`smooth` is a soft min/max temperature (finite, > 0) or None, else ValueError."""
    if smooth is not None and not (isinstance(smooth, int | float) and 0 < smooth < math.inf):
        raise ValueError(f"smooth must be a positive temperature or None, not {smooth!r}")


def _attribute(path: str, backend: BackendInfo) -> Any:
    module, _, attribute = path.partition(":")
    try:
        return getattr(importlib.import_module(module), attribute)
    except ModuleNotFoundError as exc:
        if backend.extra is None:
            raise
        raise ModuleNotFoundError(backend.missing) from exc


def make_ops(name: str, smooth: float | None = None) -> Any:
    """The op table of backend `name` (its module is imported only now)."""
    check_smooth(smooth)
    backend = get(name)
    return _attribute(backend.ops, backend)(smooth)


def fast_paths(name: str) -> Callable[..., tuple[Any, Any]] | None:
    """Backend `name`'s fast paths hook (see the module docstring), or None."""
    backend = get(name)
    return None if backend.fast is None else _attribute(backend.fast, backend)


__all__ = ["NAMES", "STANDALONE", "TABLE", "BackendInfo", "BackendName", "StandaloneName",
           "check_smooth", "fast_paths", "get", "make_ops"]
