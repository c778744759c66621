"""``"cma-vec"``: a vectorised (mu/mu_w, lambda)-CMA-ES (`mbrl.optim`).

What goes in: `BoxOptimizer`'s arguments and `VectorisedCMA.Options` (`[plan.options]`:
`sampler`). What comes out: whole-population samples and updates as array operations.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
import torch

from mbrl.optim.base import BoxOptimizer, Vector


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

    @dataclass(frozen=True)
    class Options:
        sampler: str | None = None
        """`torch32` (float32 draws with torch) or `numpy` (float64 draws, the earlier
        default); unset: `MBRL_CMA_SAMPLER` from the environment, else `torch32`"""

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
