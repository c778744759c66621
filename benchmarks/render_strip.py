"""A strip of rendered frames from one evaluated episode, replayed on the real env.

What goes in: a task, an `mbrl evaluate --out` folder, an episode index and the number of frames.
What comes out: a PNG with `frames` snapshots of that episode (first to last step). The env is
reset with the episode's seed and fed its recorded actions; the envs are deterministic given the
seed, so the replay is the evaluated episode (checked: the replayed states must match the
recorded ones).

    MUJOCO_GL=egl python benchmarks/render_strip.py fetchreach runs/extra/fetch-cheap out.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from mbrl.envs import get_adapter


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("task")
    parser.add_argument("folder", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--episode", type=int, default=0)
    parser.add_argument("--frames", type=int, default=4)
    args = parser.parse_args(argv)

    import gymnasium as gym
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    adapter = get_adapter(args.task)
    report = json.loads((args.folder / "results.json").read_text())
    seed = report["episodes"][args.episode]["seed"]
    with np.load(args.folder / "trajectories.npz") as tr:
        states = tr[f"ep{args.episode}_states"]
        actions = tr[f"ep{args.episode}_actions"]
    env = adapter._make_env()  # the same construction as make_env, with a render mode
    env.close()
    env = gym.make(env.spec, render_mode="rgb_array")
    obs, _ = env.reset(seed=seed)
    wanted = set(np.linspace(0, len(actions), args.frames).round().astype(int).tolist())
    frames = []
    for t in range(len(actions) + 1):
        np.testing.assert_allclose(adapter.state_from_obs(obs), states[t], rtol=1e-4, atol=1e-4)
        if t in wanted:
            frames.append((t, env.render()))
        if t < len(actions):
            obs, *_ = env.step(adapter.env_action(actions[t]))
    env.close()
    dt = adapter.dt
    fig, axes = plt.subplots(1, len(frames), figsize=(3.2 * len(frames), 2.6), dpi=110)
    for ax, (t, frame) in zip(np.atleast_1d(axes), frames, strict=True):
        ax.imshow(frame)
        ax.set_title(f"t = {t * dt:.1f} s" if dt else f"step {t}", fontsize=9)
        ax.axis("off")
    fig.suptitle(f"{args.task}: episode seed {seed}", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
