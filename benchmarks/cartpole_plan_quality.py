"""How good are the planner's plans on CartPole, under the model and on the real env? (issue 15)

A cheap screen of the planner's quality options before whole episodes: for each named setting,
a closed loop of `--steps` control steps from the evaluation seed's reset state on the real env
(`mbrl.evaluate.make_planner`, the trained model), printing the robustness of each step's best
plan *under the model* (mean and min over the steps: what the search achieves) and the executed
states' margin `0.1 - max |x|` so far (what the env gives; an upper bound on the episode's ρ).
With `--steps 1` the best robustness of every generation of the first step is printed too.

    python benchmarks/cartpole_plan_quality.py --model runs/P1/model64.pt --seed 1001 \
        --steps 40 base elitism=true "local:elitism=true,refine_std=0.3,refine_generations=4"

A setting is `NAME` (`base` = the defaults below) or `NAME:key=value,...` over `PlanConfig`
fields; every setting starts from H = 60, 5 x 3000, cma-vec on a 2x64 model (today's best).
One more key, `flips=K`, is not a planner option: it makes the local generations
(`refine_std` > 0, `refine_generations`) a discrete search, the best plan with 1..K of its
coordinates negated (k uniform, the coordinates distinct and random; a coordinate at exactly 0
becomes 1), which for CartPole's sign action is k flipped pushes. Issue 15 screened it, with
`--episode`, against Gaussian local steps; it did not earn a place in the planner.

`--episode` runs each setting for one whole episode instead (`mbrl.evaluate.run_episode`,
the same planner seed as `mbrl evaluate --eval-seed SEED --plan-seed SEED-1000`, so a row
equals that command's episode) and prints its executed robustness, wall and CPU seconds:

    python benchmarks/cartpole_plan_quality.py --model runs/P1/model64.pt --seed 1023 \
        --episode "flip3:elitism=true,refine_std=0.3,refine_generations=4,flips=3"
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import fields, replace
from typing import Any

import numpy as np


def parse_setting(text: str) -> tuple[str, dict[str, Any]]:
    from mbrl.config import PlanConfig

    name, _, body = text.partition(":")
    if not body and "=" in name:
        name, body = name.split("=")[0], name
    kinds: dict[str, Any] = {f.name: f.type for f in fields(PlanConfig)}
    kinds["flips"] = int  # not a PlanConfig field: `with_flips`
    changes: dict[str, Any] = {}
    for item in filter(None, body.split(",")):
        key, _, value = item.partition("=")
        kind = kinds[key]
        changes[key] = value.lower() == "true" if kind in (bool, "bool") else \
            (int(value) if kind in (int, "int") else float(value) if kind in (float, "float")
             else value)
    return name, changes


def with_flips(planner: Any, flips: int) -> Any:
    """`planner` (an `MPCPlanner`) whose local generations negate 1..`flips` random coordinates
    of the best plan instead of adding Gaussian steps (the module docstring's `flips=K`)."""
    import types

    def around(self: Any, centre: np.ndarray, n: int, generation: int) -> np.ndarray:
        rng = np.random.default_rng(
            np.random.SeedSequence([self.seed, self._step, 2, generation]))
        samples = np.repeat(centre[None], n, axis=0)
        k = rng.integers(1, flips + 1, size=n)
        # k[i] distinct random coordinates of sample i: the k[i] smallest of d random keys
        ranks = np.argsort(np.argsort(rng.random((n, centre.size)), axis=1), axis=1)
        flip = ranks < k[:, None]
        flip[0] = False  # the best plan itself first, as refine_std's local generations
        samples[flip] = np.where(samples[flip] == 0, 1.0, -samples[flip])
        return samples

    planner._around = types.MethodType(around, planner)
    return planner


def main(argv: list[str] | None = None) -> int:
    import torch

    from mbrl.config import PlanConfig
    from mbrl.envs import get_adapter
    from mbrl.evaluate import compile_kernel, make_planner, run_episode
    from mbrl.model import load_checkpoint

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("settings", nargs="+", help="NAME or NAME:key=value,... (PlanConfig)")
    p.add_argument("--model", required=True, help="a trained CartPole checkpoint")
    p.add_argument("--seed", type=int, default=1001, help="the evaluation seed [1001]")
    p.add_argument("--steps", type=int, default=40, help="control steps [40]")
    p.add_argument("--episode", action="store_true",
                   help="one whole episode per setting: its executed robustness and times")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    adapter = get_adapter("cartpole")
    model, _ = load_checkpoint(args.model)
    base = PlanConfig(horizon=60, iterations=5, samples=3000, optimizer="cma-vec")
    kernel = compile_kernel(adapter)
    print(f"seed {args.seed}, {args.steps} steps; planned = the best plan's robustness under "
          "the model; executed = 0.1 - max |x| of the states so far")
    for text in args.settings:
        name, changes = parse_setting(text)
        flips = changes.pop("flips", 0)
        shown = dict(changes, flips=flips) if flips else changes
        planner = make_planner(adapter, model, replace(base, **changes), args.seed - 1000)
        if flips:
            planner = with_flips(planner, flips)
        if args.episode:
            result = run_episode(adapter, planner, kernel, args.seed)
            print(f"{name:12s} episode rho {result.robustness:+.4f} steps {result.steps} | "
                  f"{result.seconds:.0f} s wall, {result.cpu_seconds:.0f} s CPU  "
                  f"{shown}", flush=True)
            continue
        env = adapter.make_env(args.seed)
        obs, _ = env.reset(seed=args.seed)
        planner.reset()
        xs, planned = [float(obs[0])], []
        started = time.process_time()
        for _ in range(args.steps):
            action = planner.act(adapter.state_from_obs(obs))
            info = planner.last_plan  # type: ignore[attr-defined]
            planned.append(info.robustness)
            obs, *_ = env.step(adapter.env_action(np.asarray(action, dtype=np.float32)))
            xs.append(float(obs[0]))
        env.close()
        generations = "" if args.steps > 1 else \
            " generations " + " ".join(f"{g:.4f}" for g in info.best_per_generation)
        print(f"{name:12s} planned mean {np.mean(planned):.4f} min {np.min(planned):.4f} | "
              f"executed {0.1 - np.max(np.abs(xs)):.4f} | "
              f"{time.process_time() - started:.0f} s CPU{generations}  {shown}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
