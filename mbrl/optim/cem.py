"""``"cem"``: the cross-entropy method with a diagonal Gaussian (`mbrl.optim`).

What goes in: `BoxOptimizer`'s arguments and `CEM.Options` (`[plan.options]`:
`elite_fraction`, `alpha`). What comes out: samples of the refitted Gaussian and its mean.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mbrl.optim.base import BoxOptimizer, Vector


class CEM(BoxOptimizer):
    """Cross-entropy method: diagonal Gaussian refitted to the elite fraction each generation.

    `alpha` is the weight kept on the old mean/std (mbrl-lib's smoothing); std starts at sigma0.
    """

    @dataclass(frozen=True)
    class Options:
        elite_fraction: float = 0.1
        """the fraction of each generation (at least 2 samples) the Gaussian is refitted to"""
        alpha: float = 0.1
        """the weight kept on the old mean and std (mbrl-lib's smoothing)"""

    def __init__(
        self,
        x0: Vector,
        sigma0: float,
        popsize: int,
        *,
        lower: Vector | float | None = None,
        upper: Vector | float | None = None,
        seed: int = 0,
        elite_fraction: float = 0.1,
        alpha: float = 0.1,
    ) -> None:
        super().__init__(x0, sigma0, popsize, lower=lower, upper=upper, seed=seed)
        if not 0 < elite_fraction <= 1:
            raise ValueError(f"elite_fraction must be in (0, 1], got {elite_fraction}")
        self.n_elite = max(2, round(elite_fraction * self.popsize))
        self.alpha = alpha
        self.std = np.full(self.dim, self.sigma0)
        self._rng = np.random.default_rng(self.seed)

    def _sample(self) -> np.ndarray:
        z = self._rng.standard_normal((self.popsize, self.dim))
        sample: np.ndarray = self._mean + self.std * z
        return sample

    def _update(self, candidates: np.ndarray, costs: np.ndarray) -> None:
        elite = candidates[np.argsort(costs, kind="stable")[: self.n_elite]]
        a = self.alpha
        self._mean = a * self._mean + (1 - a) * elite.mean(0)
        self.std = a * self.std + (1 - a) * elite.std(0, ddof=1)
