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

from mbrl.data import DatasetError, add_episodes, load_dataset, save_dataset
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
    merged = base
    for folder in runs:  # what `mbrl run --rounds` does for each round (mbrl.data.add_episodes)
        merged = add_episodes(merged, folder / "trajectories.npz", repeat)
    added = len(merged) - len(base)
    merged.metadata.update({"on_policy_transitions": added,
                            "on_policy_runs": [str(f) for f in runs],
                            "on_policy_repeat": repeat})
    save_dataset(merged, out)
    print(f"{out}: {len(base)} random + {added} closed-loop transitions "
          f"({merged.n_episodes - base.n_episodes} episodes added)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
