"""Ask/tell black-box optimisers over boxes in R^D; they know nothing about models or specs.

What goes in: a start point `x0` (D,), a step size `sigma0`, a population size, optional box
bounds and a seed. Then, per generation, `ask()` hands out a `(popsize, D)` float64 tensor of
candidates inside the bounds and `tell(candidates, costs)` takes one cost per candidate
(**lower is better**, as in pycma; the planner passes minus the robustness).
What comes out: the distribution's `mean` (D,), clipped into the bounds, which the planner shifts
to warm-start the next control step.

Backends (`make_optimizer(name, ...)`), one file each, registered by one line of
`OPTIMIZERS` (its class as a string, imported on first use); each declares its options as a
dataclass (`Options`, a docstring under every field), which a config reaches by name
(`[plan.options]`, checked by `check_optimizer`: an unknown name or a value of the wrong type
is a `ValueError` with close matches):

- ``"cma"`` (`pycma.py`, options: `pycma`): pycma's `CMAEvolutionStrategy` (the user's named
  dependency), configured to be cheap: no boundary handler (its per-solution transforms doubled the
  cost; we clip ourselves), no log files, no printing, `ask_geno` instead of `ask`, fitness as a
  list, no per-solution repair in `tell`. What remains is pycma's per-solution bookkeeping
  (docs/planner.md has the numbers).
- ``"cma-vec"`` (`cma_vec.py`, options: `sampler`): the standard (mu/mu_w, lambda)-CMA-ES of
  Hansen's tutorial (arXiv:1604.00772, Table 1 defaults, positive weights only): cumulative step-
  size adaptation, rank-one plus rank-mu covariance update, every generation sampled and updated
  with a handful of array operations; the samples drawn in float32 with torch (`sampler="torch32"`,
  the default; ``"numpy"``: in float64 with numpy, the earlier default, another random stream;
  `VectorisedCMA`).
- ``"cem"`` (`cem.py`, options: `elite_fraction`, `alpha`): the cross-entropy method with a
  diagonal Gaussian (elite fraction, smoothed update), a cheap baseline.
- ``"mppi"`` (`mppi.py`, options: `temperature`, `std_decay`): MPPI's path-integral update,
  the mean as the exp(-cost / lambda)-weighted average of the samples, lambda relative to the
  generation's cost spread (pytorch-mppi's algorithm inside our planner).

The arithmetic is numpy float64 on the CPU (D and the population are small; cma-vec's torch32
sampler aside); keep numpy's BLAS at one thread (`OPENBLAS_NUM_THREADS=1`) so it never competes
with the model's torch threads. (The same updates as torch ops joined torch's thread pool and
were many times slower on a loaded box; the torch32 sampler's draws and product do too, so it
is measured with one torch thread, docs/planner.md.)

Bounds: candidates are sampled from the Gaussian and *clipped* into the box (projection repair);
every backend updates from the clipped candidates, the ones that were evaluated, so the mean
stays inside the box even where the objective is flat beyond a bound (a saturated action).
Telling the unclipped samples instead lets the mean drift out of the box. `tell` needs the very
tensor the last `ask` returned.
The iteration count is the caller's: nothing here stops early (pycma's `stop()` would fire on
flat fitness, which is common for robustness near a saturated margin).
"""

from __future__ import annotations

import difflib
import importlib
import math
import typing
from collections.abc import Callable, Mapping
from dataclasses import fields
from functools import cache
from typing import Any

import numpy as np
from torch import Tensor

from mbrl.optim.base import BoxOptimizer, Costs, NoOptions, Vector, _array

OPTIMIZERS: dict[str, str] = {
    "cma": "mbrl.optim.pycma:PyCMA",
    "cma-vec": "mbrl.optim.cma_vec:VectorisedCMA",
    "cem": "mbrl.optim.cem:CEM",
    "mppi": "mbrl.optim.mppi:MPPI",
}
"""name -> `"module:Class"` of every optimiser; a new one is its file and one line here

Examples:
    >>> from mbrl.optim import OPTIMIZERS
    >>> list(OPTIMIZERS)
    ['cma', 'cma-vec', 'cem', 'mppi']
    >>> OPTIMIZERS["cem"]
    'mbrl.optim.cem:CEM'
"""


def check_optimizer_name(name: str) -> None:
    """Raise `ValueError` (with a close match) unless `name` is in `OPTIMIZERS`.

    Examples:
        >>> from mbrl.optim import check_optimizer_name
        >>> check_optimizer_name("cem")
        >>> try:
        ...     check_optimizer_name("cma_vec")
        ... except ValueError as error:
        ...     print(error)
        unknown optimizer `cma_vec` (known: cma, cma-vec, cem, mppi); did you mean `cma-vec`?
    """
    if name not in OPTIMIZERS:
        close = difflib.get_close_matches(name, OPTIMIZERS, n=1)
        hint = f"; did you mean `{close[0]}`?" if close else ""
        raise ValueError(f"unknown optimizer `{name}` (known: {', '.join(OPTIMIZERS)}){hint}")


@cache
def optimizer_class(name: str) -> type[BoxOptimizer]:
    """The class registered as `name` (its module imported now).

    Examples:
        >>> from mbrl.optim import optimizer_class
        >>> optimizer_class("cem").__name__, optimizer_class("cma-vec").__name__
        ('CEM', 'VectorisedCMA')
    """
    check_optimizer_name(name)
    module, attr = OPTIMIZERS[name].split(":")
    cls: type[BoxOptimizer] = getattr(importlib.import_module(module), attr)
    return cls


def option_types(name: str) -> dict[str, Any]:
    """The options optimiser `name` declares (its `Options` dataclass): option -> type.

    Examples:
        >>> from mbrl.optim import option_types
        >>> option_types("cem")
        {'elite_fraction': <class 'float'>, 'alpha': <class 'float'>}
    """
    options = optimizer_class(name).Options
    hints = typing.get_type_hints(options)
    return {f.name: hints[f.name] for f in fields(options)}


def _fits(value: Any, kind: Any) -> bool:
    if kind is Any:
        return True
    if typing.get_origin(kind) in (typing.Union, type(int | None)):
        return any(_fits(value, k) for k in typing.get_args(kind))
    if kind is type(None):
        return value is None
    origin = typing.get_origin(kind) or kind
    if origin is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if origin is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, origin)


def check_optimizer(name: str, options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """`options` checked against what optimiser `name` declares, ints widened where a float is
    declared; `ValueError` names an unknown option (with a close match) or a wrong type.

    Examples:
        >>> from mbrl.optim import check_optimizer
        >>> check_optimizer("cem", {"alpha": 1})           # an int where a float is declared
        {'alpha': 1.0}
        >>> try:
        ...     check_optimizer("cem", {"alhpa": 0.5})
        ... except ValueError as error:
        ...     print(str(error).split("; ")[-1])
        did you mean `alpha`?
    """
    check_optimizer_name(name)
    types = option_types(name)
    checked: dict[str, Any] = {}
    for key, value in (options or {}).items():
        if key not in types:
            close = difflib.get_close_matches(key, types, n=1)
            known = (f"its options: {', '.join(f'`{k}`' for k in types)}" if types
                     else "it has none")
            raise ValueError(f"optimizer `{name}` has no option `{key}` ({known})"
                             + (f"; did you mean `{close[0]}`?" if close else ""))
        kind = types[key]
        if not _fits(value, kind):
            shown = getattr(kind, "__name__", None) or str(kind).replace("typing.", "")
            raise ValueError(f"option `{key}` of optimizer `{name}`: expected {shown}, "
                             f"got {value!r}")
        float_only = kind is float or (typing.get_origin(kind) is not None
                                       and float in typing.get_args(kind)
                                       and int not in typing.get_args(kind))
        checked[key] = float(value) if float_only and isinstance(value, int) else value
    return checked


def make_optimizer(
    name: str,
    x0: Vector,
    sigma0: float,
    popsize: int,
    *,
    lower: Vector | float | None = None,
    upper: Vector | float | None = None,
    seed: int = 0,
    options: Mapping[str, Any] | None = None,
) -> BoxOptimizer:
    """Build the backend called `name`; `options` are its declared options (`check_optimizer`),
    passed to its constructor by name.

    Examples:
        >>> import numpy as np
        >>> from mbrl.optim import make_optimizer
        >>> opt = make_optimizer("cem", np.zeros(3), 0.5, 8, lower=-1.0, upper=1.0,
        ...                      options={"elite_fraction": 0.25})
        >>> x = opt.ask()
        >>> tuple(x.shape), bool((x.abs() <= 1).all())
        ((8, 3), True)
    """
    kwargs = check_optimizer(name, options)
    return optimizer_class(name)(x0, sigma0, popsize, lower=lower, upper=upper, seed=seed,
                                 **kwargs)


def minimize(
    fun: Callable[[Tensor], Tensor | np.ndarray], optimizer: BoxOptimizer, iterations: int
) -> tuple[np.ndarray, float]:
    """Run `iterations` generations of `fun` (a batch (N, D) -> costs (N,)); best seen (x, f).

    Examples:
        >>> import numpy as np
        >>> from mbrl.optim import make_optimizer, minimize
        >>> opt = make_optimizer("cma-vec", np.zeros(2), 0.5, 16, lower=-1.0, upper=1.0, seed=0)
        >>> x, f = minimize(lambda x: ((x - 0.3) ** 2).sum(dim=1), opt, iterations=30)
        >>> np.round(x, 2), f < 1e-4
        (array([0.3, 0.3]), True)
    """
    best_x, best_f = optimizer.mean, math.inf
    for _ in range(iterations):
        x = optimizer.ask()
        f = _array(fun(x)).ravel()
        i = int(np.argmin(f))
        if f[i] < best_f:
            best_x, best_f = x[i].numpy().copy(), float(f[i])
        optimizer.tell(x, f)
    return best_x, best_f


def __getattr__(name: str) -> Any:
    """The registered classes by their class names (`from mbrl.optim import PyCMA`)."""
    for entry in OPTIMIZERS.values():
        module, attr = entry.split(":")
        if attr == name:
            return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'mbrl.optim' has no attribute {name!r}")


__all__ = [
    "OPTIMIZERS",
    "BoxOptimizer",
    "Costs",
    "NoOptions",
    "Vector",
    "check_optimizer",
    "check_optimizer_name",
    "make_optimizer",
    "minimize",
    "optimizer_class",
    "option_types",
]
