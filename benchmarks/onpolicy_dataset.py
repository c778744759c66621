"""A dataset of random transitions extended by the transitions of closed-loop episodes.

The paper's loop learns from random data only; this is the "model trained on on-policy data
from a first round" lever of issue 15 (docs/results.md, CartPole): the executed trajectories of
`mbrl evaluate` folders (their `trajectories.npz`, states `(T + 1, S)` and the planner's actions
`(T, A)`, in the same units as `mbrl collect`'s) are appended to a collected dataset, each
episode `repeat` times (the first round has far fewer transitions than the random data), as new
episodes, so `mbrl train`'s episode-wise split keeps working. Evaluate the retrained model on
other seeds than the first round's, or the model has seen the test episodes.

usage: python benchmarks/onpolicy_dataset.py BASE.npz OUT.npz EVAL_DIR... [--repeat K]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mbrl.data import Dataset, DatasetError, load_dataset, save_dataset
from stlc.files import OutputError


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("base", type=Path, help="a dataset of `mbrl collect`")
    parser.add_argument("out", type=Path, help="the extended dataset (refused if it exists)")
    parser.add_argument("runs", type=Path, nargs="+", help="`mbrl evaluate` output folders")
    parser.add_argument("--repeat", type=int, default=1,
                        help="copies of each closed-loop episode (default 1)")
    args = parser.parse_args(argv)
    try:
        return extend(args.base, args.out, args.runs, args.repeat)
    except (DatasetError, OutputError, OSError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


def extend(base_path: Path, out: Path, runs: Sequence[Path], repeat: int) -> int:
    base = load_dataset(base_path)
    parts = [(base.states, base.actions, base.next_states, base.episode)]
    episode = base.n_episodes
    added = 0
    for folder in runs:
        with np.load(folder / "trajectories.npz") as archive:
            names = sorted(k for k in archive.files if k.endswith("_states"))
            for name in names:
                states = archive[name].astype(base.states.dtype)
                actions = archive[name.replace("_states", "_actions")].astype(base.actions.dtype)
                for _ in range(repeat):
                    ids = np.full(len(actions), episode, dtype=base.episode.dtype)
                    parts.append((states[:-1], actions, states[1:], ids))
                    episode += 1
                    added += len(actions)
    merged = Dataset(*(np.concatenate(column) for column in zip(*parts, strict=True)),
                     metadata={**base.metadata, "on_policy_transitions": added,
                               "on_policy_runs": [str(f) for f in runs],
                               "on_policy_repeat": repeat,
                               "transitions": len(base) + added})
    save_dataset(merged, out)
    print(f"{out}: {len(base)} random + {added} closed-loop transitions "
          f"({episode - base.n_episodes} episodes added)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
