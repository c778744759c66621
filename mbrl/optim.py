"""Ask/tell black-box optimisers over boxes in R^D; they know nothing about models or specs.

What goes in: a start point `x0` (D,), a step size `sigma0`, a population size, optional box
bounds and a seed. Then, per generation, `ask()` hands out a `(popsize, D)` float64 tensor of
candidates inside the bounds and `tell(candidates, costs)` takes one cost per candidate
(**lower is better**, as in pycma; the planner passes minus the robustness).
What comes out: the distribution's `mean` (D,), clipped into the bounds, which the planner shifts
to warm-start the next control step.

Backends (`make_optimizer(name, ...)`):

- ``"cma"``: pycma's `CMAEvolutionStrategy` (the user's named dependency), configured to be cheap:
  no boundary handler (its per-solution transforms doubled the cost; we clip ourselves), no log
  files, no printing, `ask_geno` instead of `ask`, fitness as a list, no per-solution repair in
  `tell`. What remains is pycma's per-solution bookkeeping (docs/planner.md has the numbers).
- ``"cma-vec"``: the standard (mu/mu_w, lambda)-CMA-ES of Hansen's tutorial (arXiv:1604.00772,
  Table 1 defaults, positive weights only): cumulative step-size adaptation, rank-one plus rank-mu
  covariance update, every generation sampled and updated with a handful of array operations;
  the samples drawn in float32 with torch (`sampler="torch32"`, the default; ``"numpy"``: in
  float64 with numpy, the earlier default, another random stream; `VectorisedCMA`).
- ``"cem"``: the cross-entropy method with a diagonal Gaussian (elite fraction, smoothed update),
  a cheap baseline.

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
import math
import os
import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import torch
from torch import Tensor

Vector = np.ndarray | Tensor | list[float]
Costs = Tensor | np.ndarray | list[float]


class BoxOptimizer:
    """Common part of every backend: bounds, clipping and the ask/tell bookkeeping.

    A subclass implements `_sample() -> (popsize, D) float64 samples` and
    `_update(candidates, costs)` (the clipped samples, as evaluated), and keeps `_mean` (D,)
    float64 up to date; all three are numpy arrays.
    """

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


class PyCMA(BoxOptimizer):
    """pycma's `CMAEvolutionStrategy` behind the ask/tell interface.

    `options` are pycma options merged over the cheap defaults below (e.g.
    ``{"CMA_diagonal": True}``). pycma draws from numpy's global legacy RNG; we swap in our own
    state around every call, so runs are reproducible and other numpy users are undisturbed.
    """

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
        options: Mapping[str, Any] | None = None,
    ) -> None:
        import cma  # type: ignore[import-untyped]

        super().__init__(x0, sigma0, popsize, lower=lower, upper=upper, seed=seed)
        opts = {**self.CHEAP_OPTIONS, "popsize": self.popsize, **(options or {})}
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


class VectorisedCMA(BoxOptimizer):
    """(mu/mu_w, lambda)-CMA-ES with whole-population array operations.

    Parameters follow Hansen's tutorial (arXiv:1604.00772, Table 1) with mu = lambda // 2 positive
    log-weights. C is eigendecomposed once per generation, when the next generation is sampled
    (so the last `tell` of a control step, whose C nobody samples from, costs none).

    `sampler` (default `DEFAULT_SAMPLER`; `MBRL_CMA_SAMPLER` in the environment, when set,
    chooses it for whole runs): ``"torch32"`` (the default: the same closed-loop quality on
    CartPole as ``"numpy"``, docs/planner.md) draws the standard normals with a torch generator
    in float32, forms the samples as a float32 matrix product (about four times cheaper at
    3000 x 60) and updates with fewer passes (`_update_lean`: the same update up to float64
    rounding); ``"numpy"`` (the default before) draws them with numpy's generator in float64
    and updates as the tutorial writes it (bit for bit the earlier revisions' values). The
    torch32 candidates carry float32's 24 bits, which is all the model ever sees of them (the
    planner feeds it float32); the update stays float64. The two samplers are different
    random streams: the same seed gives different (equally distributed) candidates.
    """

    SAMPLERS = ("numpy", "torch32")
    DEFAULT_SAMPLER = "torch32"

    def __init__(
        self,
        x0: Vector,
        sigma0: float,
        popsize: int,
        *,
        lower: Vector | float | None = None,
        upper: Vector | float | None = None,
        seed: int = 0,
        sampler: str | None = None,
    ) -> None:
        super().__init__(x0, sigma0, popsize, lower=lower, upper=upper, seed=seed)
        if sampler is None:
            sampler = os.environ.get("MBRL_CMA_SAMPLER", self.DEFAULT_SAMPLER)
            if sampler not in self.SAMPLERS:
                raise ValueError(f"MBRL_CMA_SAMPLER must be one of {', '.join(self.SAMPLERS)}, "
                                 f"not `{sampler}`")
        if sampler not in self.SAMPLERS:
            raise ValueError(f"unknown sampler `{sampler}` (known: {', '.join(self.SAMPLERS)})")
        self.sampler = sampler
        n, lam = self.dim, self.popsize
        mu = lam // 2
        w = math.log((lam + 1) / 2) - np.log(np.arange(1, mu + 1))
        self.weights = w / w.sum()
        mueff = float(1 / (self.weights**2).sum())
        self.mu, self.mueff = mu, mueff
        self.c_sigma = (mueff + 2) / (n + mueff + 5)
        self.d_sigma = 1 + 2 * max(0.0, math.sqrt((mueff - 1) / (n + 1)) - 1) + self.c_sigma
        self.c_c = (4 + mueff / n) / (n + 4 + 2 * mueff / n)
        self.c_1 = 2 / ((n + 1.3) ** 2 + mueff)
        self.c_mu = min(1 - self.c_1, 2 * (mueff - 2 + 1 / mueff) / ((n + 2) ** 2 + mueff))
        self.chi_n = math.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n**2))
        self.sigma = self.sigma0
        self.p_sigma = np.zeros(n)
        self.p_c = np.zeros(n)
        self.C = np.eye(n)
        self._B = np.eye(n)  # C = B diag(D^2) B^T
        self._D = np.ones(n)
        self._rng = np.random.default_rng(self.seed)
        self._eigen_due = False  # C changed since B and D were computed
        self._identity = True  # B = I and D = 1 exactly (the first generation)
        # Longest step (in C's metric) a clipped candidate may contribute (Hansen's tutorial,
        # "repair"): projection can stretch a step far along a direction C deems unlikely.
        self._max_mahalanobis = math.sqrt(n) + 2 * n / (n + 2)
        self._sampled = np.empty(0)
        self._z = np.empty((lam, n))
        self._step = np.empty((lam, n))  # becomes `_sampled`: read by `_update`, then reused
        if sampler == "torch32":
            self._torch_rng = torch.Generator().manual_seed(self.seed)
            self._z32 = torch.empty((lam, n))
            self._step32 = torch.empty((lam, n))
            self._selected = np.empty((mu, n))
            self._unclipped = np.empty((mu, n))
            self._root_weights = np.sqrt(self.weights)[:, None]

    def _sample(self) -> np.ndarray:
        if self._eigen_due:
            self._eigen()
        if self.sampler == "torch32":
            return self._sample_torch32()
        # mean + (sigma z D) B^T, evaluated in the same order as that expression but into two
        # arrays kept across generations: a fresh (popsize, D) array each time cost more than
        # the product itself at 3000 x 60 (docs/planner.md); the values are bit for bit the same.
        z = self._rng.standard_normal((self.popsize, self.dim), out=self._z)
        if self._identity:  # sigma z D B^T with D = 1, B = I: the same values, no product
            step = np.multiply(self.sigma, z, out=self._step)
        else:
            np.multiply(z, self._D, out=z)
            np.multiply(self.sigma, z, out=z)
            step = np.matmul(z, self._B.T, out=self._step)
        self._sampled = np.add(self._mean, step, out=step)
        return self._sampled

    def _sample_torch32(self) -> np.ndarray:
        # z (sigma D B^T) in float32 with a float32 z; into float64 for the update
        z = torch.randn((self.popsize, self.dim), generator=self._torch_rng, out=self._z32)
        if self._identity:
            step = torch.mul(z, self.sigma, out=self._step32)
        else:
            scaled = torch.from_numpy((self.sigma * self._D[:, None] * self._B.T)
                                      .astype(np.float32))
            step = torch.mm(z, scaled, out=self._step32)
        self._sampled = np.add(self._mean, step.numpy(), out=self._step)
        return self._sampled

    def _update(self, candidates: np.ndarray, costs: np.ndarray) -> None:
        if self.sampler == "torch32":
            self._update_lean(candidates, costs)
            return
        order = np.argsort(costs, kind="stable")[: self.mu]
        selected = candidates[order]
        clipped = (selected != self._sampled[order]).any(1, keepdims=True)
        # (mu, n) steps / sigma, then the same in C's eigenbasis, whitened; in place, the
        # values of `(selected - mean) / sigma` and `(y_sel @ B) / D`
        y_sel = np.divide(np.subtract(selected, self._mean, out=selected), self.sigma,
                          out=selected)
        z_sel = np.matmul(y_sel, self._B)
        np.divide(z_sel, self._D, out=z_sel)
        length = np.maximum(np.linalg.norm(z_sel, axis=1, keepdims=True), 1e-300)
        shrink = np.where(clipped, np.minimum(self._max_mahalanobis / length, 1.0), 1.0)
        np.multiply(y_sel, shrink, out=y_sel)
        np.multiply(z_sel, shrink, out=z_sel)
        y_w = self.weights @ y_sel
        self._mean = self._mean + self.sigma * y_w

        z_w = self.weights @ z_sel
        self._adapt(y_w, z_w, (y_sel * self.weights[:, None]).T @ y_sel)

    def _adapt(self, y_w: np.ndarray, z_w: np.ndarray, rank_mu: np.ndarray) -> None:
        """The evolution paths, the covariance and the step size from the weighted step y_w,
        its whitened z_w and the rank-mu product (both updates' common tail)."""
        n = self.dim
        # Cumulative step-size adaptation on C^{-1/2} y_w = B z_w.
        cs = self.c_sigma
        self.p_sigma = (1 - cs) * self.p_sigma + math.sqrt(cs * (2 - cs) * self.mueff) * (
            self._B @ z_w)
        norm_ps = float(np.linalg.norm(self.p_sigma))
        g = self.generation + 1
        h_sigma = norm_ps / math.sqrt(1 - (1 - cs) ** (2 * g)) < (1.4 + 2 / (n + 1)) * self.chi_n
        cc = self.c_c
        self.p_c = (1 - cc) * self.p_c + h_sigma * math.sqrt(cc * (2 - cc) * self.mueff) * y_w

        # Rank-one plus rank-mu update; the (1 - h) term keeps C's scale when p_c is stalled.
        c1, cmu = self.c_1, self.c_mu
        delta_h = (1 - h_sigma) * cc * (2 - cc)
        self.C = ((1 - c1 - cmu + c1 * delta_h) * self.C
                  + c1 * np.outer(self.p_c, self.p_c) + cmu * rank_mu)
        self.sigma *= math.exp((cs / self.d_sigma) * (norm_ps / self.chi_n - 1))
        self._eigen_due = True

    def _update_lean(self, candidates: np.ndarray, costs: np.ndarray) -> None:
        """`_update`'s arithmetic with fewer passes over the (mu, D) steps (the torch32 path):
        the whitened steps z = y B / D only for their lengths (and only when a selected
        candidate was clipped), z_w from y_w (z is linear in y), the rank-mu product as
        (sqrt(w) y)^T (sqrt(w) y) (a symmetric product, half the work), the selected rows
        gathered into one array kept across generations. The same update up to float64
        rounding (tests/mbrl/test_optim.py)."""
        order = np.argsort(costs, kind="stable")[: self.mu]
        y_sel = np.take(candidates, order, axis=0, out=self._selected)
        clipped = (y_sel != np.take(self._sampled, order, axis=0, out=self._unclipped)).any(1)
        np.subtract(y_sel, self._mean, out=y_sel)
        np.divide(y_sel, self.sigma, out=y_sel)
        if clipped.any():
            z_sel = np.divide(np.matmul(y_sel, self._B, out=self._unclipped), self._D,
                              out=self._unclipped)
            length = np.maximum(np.linalg.norm(z_sel, axis=1), 1e-300)
            shrink = np.where(clipped, np.minimum(self._max_mahalanobis / length, 1.0), 1.0)
            np.multiply(y_sel, shrink[:, None], out=y_sel)
        y_w = self.weights @ y_sel
        z_w = (y_w @ self._B) / self._D
        self._mean = self._mean + self.sigma * y_w
        root_w = np.multiply(y_sel, self._root_weights, out=y_sel)
        self._adapt(y_w, z_w, root_w.T @ root_w)

    def _eigen(self) -> None:
        self.C = (self.C + self.C.T) / 2
        eigenvalues, self._B = np.linalg.eigh(self.C)
        # Floor the spectrum so a collapsed direction cannot make sampling degenerate.
        self._D = np.sqrt(np.maximum(eigenvalues, eigenvalues.max() * 1e-14))
        self._eigen_due, self._identity = False, False


class CEM(BoxOptimizer):
    """Cross-entropy method: diagonal Gaussian refitted to the elite fraction each generation.

    `alpha` is the weight kept on the old mean/std (mbrl-lib's smoothing); std starts at sigma0.
    """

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


OPTIMIZERS: dict[str, type[BoxOptimizer]] = {"cma": PyCMA, "cma-vec": VectorisedCMA, "cem": CEM}


def check_optimizer_name(name: str) -> None:
    """Raise `ValueError` (with a close match) unless `name` is in `OPTIMIZERS`."""
    if name not in OPTIMIZERS:
        close = difflib.get_close_matches(name, OPTIMIZERS, n=1)
        hint = f"; did you mean `{close[0]}`?" if close else ""
        raise ValueError(f"unknown optimizer `{name}` (known: {', '.join(OPTIMIZERS)}){hint}")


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
    """Build the backend called `name`; `options` go to its constructor (pycma: its options)."""
    check_optimizer_name(name)
    kwargs: dict[str, Any] = dict(options or {})
    if name == "cma":
        kwargs = {"options": kwargs}
    return OPTIMIZERS[name](x0, sigma0, popsize, lower=lower, upper=upper, seed=seed, **kwargs)


def minimize(
    fun: Callable[[Tensor], Tensor | np.ndarray], optimizer: BoxOptimizer, iterations: int
) -> tuple[np.ndarray, float]:
    """Run `iterations` generations of `fun` (a batch (N, D) -> costs (N,)); best seen (x, f)."""
    best_x, best_f = optimizer.mean, math.inf
    for _ in range(iterations):
        x = optimizer.ask()
        f = _array(fun(x)).ravel()
        i = int(np.argmin(f))
        if f[i] < best_f:
            best_x, best_f = x[i].numpy().copy(), float(f[i])
        optimizer.tell(x, f)
    return best_x, best_f
