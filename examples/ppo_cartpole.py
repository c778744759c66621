"""Model-free RL on a compiled spec: stable-baselines3's PPO on CartPole-v1, rewarded by STL.

The env's own reward is replaced by the change of the spec's robustness of the episode so far
(`RobustnessWrapper(reward="delta")`), so an episode's return is rho(episode) - rho(start): PPO
maximises the spec's robustness, not a hand-written reward. The spec reads the shipped
`cartpole` schema (signals x, x_dot, theta, theta_dot = CartPole's observation, in order).

    pip install 'stlc[mbrl,examples]'
    python examples/ppo_cartpole.py [--timesteps 30000] [--episodes 10]

Prints, for a random policy and then the trained one, the mean robustness of the whole episode,
how many episodes satisfy the spec (rho > 0) and the mean episode length.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import gymnasium as gym
import numpy as np

import stlc
from mbrl.wrappers import RobustnessWrapper

SPEC = """\
schema cartpole
spec keep_up = always (abs(theta) < 6 deg and abs(x) < 1)
"""


def make_env(kernel: stlc.Kernel) -> RobustnessWrapper[Any, Any]:
    return RobustnessWrapper(gym.make("CartPole-v1"), kernel, signals=lambda obs: obs,
                             reward="delta")


def score(env: RobustnessWrapper[Any, Any], act: Any, episodes: int, seed: int) -> str:
    rhos, lengths = [], []
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        steps, done = 0, False
        while not done:
            obs, _, terminated, truncated, info = env.step(act(obs))
            steps, done = steps + 1, terminated or truncated
        rhos.append(info["robustness"])
        lengths.append(steps)
    return (f"mean robustness {np.mean(rhos):+.4f}, rho > 0 in {sum(r > 0 for r in rhos)}"
            f"/{episodes}, mean length {np.mean(lengths):.0f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--timesteps", type=int, default=30_000, help="PPO training steps")
    parser.add_argument("--episodes", type=int, default=10, help="evaluation episodes")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        from stable_baselines3 import PPO
    except ImportError:
        print("this example needs stable-baselines3: pip install 'stlc[examples]'",
              file=sys.stderr)
        return 2

    kernel = stlc.compile(stlc.check(stlc.parse(SPEC)).spec("keep_up"))
    env = make_env(kernel)
    rng = np.random.default_rng(args.seed)
    print("random policy:", score(env, lambda obs: int(rng.integers(2)), args.episodes, 1000))
    model = PPO("MlpPolicy", env, seed=args.seed, verbose=0, n_steps=min(2048, args.timesteps),
                batch_size=64)
    model.learn(total_timesteps=args.timesteps)
    print(f"PPO, {args.timesteps} steps:",
          score(env, lambda obs: int(model.predict(obs, deterministic=True)[0]), args.episodes,
                1000))
    return 0


if __name__ == "__main__":
    sys.exit(main())
