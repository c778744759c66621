"""`make demo`: CartPole from STL, end to end on a CPU in a few minutes.

What goes in: nothing (optionally `--run-dir`, `--episodes`).
What comes out: a fresh run directory `runs/demo-<UTC time>/` holding the random-controller
dataset, the trained model with its loss curve (`model_losses.png`), and the evaluation
(`eval/results.json`, `eval/results.md`, `eval/episodes.png`: the signals and the robustness of
each episode so far); a line is printed as each episode ends (its seed, robustness, steps and
time: an episode takes about a minute of CPU), then the result row, beside the paper's.

It is `mbrl run cartpole` with smaller budgets than the paper's Table I (see `DEMO_FLAGS` and
docs/results.md for why the horizon is 60 steps, not the paper's 10).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

# Smaller than the paper (2000 trajectories, a 2 x 200 model, H = 10): a few hundred random
# trajectories and a 2 x 64 model suffice, and H = 10 fails while H = 60 with 5 x 1000 samples
# keeps robustness > 0 (docs/results.md); the small model is what makes that search cheap.
DEMO_FLAGS = ("--n-traj", "300", "--hidden", "64", "64", "--horizon", "60",
              "--iterations", "5", "--samples", "1000")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m mbrl.demo", description=__doc__.split("\n")[0])
    parser.add_argument("--run-dir", type=Path, help="output folder [runs/demo-<UTC time>]")
    parser.add_argument("--episodes", type=int, default=3, help="evaluation episodes")
    args = parser.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from mbrl.extras import MissingExtraError, require

    try:
        torch = require("torch", extra="mbrl", by="`make demo`")
    except MissingExtraError as exc:
        print(f"mbrl demo: error: {exc}", file=sys.stderr)
        return 2
    torch.set_num_threads(1)  # tiny batches: threads cost more than they give
    from mbrl.cli import main as mbrl_main

    run_dir = args.run_dir or Path("runs") / time.strftime("demo-%Y%m%d-%H%M%S", time.gmtime())
    print(f"mbrl demo: CartPole-v0, spec `always (abs(x) < 0.1 and abs(theta) < 12 deg)`, "
          f"{args.episodes} episodes -> {run_dir}/", flush=True)
    started = time.perf_counter()
    code = mbrl_main(["run", "cartpole", "--run-dir", str(run_dir), *DEMO_FLAGS,
                      "--episodes", str(args.episodes)])
    if code == 0:
        print(f"plots: {run_dir / 'model_losses.png'}, {run_dir / 'eval' / 'episodes.png'}")
        print(f"done in {time.perf_counter() - started:.0f} s")
    return code


if __name__ == "__main__":
    sys.exit(main())
