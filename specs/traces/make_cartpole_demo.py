"""Writes `cartpole_demo.csv`: 100 steps (2 s) of gymnasium's CartPole-v1 under a hand-tuned
linear state-feedback controller, reset with seed 0. The README demo evaluates
`specs/cartpole.stl` on it with `stlc eval`.

    .venv/bin/python specs/traces/make_cartpole_demo.py
"""

from pathlib import Path

import gymnasium as gym
import numpy as np

STEPS = 100
GAINS = np.array([2.0, 1.0, 10.0, 1.0])  # push right when GAINS @ (x, x_dot, theta, theta_dot) > 0


def main() -> None:
    env = gym.make("CartPole-v1")
    obs, _ = env.reset(seed=0)
    rows = [obs]
    for _ in range(STEPS - 1):
        obs, _, terminated, truncated, _ = env.step(int(GAINS @ obs > 0))
        rows.append(obs)
        if terminated or truncated:
            break
    out = Path(__file__).with_name("cartpole_demo.csv")
    with out.open("w", encoding="utf-8") as f:
        f.write("# CartPole-v1 (gymnasium), seed 0, linear state feedback; made by "
                "make_cartpole_demo.py\n")
        f.write("x,x_dot,theta,theta_dot\n")
        for row in rows:
            f.write(",".join(f"{float(v):.6f}" for v in row) + "\n")
    print(f"wrote {out} ({len(rows)} steps)")


if __name__ == "__main__":
    main()
