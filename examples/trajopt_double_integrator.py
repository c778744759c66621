"""Trajectory optimisation through a differentiable robustness kernel (torch).

A point mass in the plane (a double integrator: position p, velocity v, acceleration u, with
|u_i| <= 1) starts at rest at (0, 0). The spec asks it to reach the goal box around (1, 1) and
stay there for the last 10 steps, without ever entering the square obstacle around
(0.5, 0.5) that blocks the straight line. The controls are optimised by gradient ascent on the
spec's robustness: the rollout, the kernel and the gradient are all torch, so `rho.backward()`
gives d rho / d u through the dynamics.

    python examples/trajopt_double_integrator.py [--steps 300] [--horizon 60]

Prints the robustness before and after (> 0: the final trajectory satisfies the spec) and which
part of the spec is the tightest.
"""

from __future__ import annotations

import argparse
import sys

import torch

import stlc

SPEC = """\
signal px: float
signal py: float
signal vx: float
signal vy: float

let at_goal = abs(px - 1) < 0.1 and abs(py - 1) < 0.1
let clear = abs(px - 0.5) > 0.2 or abs(py - 0.5) > 0.2

spec reach_avoid = eventually[0, 49] (always[0, 10] at_goal) and always clear
spec avoid = always clear
"""

DT = 0.1


def rollout(u: torch.Tensor) -> torch.Tensor:
    """Controls `(T, 2)` -> the trace `(T + 1, 4)` of (px, py, vx, vy), from rest at (0, 0)."""
    v = torch.cat([torch.zeros(1, 2), torch.cumsum(u * DT, dim=0)])
    p = torch.cat([torch.zeros(1, 2), torch.cumsum(v[:-1] * DT + 0.5 * u * DT**2, dim=0)])
    return torch.cat([p, v], dim=1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=300, help="gradient steps")
    parser.add_argument("--horizon", type=int, default=60, help="control steps T")
    parser.add_argument("--lr", type=float, default=0.05)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    program = stlc.check(stlc.parse(SPEC))
    spec = program.spec("reach_avoid")
    hard = stlc.compile(spec, backend="torch")
    # a soft min/max spreads the gradient over near-tight steps instead of one; the hard
    # kernel judges the result
    soft = stlc.compile(spec, backend="torch", smooth=0.02)
    avoid = stlc.compile(program.spec("avoid"), backend="torch")

    torch.manual_seed(args.seed)
    w = (0.1 * torch.randn(args.horizon, 2)).requires_grad_()
    opt = torch.optim.Adam([w], lr=args.lr)

    def controls() -> torch.Tensor:
        return torch.tanh(w)  # |u| <= 1 by construction

    with torch.no_grad():
        rho0 = float(hard(rollout(controls())))
    print(f"robustness before: {rho0:+.4f}")
    for _ in range(args.steps):
        opt.zero_grad()
        (-soft(rollout(controls()))).backward()
        opt.step()
    with torch.no_grad():
        trace = rollout(controls())
        rho, clearance = float(hard(trace)), float(avoid(trace))
    print(f"robustness after {args.steps} steps: {rho:+.4f} "
          f"(obstacle clearance {clearance:+.4f}; final position "
          f"({float(trace[-1, 0]):.3f}, {float(trace[-1, 1]):.3f}))")
    print("satisfied" if rho > 0 else "not satisfied")
    return 0


if __name__ == "__main__":
    sys.exit(main())
