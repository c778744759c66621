"""The ask/tell optimisers on test functions: reached values, pycma agreement, bounds, seeds."""

import statistics
from pathlib import Path

import numpy as np
import pytest
import torch

from mbrl.optim import OPTIMIZERS, PyCMA, VectorisedCMA, make_optimizer, minimize


def sphere(x: torch.Tensor) -> torch.Tensor:
    return (x**2).sum(1)


def rosenbrock(x: torch.Tensor) -> torch.Tensor:
    return (100 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1 - x[:, :-1]) ** 2).sum(1)


def generations_to(fun, name: str, x0, popsize: int, target: float, budget: int, seed: int):
    opt = make_optimizer(name, x0, 0.5, popsize, seed=seed)
    for g in range(1, budget + 1):
        x = opt.ask()
        f = fun(x)
        if float(f.min()) < target:
            return g
        opt.tell(x, f)
    return budget + 1


@pytest.mark.parametrize("name", ["cma", "cma-vec"])
@pytest.mark.parametrize("seed", [1, 2])
def test_cma_backends_reach_the_same_values_on_the_same_budgets(name: str, seed: int) -> None:
    _, f_sphere = minimize(sphere, make_optimizer(name, np.ones(10), 0.5, 10, seed=seed), 200)
    assert f_sphere < 1e-10
    _, f_rosen = minimize(rosenbrock, make_optimizer(name, np.zeros(5), 0.5, 8, seed=seed), 400)
    assert f_rosen < 1e-12


@pytest.mark.parametrize(("fun", "dim", "popsize", "budget"),
                         [(sphere, 10, 10, 400), (rosenbrock, 5, 8, 800)])
def test_vectorised_cma_converges_about_as_fast_as_pycma(fun, dim: int, popsize: int, budget: int):
    # Over the same seeds, the generations needed to reach 1e-8 differ by at most 1.5x
    # (pycma's active CMA is a little faster on Rosenbrock).
    counts = {
        name: statistics.median(generations_to(fun, name, np.full(dim, 0.0 if fun is rosenbrock
                                                                   else 1.0), popsize, 1e-8,
                                               budget, seed) for seed in (1, 2, 3))
        for name in ("cma", "cma-vec")
    }
    assert counts["cma"] <= budget and counts["cma-vec"] <= budget
    assert 1 / 1.5 <= counts["cma-vec"] / counts["cma"] <= 1.5, counts


def test_cem_solves_the_sphere_with_a_large_population() -> None:
    # From f = 10. CEM sometimes collapses a coordinate's std early, hence the two bounds.
    fs = [minimize(sphere, make_optimizer("cem", np.ones(10), 0.5, 200, seed=s), 60)[1]
          for s in (1, 2, 3, 4, 5)]
    assert statistics.median(fs) < 1e-10 and max(fs) < 0.05


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_candidates_and_mean_respect_the_bounds(name: str) -> None:
    # The minimiser (3, 3, 3) lies outside the box, so the search pushes against the bound.
    lower, upper = np.array([-1.0, -2.0, 0.0]), np.array([1.0, 0.5, 0.25])
    opt = make_optimizer(name, np.zeros(3) + 0.1, 2.0, 50, lower=lower, upper=upper, seed=4)
    for _ in range(30):
        x = opt.ask()
        assert x.shape == (50, 3) and x.dtype == torch.float64
        assert bool((x >= torch.as_tensor(lower)).all() and (x <= torch.as_tensor(upper)).all())
        opt.tell(x, ((x - 3) ** 2).sum(1))
    assert np.all(opt.mean >= lower) and np.all(opt.mean <= upper)
    np.testing.assert_allclose(opt.mean, upper, atol=0.05)


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_a_seed_fixes_the_samples(name: str) -> None:
    def run(seed: int) -> list[torch.Tensor]:
        opt = make_optimizer(name, np.zeros(4), 0.5, 12, seed=seed)
        out = []
        for _ in range(3):
            x = opt.ask()
            out.append(x.clone())
            np.random.rand(7)  # other users of numpy's global RNG must not matter
            opt.tell(x, sphere(x))
        return out

    a, b, c = run(5), run(5), run(6)
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert not torch.equal(a[0], c[0])


def test_pycma_leaves_numpys_global_rng_alone() -> None:
    np.random.seed(123)
    expected = np.random.rand(3)
    np.random.seed(123)
    opt = PyCMA(np.zeros(3), 0.5, 10, seed=1)
    x = opt.ask()
    opt.tell(x, sphere(x))
    np.testing.assert_array_equal(np.random.rand(3), expected)


def test_pycma_never_stops_on_flat_fitness() -> None:
    # pycma's stop() would fire on constant fitness; our loop ignores it and keeps sampling.
    opt = PyCMA(np.zeros(3), 0.5, 10, seed=1)
    for _ in range(20):
        x = opt.ask()
        opt.tell(x, torch.zeros(10))
    assert opt.generation == 20


def test_nan_costs_rank_last() -> None:
    opt = VectorisedCMA(np.zeros(2), 0.5, 20, seed=1)
    for _ in range(40):
        x = opt.ask()
        f = sphere(x - 1)
        f[::3] = float("nan")
        opt.tell(x, f)
    np.testing.assert_allclose(opt.mean, [1.0, 1.0], atol=1e-3)


def test_tell_needs_the_last_asked_tensor_and_one_cost_each() -> None:
    opt = make_optimizer("cma-vec", np.zeros(2), 0.5, 6)
    x = opt.ask()
    with pytest.raises(ValueError, match="last ask"):
        opt.tell(x.clone(), sphere(x))
    with pytest.raises(ValueError, match="expected 6 costs"):
        opt.tell(x, sphere(x)[:5])
    opt.tell(x, sphere(x).numpy())
    with pytest.raises(ValueError, match="last ask"):
        opt.tell(x, sphere(x))


def test_unknown_backend_names_a_close_match() -> None:
    with pytest.raises(ValueError, match="did you mean `cma-vec`"):
        make_optimizer("cma_vec", np.zeros(2), 0.5, 6)


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_asked_candidates_survive_later_generations(name: str) -> None:
    # the vectorised sampler reuses its arrays from one generation to the next
    opt = make_optimizer(name, np.zeros(6), 0.5, 20, lower=-1.0, upper=1.0, seed=2)
    first = opt.ask()
    kept = first.clone()
    opt.tell(first, (first**2).sum(1))
    second = opt.ask()
    assert torch.equal(first, kept)
    assert not torch.equal(first, second)


# -- cma-vec's samplers ------------------------------------------------------------------------
def test_torch32_sampler_solves_what_numpy_solves_within_bounds_and_seeded() -> None:
    torch32 = {"sampler": "torch32"}
    _, f_sphere = minimize(sphere, make_optimizer("cma-vec", np.ones(10), 0.5, 10, seed=1,
                                                  options=torch32), 200)
    assert f_sphere < 1e-10
    _, f_rosen = minimize(rosenbrock, make_optimizer("cma-vec", np.zeros(5), 0.5, 8, seed=1,
                                                     options=torch32), 400)
    assert f_rosen < 1e-12
    lower, upper = np.array([-1.0, -2.0, 0.0]), np.array([1.0, 0.5, 0.25])

    def run(seed: int) -> list[torch.Tensor]:
        opt = make_optimizer("cma-vec", np.zeros(3) + 0.1, 2.0, 50, lower=lower, upper=upper,
                             seed=seed, options=torch32)
        out = []
        for _ in range(30):
            x = opt.ask()
            assert x.dtype == torch.float64
            assert bool((x >= torch.as_tensor(lower)).all() and (x <= torch.as_tensor(upper)).all())
            out.append(x.clone())
            opt.tell(x, ((x - 3) ** 2).sum(1))
        np.testing.assert_allclose(opt.mean, upper, atol=0.05)
        return out

    a, b, c = run(5), run(5), run(6)
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert not torch.equal(a[0], c[0])


@pytest.mark.parametrize("sampler", ["numpy", "torch32"])
def test_samples_follow_the_current_covariance(sampler: str) -> None:
    # after a few updates C is far from the identity; the next generation's samples must have
    # mean `mean` and covariance sigma^2 C (checked on 20 000 samples)
    opt = VectorisedCMA(np.zeros(3), 0.5, 20_000, seed=3, sampler=sampler)
    scale = torch.tensor([1.0, 10.0, 100.0])
    for _ in range(3):
        x = opt.ask()
        opt.tell(x, (((x - 0.2) * scale) ** 2).sum(1) + x[:, 0] * x[:, 1])
    mean, cov = opt._mean.copy(), opt.sigma**2 * opt.C
    x = opt.ask().numpy()
    assert not np.allclose(opt.C, np.eye(3), atol=0.1)
    np.testing.assert_allclose(x.mean(0), mean, atol=0.05 * np.sqrt(np.diag(cov)).max())
    np.testing.assert_allclose(np.cov(x.T), (cov + cov.T) / 2, rtol=0.05,
                               atol=0.05 * np.abs(cov).max())


def test_an_unknown_sampler_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown sampler `torch16`"):
        make_optimizer("cma-vec", np.zeros(2), 0.5, 6, options={"sampler": "torch16"})


@pytest.mark.parametrize(("dim", "popsize"), [(60, 400), (6, 20)])
def test_torch32s_lean_update_is_the_reference_update_up_to_rounding(dim: int,
                                                                     popsize: int) -> None:
    # the same candidates and costs through both updates, from the same state each generation;
    # the costs pull towards a bound, so clipped candidates are among the selected
    lean = VectorisedCMA(np.zeros(dim), 0.5, popsize, lower=-1.0, upper=1.0, seed=4,
                         sampler="torch32")
    reference = VectorisedCMA(np.zeros(dim), 0.5, popsize, lower=-1.0, upper=1.0, seed=4,
                              sampler="torch32")
    weights = np.arange(1, dim + 1)
    for _ in range(6):
        x, y = lean.ask(), reference.ask()
        assert torch.equal(x, y)
        costs = (((x.numpy() - 0.9) ** 2) * weights).sum(1)
        assert (x.numpy() == 1.0).any(1).mean() > 0.1
        lean.tell(x, costs)
        reference.sampler = "numpy"  # the tutorial's update, on the torch32 samples
        reference.tell(y, costs)
        reference.sampler = "torch32"
        np.testing.assert_allclose(lean._mean, reference._mean, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(lean.C, reference.C, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(lean.p_sigma, reference.p_sigma, rtol=1e-12, atol=1e-15)
        assert lean.sigma == pytest.approx(reference.sigma, rel=1e-13)
        # the next generation from the same state
        reference._mean, reference.C = lean._mean.copy(), lean.C.copy()
        reference.p_sigma, reference.p_c = lean.p_sigma.copy(), lean.p_c.copy()
        reference.sigma = lean.sigma


def test_uniform_and_per_coordinate_bounds_clip_alike() -> None:
    scalar = VectorisedCMA(np.zeros(5), 2.0, 50, lower=-1.0, upper=0.5, seed=9)
    arrays = VectorisedCMA(np.zeros(5), 2.0, 50, lower=np.full(5, -1.0),
                           upper=[0.5, 0.5, 0.5, 0.5, 0.5], seed=9)
    x, y = scalar.ask(), arrays.ask()
    assert torch.equal(x, y) and float(x.max()) == 0.5 and float(x.min()) == -1.0


def test_the_environment_chooses_the_default_sampler(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("MBRL_CMA_SAMPLER", raising=False)
    assert VectorisedCMA(np.zeros(2), 0.5, 6).sampler == "torch32"
    monkeypatch.setenv("MBRL_CMA_SAMPLER", "numpy")
    assert VectorisedCMA(np.zeros(2), 0.5, 6).sampler == "numpy"
    assert VectorisedCMA(np.zeros(2), 0.5, 6, sampler="torch32").sampler == "torch32"
    monkeypatch.setenv("MBRL_CMA_SAMPLER", "torch16")
    with pytest.raises(ValueError, match="MBRL_CMA_SAMPLER must be one of numpy, torch32"):
        VectorisedCMA(np.zeros(2), 0.5, 6)


def test_a_new_optimiser_is_one_file_and_one_line(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """A file with a `BoxOptimizer` and its `Options`, and its line in `OPTIMIZERS`: the config
    reaches its options by name, and the planner runs it."""
    import sys

    from mbrl.config import ConfigError, RunConfig, from_data, validate
    from mbrl.optim import OPTIMIZERS
    from mbrl.planner import MPCPlanner

    (tmp_path / "toy_search.py").write_text(
        "from dataclasses import dataclass\n"
        "import numpy as np\n"
        "from mbrl.optim.base import BoxOptimizer\n\n\n"
        "class RandomSearch(BoxOptimizer):\n"
        "    @dataclass(frozen=True)\n"
        "    class Options:\n"
        "        spread: float = 1.0\n"
        '        """how far from the mean it samples"""\n\n'
        "    def __init__(self, x0, sigma0, popsize, *, lower=None, upper=None, seed=0,\n"
        "                 spread=1.0):\n"
        "        super().__init__(x0, sigma0, popsize, lower=lower, upper=upper, seed=seed)\n"
        "        self.spread, self._rng = spread, np.random.default_rng(seed)\n\n"
        "    def _sample(self):\n"
        "        return self._mean + self.spread * self._rng.standard_normal(\n"
        "            (self.popsize, self.dim))\n\n"
        "    def _update(self, candidates, costs):\n"
        "        self._mean = candidates[int(np.argmin(costs))].copy()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "toy_search", raising=False)
    monkeypatch.setitem(OPTIMIZERS, "random", "toy_search:RandomSearch")
    config = validate(from_data({"plan": {"optimizer": "random", "horizon": 3, "samples": 16,
                                          "options": {"spread": 1}}}, "c.toml",
                                RunConfig("cartpole")))
    assert config.plan.options == {"spread": 1.0}
    with pytest.raises(ConfigError, match=r"no option `sprad`.*did you mean `spread`"):
        from_data({"plan": {"optimizer": "random", "options": {"sprad": 1}}}, "c.toml",
                  RunConfig("cartpole"))
    mpc = MPCPlanner(lambda s, a: s + 0.1 * a, lambda t: -(t[..., 0] - 1).abs().mean(-1),
                     -1.0, 1.0, config.plan)
    assert mpc.act(np.zeros(1))[0] > 0


# -- mppi --------------------------------------------------------------------------------------
def test_mppi_with_fixed_noise_settles_near_the_minimum() -> None:
    opt = make_optimizer("mppi", np.ones(4), 0.2, 200, seed=3,
                         options={"std_decay": 1.0, "temperature": 0.5})
    for _ in range(60):
        x = opt.ask()
        opt.tell(x, sphere(x - 0.25))
    np.testing.assert_allclose(opt.mean, 0.25, atol=0.05)  # fixed noise: near, not exactly


def test_mppi_weights_follow_the_temperature() -> None:
    x = np.array([[0.0], [1.0], [2.0], [3.0]])
    costs = np.array([0.0, 1.0, 2.0, np.nan])

    def mean(temperature: float) -> float:
        opt = make_optimizer("mppi", np.zeros(1), 0.5, 4, seed=0,
                             options={"temperature": temperature})
        opt._update(x, np.where(np.isnan(costs), np.inf, costs))
        return float(opt._mean[0])

    spread = float(np.std(costs[:3]))
    expected = np.exp(-costs[:3] / (1.0 * spread))
    assert mean(1.0) == pytest.approx(float(expected @ x[:3, 0] / expected.sum()))
    assert mean(1e-3) == pytest.approx(0.0, abs=1e-9)  # cold: the best sample
    assert mean(1e3) == pytest.approx(1.0, abs=1e-2)   # hot: the finite ones' average


def test_mppi_std_decay_shrinks_the_noise() -> None:
    opt = make_optimizer("mppi", np.zeros(2), 0.5, 8, seed=0, options={"std_decay": 0.5})
    for _ in range(3):
        x = opt.ask()
        opt.tell(x, sphere(x))
    assert opt.std == pytest.approx(0.0625)
    with pytest.raises(ValueError, match="std_decay"):
        make_optimizer("mppi", np.zeros(2), 0.5, 8, options={"std_decay": 1.5})
