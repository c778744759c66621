"""Proven upper bounds on the robustness any controller can reach on CartPole, no learning.

What goes in: a start state of `CartPole-v0` (or an evaluation seed, whose reset state is
used) and the spec of `specs/cartpole.stl`, `always (|x| < 0.1 and |theta| < 12 deg)` over the
201 states of an episode (the reset state and 200 steps).
What comes out: the best robustness reachable on CartPole's equations linearised at the
upright (gym's own Euler step, tau = 0.02 s), maximised

* over continuous forces in [-10, 10] N: a linear programme (`solve_lp`), an upper bound for
  any controller on the linearised model;
* over the env's real action set, +-10 N a step: a mixed-integer programme (`solve_milp`,
  HiGHS branch and bound), whose *dual* bound is a proven upper bound for bang-bang control at
  any time limit (a shorter limit gives a looser, still valid bound). Where it is < 0, no
  sequence of the env's actions satisfies the spec from that start.

`cartpole_bound(seed)` is the MILP bound of one evaluation seed: the anchor that the planner's
robustness is divided by; `against_bound(episodes)` gives rho / bound per seed and its mean
over the satisfiable starts (bound > 0), as `mbrl reproduce` reports it for CartPole. The
linearisation is accurate near the upright (benchmarks/cartpole_feasibility.py checks it
against gym's nonlinear equations); tests/mbrl/test_cartpole_feasibility.py checks that the
bounds are bounds.

Needs scipy (HiGHS), imported when a bound is first computed: `pip install 'stlc[bench]'`.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator, Sequence
from functools import cache
from typing import Any

import numpy as np

from mbrl.extras import require

X_MAX = 0.1
THETA_MAX = 12 * 2 * np.pi / 360  # gym's own threshold, the spec's `12 deg`
STEPS = 200
FORCE = 10.0
"""CartPole-v0's force magnitude (`force_mag`), N"""
SCIPY_EXTRA = "bench"


def _scipy_optimize() -> Any:
    """scipy.optimize, or `MissingExtraError` with the pip line (the `bench` extra has it)."""
    return require("scipy.optimize", extra=SCIPY_EXTRA, by="the CartPole robustness bound")


def linear_model(env: Any) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of s' = A s + B F for gym's Euler step, linearised at theta = theta_dot = 0."""
    u = env.unwrapped
    total, tau = u.total_mass, u.tau
    den = u.length * (4.0 / 3.0 - u.masspole / total)
    # theta_acc = (g theta - F / total) / den ; x_acc = F / total - pml theta_acc / total
    th_theta, th_f = u.gravity / den, -1.0 / (total * den)
    x_theta = -u.polemass_length * th_theta / total
    x_f = 1.0 / total - u.polemass_length * th_f / total
    a = np.eye(4)
    a[0, 1] = tau
    a[1, 2] = tau * x_theta
    a[2, 3] = tau
    a[3, 2] = tau * th_theta
    b = np.array([0.0, tau * x_f, 0.0, tau * th_f])
    return a, b


def state_maps(a: np.ndarray, b: np.ndarray, s0: np.ndarray,
               n: int) -> tuple[np.ndarray, np.ndarray]:
    """s_t = free[t] + gain[t] @ F for t = 0..n: free (n+1, 4), gain (n+1, 4, n)."""
    free = np.zeros((n + 1, 4))
    gain = np.zeros((n + 1, 4, n))
    free[0] = s0
    for t in range(n):
        free[t + 1] = a @ free[t]
        gain[t + 1] = a @ gain[t]
        gain[t + 1, :, t] += b
    return free, gain


def bound_problem(s0: np.ndarray, a: np.ndarray, b: np.ndarray,
                  n: int = STEPS) -> tuple[np.ndarray, np.ndarray]:
    """Variables z = (F_0..F_{n-1}, r); maximise r with |x_t| <= X_MAX - r, |theta_t| <= ..."""
    free, gain = state_maps(a, b, s0, n)
    rows, upper = [], []
    for idx, limit in ((0, X_MAX), (2, THETA_MAX)):
        for sign in (1.0, -1.0):
            # sign * (free + gain F) + r <= limit
            g = sign * gain[:, idx, :]
            rows.append(np.hstack([g, np.ones((n + 1, 1))]))
            upper.append(limit - sign * free[:, idx])
    return np.vstack(rows), np.concatenate(upper)


def solve_lp(s0: np.ndarray, a: np.ndarray, b: np.ndarray, force: float = FORCE,
             steps: int = STEPS) -> tuple[float, np.ndarray]:
    """(bound, forces) of the continuous-force LP over `steps` steps."""
    opt = _scipy_optimize()
    m, ub = bound_problem(s0, a, b, steps)
    n = m.shape[1] - 1
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = opt.linprog(c, A_ub=m, b_ub=ub, bounds=[(-force, force)] * n + [(None, None)],
                      method="highs")
    if res.status != 0:
        return float("nan"), np.zeros(n)
    return float(-res.fun), np.asarray(res.x[:n])


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """File descriptor 1 to /dev/null (HiGHS's C++ prints notes of its own there)."""
    sys.stdout.flush()
    saved, devnull = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def solve_milp(s0: np.ndarray, a: np.ndarray, b: np.ndarray, force: float = FORCE,
               time_limit: float = 10.0, steps: int = STEPS) -> float:
    """F_t = force * (2 p_t - 1) with p_t binary; the proven upper bound on r over `steps`
    steps (NaN if HiGHS gave none)."""
    opt = _scipy_optimize()
    m, ub = bound_problem(s0, a, b, steps)
    n = m.shape[1] - 1
    # substitute F = 2 force p - force: m_F F = 2 force m_F p - force m_F 1
    m_f, m_r = m[:, :n], m[:, n:]
    mp = np.hstack([2 * force * m_f, m_r])
    ubp = ub + force * m_f.sum(axis=1)
    c = np.zeros(n + 1)
    c[-1] = -1.0
    integrality = np.r_[np.ones(n), 0]
    bounds = opt.Bounds(np.r_[np.zeros(n), -np.inf], np.r_[np.ones(n), np.inf])
    with quiet_stdout():
        res = opt.milp(c, constraints=opt.LinearConstraint(mp, -np.inf, ubp),
                       integrality=integrality, bounds=bounds,
                       options={"time_limit": time_limit, "disp": False})
    dual = getattr(res, "mip_dual_bound", None)
    return float(-dual) if dual is not None and np.isfinite(dual) else float("nan")


def _env(seed: int) -> Any:
    """The evaluation episode's env (`mbrl.envs`' CartPole adapter), reset with `seed`."""
    from mbrl.envs import get_adapter

    adapter = get_adapter("cartpole")
    env = adapter.make_env(seed)
    obs, _ = env.reset(seed=seed)
    return adapter, env, obs


def reset_state(seed: int) -> np.ndarray:
    """CartPole's reset state for `seed`: what the evaluation episode of that seed starts from."""
    adapter, env, obs = _env(seed)
    env.close()
    return np.asarray(adapter.state_from_obs(obs), dtype=np.float64)


@cache
def _linear() -> tuple[np.ndarray, np.ndarray]:
    _, env, _ = _env(0)
    try:
        return linear_model(env)
    finally:
        env.close()


@cache
def cartpole_bound(seed: int, steps: int = STEPS, time_limit: float = 10.0) -> float:
    """The proven bound (+-10 N) of the evaluation episode reset with `seed`, over its first
    `steps` steps (an episode cut short by `episode_steps` is judged over its own length): the
    MILP's dual bound, or the continuous-force LP's value where that is lower (both are upper
    bounds; a MILP stopped early on a loaded machine can still be above the LP)."""
    a, b = _linear()
    s0, n = reset_state(seed), min(steps, STEPS)
    milp = solve_milp(s0, a, b, FORCE, time_limit, n)
    lp, _ = solve_lp(s0, a, b, FORCE, n)
    return float(np.nanmin([milp, lp]))


def against_bound(episodes: Sequence[tuple[int, float]], steps: int = STEPS,
                  time_limit: float = 10.0) -> dict[str, Any]:
    """Robustness against the bound for `(seed, rho)` episodes: per seed the bound and
    rho / bound (None where the start is unsatisfiable, bound <= 0), and over the satisfiable
    starts the mean ratio, their count and how many of them reached rho > 0."""
    per_seed: list[dict[str, Any]] = []
    ratios: list[float] = []
    satisfied = 0
    for seed, rho in episodes:
        bound = cartpole_bound(int(seed), steps, time_limit)
        ratio = rho / bound if bound > 0 else None
        if ratio is not None:
            ratios.append(ratio)
            satisfied += rho > 0
        per_seed.append({"seed": int(seed), "rho": rho, "bound": bound, "ratio": ratio})
    return {"per_seed": per_seed, "satisfiable": len(ratios),
            "satisfied_of_satisfiable": satisfied,
            "ratio_mean": float(np.mean(ratios)) if ratios else None,
            "time_limit": time_limit, "steps": min(steps, STEPS)}


__all__ = ["FORCE", "STEPS", "THETA_MAX", "X_MAX", "against_bound", "bound_problem",
           "cartpole_bound", "linear_model", "reset_state", "solve_lp", "solve_milp",
           "state_maps"]
