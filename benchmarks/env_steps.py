"""Environment stepping speed of the highway-env and mujoco tasks (random actions, one process).

What goes in: nothing (or `--steps N`, `--only NAME`).
What comes out: a markdown table of steps per second: `stlc/ACC-v0` (simulated at the policy
frequency); `highway-v0` configured as a one-lane ACC-like scene with a continuous longitudinal
action at its default 15 Hz simulation / 1 Hz policy (what building ACC on top of it would
cost); the stock `parking-v0` (pandas observation) beside `stlc/Parking-v0` (the same env with the
numpy observation); and `FetchReach-v4`.

    OMP_NUM_THREADS=1 python benchmarks/env_steps.py
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable
from typing import Any

import gymnasium as gym


def _acc() -> Any:
    import mbrl.envs.acc  # noqa: F401

    return gym.make("stlc/ACC-v0")


def _highway_acc_like() -> Any:
    import highway_env  # noqa: F401

    return gym.make("highway-v0", config={
        "lanes_count": 1, "vehicles_count": 1, "duration": 40,
        "action": {"type": "ContinuousAction", "longitudinal": True, "lateral": False},
        "observation": {"type": "Kinematics", "vehicles_count": 2},
    })


def _parking_stock() -> Any:
    import highway_env  # noqa: F401

    from mbrl.registration import PARKING_MAX_EPISODE_STEPS, PARKING_PAPER_CONFIG

    return gym.make("parking-v0", config=dict(PARKING_PAPER_CONFIG),
                    max_episode_steps=PARKING_MAX_EPISODE_STEPS)


def _parking_fast() -> Any:
    from mbrl.registration import PARKING_ID

    return gym.make(PARKING_ID)


def _fetch() -> Any:
    import gymnasium_robotics  # noqa: F401

    return gym.make("FetchReach-v4")


ENVS: dict[str, Callable[[], Any]] = {
    "stlc/ACC-v0": _acc,
    "highway-v0 (1 lane, continuous, defaults)": _highway_acc_like,
    "parking-v0 (stock, paper config)": _parking_stock,
    "stlc/Parking-v0 (numpy observation)": _parking_fast,
    "FetchReach-v4": _fetch,
}


def steps_per_second(make: Callable[[], Any], steps: int, seed: int = 0) -> float:
    env = make()
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(20):  # warm-up
        env.step(env.action_space.sample())
    env.reset(seed=seed)
    started = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - started
    env.close()
    return steps / elapsed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--only", default="", help="run the envs whose name contains this")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    print("| env | steps/s |\n|---|---:|")
    for name, make in ENVS.items():
        if args.only in name:
            rate = steps_per_second(make, args.steps)
            print(f"| {name} | {rate:,.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
