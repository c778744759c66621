"""Is the CartPole spec satisfiable from a given start at all? An optimisation bound, no learning.

`always (|x| < 0.1 and |theta| < 12 deg)` over CartPole-v0's 201 states (the reset state and
200 steps). For each evaluation seed this script takes the env's real reset state and asks:

* **lp**: the best robustness any *continuous* force in [-10, 10] N could reach on CartPole's
  equations linearised at the upright (gym's own Euler step, tau = 0.02 s). A linear programme
  (HiGHS via scipy). The env only applies +-10 N, so on the linearised model this is an upper
  bound for any controller, learned or not.
* **milp bound**: the same with the force restricted to +-10 N, the env's real action set (one
  binary a step; HiGHS branch and bound). Its dual bound is a proven upper bound for bang-bang
  control on the linearised model at any time limit: where it is < 0, no sequence of the env's
  actions satisfies the spec from that start.
* **nonlinear**: the best continuous force found on gym's *nonlinear* equations (sequential
  linear programming from the LP's forces, trust region on the force change): a simulated
  trajectory, so a lower bound for continuous force; close to `lp` means the linearisation does
  not decide the answer.

The LP and the MILP are `mbrl.bounds`' (shared with `mbrl reproduce`); the nonlinear check is
this script's own. Where a bound is > 0 it does not prove the seed satisfiable: the planner's
own episodes (docs/results.md) are the constructive evidence there.

    python benchmarks/cartpole_feasibility.py --seeds 1000-1029 [--time-limit 10]
    python benchmarks/cartpole_feasibility.py --skip-nonlinear --results runs/.../eval [...]

With `--results`, each `mbrl evaluate` folder's ρ and ρ / milp bound per seed, and the mean
ratio over the satisfiable starts (issue 15's measure), are printed beside the bounds.

The model-based planner (docs/results.md, CartPole) is judged against these bounds.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
from scipy.optimize import linprog

# the bounds themselves live in mbrl (`mbrl reproduce` divides CartPole's robustness by them)
from mbrl.bounds import STEPS, THETA_MAX, X_MAX, linear_model, solve_lp, solve_milp, state_maps

__all__ = ["STEPS", "THETA_MAX", "X_MAX", "linear_model", "margin", "nonlinear_step",
           "solve_lp", "solve_milp", "solve_nonlinear", "state_maps", "tracked"]


def nonlinear_step(u, s: np.ndarray, f: np.ndarray) -> np.ndarray:
    """gym CartPole's Euler step for a batch of states (..., 4) and continuous forces (...)."""
    x, x_dot, th, th_dot = np.moveaxis(s, -1, 0)
    cos, sin = np.cos(th), np.sin(th)
    temp = (f + u.polemass_length * th_dot**2 * sin) / u.total_mass
    th_acc = (u.gravity * sin - cos * temp) / (
        u.length * (4.0 / 3.0 - u.masspole * cos**2 / u.total_mass))
    x_acc = temp - u.polemass_length * th_acc * cos / u.total_mass
    return np.stack([x + u.tau * x_dot, x_dot + u.tau * x_acc,
                     th + u.tau * th_dot, th_dot + u.tau * th_acc], axis=-1)


def rollout(u, s0: np.ndarray, forces: np.ndarray) -> np.ndarray:
    states = [s0]
    for f in forces:
        states.append(nonlinear_step(u, states[-1], f))
    return np.array(states)


def margin(states: np.ndarray) -> float:
    return float(min(np.min(X_MAX - np.abs(states[:, 0])),
                     np.min(THETA_MAX - np.abs(states[:, 2]))))


def tracked(u, s0, forces, a, b, force):
    """The LP's forces replayed on the nonlinear model with an LQR correction towards the LP's
    own (linear) trajectory, so the unstable open loop does not run away; returns the forces."""
    from scipy.linalg import solve_discrete_are

    q, r = np.diag([10.0, 1.0, 10.0, 1.0]), np.array([[1e-3]])
    bb = b[:, None]
    p = solve_discrete_are(a, bb, q, r)
    k = np.linalg.solve(r + bb.T @ p @ bb, bb.T @ p @ a)[0]
    free, gain = state_maps(a, b, s0, len(forces))
    nominal = free + gain @ forces
    s, out = s0.copy(), []
    for t, f in enumerate(forces):
        f = float(np.clip(f - k @ (s - nominal[t]), -force, force))
        out.append(f)
        s = nonlinear_step(u, s, np.float64(f))
    return np.array(out)


def solve_nonlinear(u, s0, forces, force, iters=40, eps=1e-6):
    """Sequential LP on the nonlinear model: linearise along the trajectory, move within a
    trust region, keep a step only if the simulated robustness improves."""
    best = np.clip(forces, -force, force)
    best_rho, radius = margin(rollout(u, s0, best)), 2.0
    n = len(best)
    for _ in range(iters):
        traj = rollout(u, s0, best)
        # per-step Jacobians by central differences: A_t (4x4), B_t (4)
        a_t = np.empty((n, 4, 4))
        for j in range(4):
            d = np.zeros(4)
            d[j] = eps
            a_t[:, :, j] = (nonlinear_step(u, traj[:-1] + d, best)
                            - nonlinear_step(u, traj[:-1] - d, best)) / (2 * eps)
        b_t = (nonlinear_step(u, traj[:-1], best + eps)
               - nonlinear_step(u, traj[:-1], best - eps)) / (2 * eps)
        # deviation maps: ds_{t+1} = A_t ds_t + B_t dF_t, ds_0 = 0
        gain = np.zeros((n + 1, 4, n))
        for t in range(n):
            gain[t + 1] = a_t[t] @ gain[t]
            gain[t + 1, :, t] += b_t[t]
        rows, upper = [], []
        for idx, limit in ((0, X_MAX), (2, THETA_MAX)):
            for sign in (1.0, -1.0):
                rows.append(np.hstack([sign * gain[:, idx, :], np.ones((n + 1, 1))]))
                upper.append(limit - sign * traj[:, idx])
        c = np.zeros(n + 1)
        c[-1] = -1.0
        lo = np.maximum(-force - best, -radius)
        hi = np.minimum(force - best, radius)
        res = linprog(c, A_ub=np.vstack(rows), b_ub=np.concatenate(upper),
                      bounds=[*zip(lo, hi, strict=True), (None, None)], method="highs")
        if res.status != 0:
            break
        trial = best + res.x[:n]
        rho = margin(rollout(u, s0, trial))
        if rho > best_rho:
            best, best_rho, radius = trial, rho, min(radius * 1.5, 2 * force)
        else:
            radius /= 2
            if radius < 1e-4:
                break
    return best_rho


def parse_seeds(text: str) -> list[int]:
    seeds: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        seeds += list(range(int(lo), int(hi or lo) + 1))
    return seeds


def read_rho(folders: list[str]) -> list[dict[int, float]]:
    """Per `mbrl evaluate` output folder (or a `DIR1+DIR2+...` of several, pooled), the
    executed robustness of each episode by its seed (their `results.json`)."""
    out = []
    for spec in folders:
        rho: dict[int, float] = {}
        for folder in spec.split("+"):
            report = json.loads((Path(folder) / "results.json").read_text(encoding="utf-8"))
            rho.update({int(e["seed"]): float(e["robustness"]) for e in report["episodes"]})
        out.append(rho)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="1000-1029", help="e.g. 1000-1029 or 1004,1009,1017")
    p.add_argument("--time-limit", type=float, default=10.0, help="MILP seconds per seed")
    p.add_argument("--lp-only", action="store_true",
                   help="only the LP bound (fast: for the mean over many starts)")
    p.add_argument("--skip-nonlinear", action="store_true",
                   help="leave out the nonlinear check (the LP and MILP bounds only)")
    p.add_argument("--results", nargs="+", default=[], metavar="DIR[+DIR...]",
                   help="`mbrl evaluate` output folders (several joined by + are pooled): "
                   "each one's ρ and ρ / bound per seed beside the bounds (bound = the lower "
                   "of milp and lp, as mbrl.bounds.cartpole_bound), and the mean ratio over "
                   "the satisfiable starts (bound > 0); the seeds are theirs")
    args = p.parse_args(argv)
    warnings.filterwarnings("ignore", message=".*out of date")
    env = gym.make("CartPole-v0")
    a, b = linear_model(env)
    force = env.unwrapped.force_mag  # type: ignore[attr-defined]
    rhos = read_rho(args.results)
    seeds = sorted(set().union(*rhos)) if rhos else parse_seeds(args.seeds)
    extra = "".join(f" ρ ({i + 1}) | ρ / bound ({i + 1}) |" for i in range(len(rhos)))
    print("| seed | x0 | x_dot0 | theta0 | theta_dot0 | lp bound | nonlinear | milp bound (+-10 N) "
          "| s |" + extra)
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|" + "---:|---:|" * len(rhos))
    rows: list[tuple[float, float, float]] = []
    ratios: list[list[tuple[float, float]]] = [[] for _ in rhos]
    for seed in seeds:
        s0, _ = env.reset(seed=seed)
        s0 = np.asarray(s0, dtype=np.float64)
        started = time.perf_counter()
        lp, forces = solve_lp(s0, a, b, force)
        nl = up = float("nan")
        if not args.lp_only:
            if not args.skip_nonlinear:
                nl = solve_nonlinear(env.unwrapped, s0,
                                     tracked(env.unwrapped, s0, forces, a, b, force), force)
            up = solve_milp(s0, a, b, force, args.time_limit)
        rows.append((lp, nl, up))
        cells = ""
        for i, rho in enumerate(rhos):
            if seed not in rho:
                cells += " – | – |"
                continue
            bound = min(up, lp)  # both bound bang-bang control; a stopped MILP can be above
            if bound > 0:
                ratios[i].append((rho[seed] / bound, rho[seed]))
            cells += f" {rho[seed]:+.4f} | {rho[seed] / bound:.2f} |" if bound > 0 else \
                f" {rho[seed]:+.4f} | – |"
        print(f"| {seed} | {s0[0]:+.4f} | {s0[1]:+.4f} | {s0[2]:+.4f} | {s0[3]:+.4f} "
              f"| {lp:.4f} | {nl:.4f} | {up:.4f} "
              f"| {time.perf_counter() - started:.0f} |{cells}", flush=True)
    env.close()
    cols = np.array(rows)
    print(f"\n{len(rows)} starts; mean of the bounds: lp {np.mean(cols[:, 0]):.4f}, "
          f"nonlinear {np.mean(cols[:, 1]):.4f}, milp {np.mean(cols[:, 2]):.4f}; "
          f"starts with lp < 0: {int(np.sum(cols[:, 0] < 0))}, "
          f"with milp bound < 0: {int(np.sum(cols[:, 2] < 0))}")
    for i, (folder, pairs) in enumerate(zip(args.results, ratios, strict=True)):
        if pairs:
            r = np.array(pairs)
            print(f"({i + 1}) {folder}: {len(pairs)} satisfiable starts, mean ρ / bound "
                  f"{r[:, 0].mean():.3f} (min {r[:, 0].min():.3f}), mean ρ {r[:, 1].mean():.4f}, "
                  f"ρ > 0 in {int(np.sum(r[:, 1] > 0))}/{len(pairs)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
