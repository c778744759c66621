"""``"cma"``: pycma's `CMAEvolutionStrategy` behind the ask/tell interface (`mbrl.optim`).

What goes in: `BoxOptimizer`'s arguments and `PyCMA.Options` (`[plan.options]`: `pycma`, a
table of pycma options). What comes out: pycma's samples, clipped, and its mean.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mbrl.optim.base import BoxOptimizer, Vector


class PyCMA(BoxOptimizer):
    """pycma's `CMAEvolutionStrategy` behind the ask/tell interface.

    `pycma` holds pycma options merged over the cheap defaults below (e.g.
    ``{"CMA_diagonal": True}``). pycma draws from numpy's global legacy RNG; we swap in our own
    state around every call, so runs are reproducible and other numpy users are undisturbed.
    """

    @dataclass(frozen=True)
    class Options:
        pycma: dict[str, Any] = field(default_factory=dict)
        """pycma options merged over the cheap defaults (`CHEAP_OPTIONS`), e.g.
        `{ CMA_diagonal = true }`"""

    # Why each default: the boundary handler re-maps every solution in Python (2x the cost at
    # 1000 samples, bench_planner; we clip ourselves); verb_log=0 writes no `outcmaes/` files;
    # the rest silence
    # output. The seed is NaN ("leave numpy's RNG alone") because we manage the state ourselves.
    CHEAP_OPTIONS: Mapping[str, Any] = {
        "BoundaryHandler": None,
        "verb_log": 0,
        "verb_disp": 0,
        "verbose": -9,
        "seed": math.nan,
    }

    def __init__(
        self,
        x0: Vector,
        sigma0: float,
        popsize: int,
        *,
        lower: Vector | float | None = None,
        upper: Vector | float | None = None,
        seed: int = 0,
        pycma: Mapping[str, Any] | None = None,
    ) -> None:
        import cma  # type: ignore[import-untyped]

        super().__init__(x0, sigma0, popsize, lower=lower, upper=upper, seed=seed)
        opts = {**self.CHEAP_OPTIONS, "popsize": self.popsize, **(pycma or {})}
        self._rng_state = np.random.RandomState(self.seed).get_state()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._es = self._with_own_rng(
                lambda: cma.CMAEvolutionStrategy(self._mean.copy(), self.sigma0, opts))
        # With no bounds, scaling or integer variables pycma's phenotype is its genotype, so
        # `ask_geno` returns the same samples as `ask` without the per-solution copy and archive
        # insert (a third of the remaining cost at 1000 samples, bench_planner); `tell` then
        # meets every solution as new, which with check_points=False costs one copy each.
        es = self._es
        self._geno_is_pheno = bool(es.gp.isidentity and not es.boundary_handler.has_bounds()
                                   and not len(es.opts["integer_variables"] or ()))
        self._pycma_solutions: list[np.ndarray] = []
        self._sampled = np.empty(0)

    def _with_own_rng(self, call: Callable[[], Any]) -> Any:
        outside = np.random.get_state()
        np.random.set_state(self._rng_state)
        try:
            return call()
        finally:
            self._rng_state = np.random.get_state()
            np.random.set_state(outside)

    def _sample(self) -> np.ndarray:
        ask = self._es.ask_geno if self._geno_is_pheno else self._es.ask
        self._pycma_solutions = self._with_own_rng(ask)
        self._sampled = np.asarray(self._pycma_solutions)
        return self._sampled

    def _update(self, candidates: np.ndarray, costs: np.ndarray) -> None:
        # Otherwise pycma finds a solution in its archive by content: unclipped rows go back as
        # its own arrays (a hit), only clipped ones as new arrays. check_points=False skips its
        # per-solution Mahalanobis repair of new ones (10-25% of the step, bench_planner).
        if self._geno_is_pheno:
            solutions = list(candidates)
        else:
            solutions = list(self._pycma_solutions)
            for i in np.flatnonzero((candidates != self._sampled).any(1)):
                solutions[i] = candidates[i]
        fitness = np.clip(costs, -1e300, 1e300).tolist()  # pycma warns on infinities
        with warnings.catch_warnings():
            # `ask_geno` does not start pycma's timer; its first `tell` says so, then starts it.
            warnings.filterwarnings("ignore", message='.*"timer" attribute not found')
            # Below 6 samples pycma mirrors: it injects a solution and finds it again at `tell`
            # by content. One we clipped is not found; pycma then (after warning) treats it as
            # an ordinary sample, which is what it is.
            warnings.filterwarnings("ignore", message="orphanated injected solution")
            self._with_own_rng(lambda: self._es.tell(solutions, fitness, check_points=False))
        self._mean = np.array(self._es.mean, dtype=np.float64)
