"""The common part of every optimiser: box bounds, clipping, the ask/tell bookkeeping.

What goes in: a start point `x0` (D,), a step size `sigma0`, a population size, optional box
bounds and a seed (`BoxOptimizer.__init__`), then a subclass's own options (its `Options`
dataclass, one field per keyword of its constructor, each with its docstring).
What comes out: `ask()` -> a `(popsize, D)` float64 tensor inside the bounds, `tell(candidates,
costs)`, and `mean` (D,); see `mbrl.optim` for the contract.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor

Vector = np.ndarray | Tensor | list[float]
"""A point of R^D as the optimisers take it (`x0`, `lower`, `upper`): any of these, (D,).

Examples:
    >>> import numpy as np, torch
    >>> from mbrl.optim import make_optimizer
    >>> for x0 in (np.zeros(2), torch.zeros(2), [0.0, 0.0]):
    ...     print(make_optimizer("cem", x0, 0.5, 4).mean)
    [0. 0.]
    [0. 0.]
    [0. 0.]
"""
Costs = Tensor | np.ndarray | list[float]
"""One cost per candidate of the last `ask` (lower is better), as `tell` takes them.

Examples:
    >>> import numpy as np
    >>> from mbrl.optim import make_optimizer
    >>> opt = make_optimizer("cem", np.zeros(1), 0.5, 4, seed=0)
    >>> x = opt.ask()
    >>> opt.tell(x, x[:, 0].abs())                    # a tensor; a list or an array work too
"""


@dataclass(frozen=True)
class NoOptions:
    """An optimiser with no options of its own.

    Examples:
        >>> from dataclasses import fields
        >>> from mbrl.optim import BoxOptimizer, NoOptions
        >>> BoxOptimizer.Options is NoOptions, fields(NoOptions)
        (True, ())
    """


class BoxOptimizer:
    """Common part of every backend: bounds, clipping and the ask/tell bookkeeping.

    A subclass implements `_sample() -> (popsize, D) float64 samples` and
    `_update(candidates, costs)` (the clipped samples, as evaluated), and keeps `_mean` (D,)
    float64 up to date; all three are numpy arrays. A subclass with options declares them as
    its `Options` dataclass, one field per keyword of its constructor with a docstring under
    it: `[plan.options]` reaches them by name (`mbrl.optim.check_optimizer`).

    Examples:
        >>> import numpy as np
        >>> from mbrl.optim import BoxOptimizer, make_optimizer
        >>> opt = make_optimizer("cem", np.zeros(2), 0.5, 16, lower=-1.0, upper=1.0, seed=0)
        >>> isinstance(opt, BoxOptimizer)
        True
        >>> for _ in range(20):
        ...     x = opt.ask()                                  # (16, 2) float64, inside the box
        ...     opt.tell(x, ((x - 0.3) ** 2).sum(dim=1))       # lower is better
        >>> np.round(opt.mean, 1)
        array([0.3, 0.3])
    """

    Options: type[Any] = NoOptions

    def __init__(
        self,
        x0: Vector,
        sigma0: float,
        popsize: int,
        *,
        lower: Vector | float | None = None,
        upper: Vector | float | None = None,
        seed: int = 0,
    ) -> None:
        x = _array(x0).ravel().copy()
        if x.size == 0:
            raise ValueError("x0 must have at least one coordinate")
        if not sigma0 > 0:
            raise ValueError(f"sigma0 must be positive, got {sigma0}")
        if popsize < 2:
            raise ValueError(f"popsize must be at least 2, got {popsize}")
        self.dim = x.size
        self.popsize = int(popsize)
        self.sigma0 = float(sigma0)
        self.seed = int(seed)
        self.lower = _bound(lower, self.dim, -math.inf)
        self.upper = _bound(upper, self.dim, math.inf)
        if np.any(self.lower >= self.upper):
            raise ValueError("every lower bound must be below its upper bound")
        # one value for every coordinate (the planner's [-1, 1] box): clip against scalars,
        # the same values at a quarter of the cost of broadcasting two (D,) arrays
        uniform = bool((self.lower == self.lower[0]).all() and (self.upper == self.upper[0]).all())
        self._clip_bounds: tuple[Any, Any] = (float(self.lower[0]), float(self.upper[0])) \
            if uniform else (self.lower, self.upper)
        self._mean = x
        self._asked: Tensor | None = None
        self.generation = 0

    @property
    def mean(self) -> np.ndarray:
        """The search distribution's mean (D,), clipped into the bounds."""
        return self._clip(self._mean)

    def ask(self) -> Tensor:
        """`popsize` candidates (popsize, D) float64, each inside the bounds."""
        self._asked = torch.from_numpy(self._clip(self._sample()))
        return self._asked

    def tell(self, solutions: Tensor, costs: Costs) -> None:
        """Update from the costs (lower is better) of the candidates the last `ask` returned."""
        if self._asked is None or solutions is not self._asked:
            raise ValueError("tell() needs the tensor returned by the last ask(), once")
        c = _array(costs).ravel()
        if c.size != self.popsize:
            raise ValueError(f"expected {self.popsize} costs, got {c.size}")
        # A NaN cost (a rollout that blew up) ranks last instead of poisoning the update.
        c = np.where(np.isnan(c), math.inf, c)
        self._update(self._asked.numpy(), c)
        self._asked = None
        self.generation += 1

    def _clip(self, x: np.ndarray) -> np.ndarray:
        clipped: np.ndarray = np.clip(x, *self._clip_bounds)
        return clipped

    def _sample(self) -> np.ndarray:
        raise NotImplementedError

    def _update(self, candidates: np.ndarray, costs: np.ndarray) -> None:
        raise NotImplementedError


def _array(value: Any) -> np.ndarray:
    if isinstance(value, Tensor):
        value = value.detach().cpu().numpy()
    return np.asarray(value, dtype=np.float64)


def _bound(value: Any, dim: int, default: float) -> np.ndarray:
    if value is None:
        return np.full(dim, default)
    b = _array(value).ravel()
    if b.size == 1:
        return np.full(dim, b[0])
    if b.size != dim:
        raise ValueError(f"bounds have {b.size} entries, expected 1 or {dim}")
    return b.copy()


