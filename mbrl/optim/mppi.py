"""``"mppi"``: model predictive path integral control's update (`mbrl.optim`).

What goes in: `BoxOptimizer`'s arguments and `MPPI.Options` (`[plan.options]`: `temperature`,
`std_decay`). What comes out: Gaussian samples around the mean and the mean's path-integral
update, `mean = sum_i w_i x_i` with `w_i` proportional to `exp(-(c_i - min c) / lambda)`
(Williams et al., "Information theoretic MPC", 2017; pytorch-mppi's update, for one
distribution over the whole action sequence). Two differences from the textbook, both because
a spec's robustness has no fixed scale: `lambda` is `temperature` times the generation's cost
spread (its standard deviation), so the same setting works for robustness in metres or in
radians; and the sampling std shrinks a little each generation (`std_decay`, 0.95), where MPPI keeps
its noise fixed (`std_decay = 1`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mbrl.optim.base import BoxOptimizer, Vector


class MPPI(BoxOptimizer):
    """Path-integral weighted mean of Gaussian samples (fixed or shrinking noise).

    Examples:
        >>> import numpy as np
        >>> from mbrl.optim import make_optimizer
        >>> opt = make_optimizer("mppi", np.zeros(2), 0.3, 64, seed=0,
        ...                      options={"std_decay": 0.9})
        >>> for _ in range(40):
        ...     x = opt.ask()
        ...     opt.tell(x, ((x - 0.5) ** 2).sum(dim=1))
        >>> np.round(opt.mean, 1)
        array([0.5, 0.5])
    """

    @dataclass(frozen=True)
    class Options:
        temperature: float = 0.05
        """lambda as a fraction of the generation's cost spread (smaller: nearer the best)"""
        std_decay: float = 0.95
        """the sampling std is multiplied by this each generation (1 = MPPI's fixed noise; a
        fixed noise keeps the mean off a bound the optimum lies on)"""

    def __init__(
        self,
        x0: Vector,
        sigma0: float,
        popsize: int,
        *,
        lower: Vector | float | None = None,
        upper: Vector | float | None = None,
        seed: int = 0,
        temperature: float = 0.05,
        std_decay: float = 0.95,
    ) -> None:
        super().__init__(x0, sigma0, popsize, lower=lower, upper=upper, seed=seed)
        if not temperature > 0:
            raise ValueError(f"temperature must be positive, got {temperature}")
        if not 0 < std_decay <= 1:
            raise ValueError(f"std_decay must be in (0, 1], got {std_decay}")
        self.temperature = float(temperature)
        self.std_decay = float(std_decay)
        self.std = self.sigma0
        self._rng = np.random.default_rng(self.seed)

    def _sample(self) -> np.ndarray:
        z = self._rng.standard_normal((self.popsize, self.dim))
        sample: np.ndarray = self._mean + self.std * z
        return sample

    def _update(self, candidates: np.ndarray, costs: np.ndarray) -> None:
        finite = np.isfinite(costs)
        if not finite.any():  # nothing to learn from: keep the mean, still shrink
            self.std *= self.std_decay
            return
        c = np.where(finite, costs, np.inf)
        best = c.min()
        spread = float(np.std(c[finite]))
        scale = self.temperature * spread if spread > 0 else 1.0
        weights = np.exp(-(c - best) / scale)  # the best weighs 1, an infinite cost 0
        self._mean = weights @ candidates / weights.sum()
        self.std *= self.std_decay
