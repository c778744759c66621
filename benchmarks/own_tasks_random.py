"""The random-policy baseline of the own-task examples (docs/results.md, "Your own task").

For each task of `examples/own_tasks/` (or the files given), K episodes of uniform random
actions from the planner's box, on the evaluation seeds `mbrl evaluate` uses (1000, 1001, ...):
the env's own return and the spec's robustness of each whole episode, so that the MPC rows in
docs/results.md have something to stand beside.

    python benchmarks/own_tasks_random.py [--episodes 10] [FILE.stl[:SPEC] ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import stlc
from mbrl.envs import get_adapter
from mbrl.evaluate import split_spec

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = [f"{ROOT}/examples/own_tasks/acrobot/acrobot.stl",
           f"{ROOT}/examples/own_tasks/pendulum/pendulum.stl",
           f"{ROOT}/examples/own_tasks/reacher/reacher.stl:reach"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("files", nargs="*", default=DEFAULT)
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()
    print("| task | spec | policy | robustness ρ | ρ > 0 | env return |")
    print("|---|---|---|---|---|---|")
    for item in args.files:
        path, name = split_spec(item)
        assert path is not None
        adapter = get_adapter(path)
        spec = stlc.load(path).spec(name or None)
        kernel = stlc.compile(spec)
        rhos, returns = [], []
        for k in range(args.episodes):
            seed = 1000 + k
            rng = np.random.default_rng(seed)
            env = adapter.make_env(seed)
            obs, _ = env.reset(seed=seed)
            states, total, done = [adapter.state_from_obs(obs)], 0.0, False
            while not done:
                obs, r, terminated, truncated, _ = env.step(
                    adapter.env_action(adapter.random_action(rng)))
                states.append(adapter.state_from_obs(obs))
                total, done = total + float(r), terminated or truncated
            env.close()
            rhos.append(float(kernel(adapter.signals(np.stack(states).astype(np.float64)))))
            returns.append(total)
        print(f"| {adapter.name} | `{spec.name}` | random | {np.mean(rhos):.4g} ± "
              f"{np.std(rhos):.2g} | {sum(r > 0 for r in rhos)}/{args.episodes} | "
              f"{np.mean(returns):.1f} ± {np.std(returns):.1f} |")


if __name__ == "__main__":
    main()
