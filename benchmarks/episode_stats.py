"""Per-episode diagnostics of an evaluation folder, for the tasks whose summary hides them.

What goes in: a task name and one or more `mbrl evaluate --out` folders (results.json +
trajectories.npz).
What comes out: one markdown row per folder. FetchReach: the gripper's final distance to the goal
(success needs < 0.05 m at the last step) and its closest approach. Parking: the closest
approach to the goal box (max of |xg - x|, |yg - y| in metres; the spec needs < 2 m), the final
one, and how many episodes the env ended early. ACC: the smallest gap over the episode, the
final gap (the spec's band is 15..50 m), and for each crash its initial gap and fastest closing
speed.

    python benchmarks/episode_stats.py fetchreach runs/extra/fetch-paper/eval
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from mbrl.envs import get_adapter


def episodes(folder: Path) -> list[np.ndarray]:
    """The executed states `(T + 1, S)` of every episode in an evaluation folder."""
    report = json.loads((folder / "results.json").read_text())
    with np.load(folder / "trajectories.npz") as tr:
        return [tr[f"ep{k}_states"] for k in range(report["summary"]["episodes"])]


def row(task: str, folder: Path) -> str:
    adapter = get_adapter(task)
    states = episodes(folder)

    def sig(s: np.ndarray, name: str) -> np.ndarray:
        return np.asarray(adapter.signal(s, name), dtype=np.float64)

    if task == "fetchreach":
        dist = [np.sqrt(sum((sig(s, g) - sig(s, a)) ** 2 for a, g in
                            (("x", "xg"), ("y", "yg"), ("z", "zg")))) for s in states]
        final = np.array([d[-1] for d in dist])
        closest = np.array([d.min() for d in dist])
        return (f"| {folder} | {final.mean():.4f} | {final.max():.4f} | "
                f"{closest.mean():.4f} |")
    if task == "parking":
        box = [100 * np.maximum(np.abs(sig(s, "xg") - sig(s, "x")),
                                np.abs(sig(s, "yg") - sig(s, "y"))) for s in states]
        closest = np.array([b.min() for b in box])
        final = np.array([b[-1] for b in box])
        limit = adapter.time_limit or 0
        early = sum(len(s) - 1 < limit for s in states)
        return (f"| {folder} | {np.median(closest):.2f} | {closest.max():.2f} | "
                f"{np.median(final):.2f} | {early}/{len(states)} |")
    if task == "acc":
        gaps = [sig(s, "d_rel") for s in states]
        smallest = np.array([g.min() for g in gaps])
        final = np.array([g[-1] for g in gaps])
        limit = adapter.time_limit or 0
        # an episode that ends before the time limit ended in a crash
        crashes = ", ".join(
            f"{g[0]:.0f} m / {sig(s, 'v_rel').min():.1f} m/s"
            for s, g in zip(states, gaps, strict=True) if len(s) - 1 < limit) or "none"
        return (f"| {folder} | {smallest.min():.1f} | {np.median(smallest):.1f} | "
                f"{np.median(final):.1f} | {final.min():.1f}..{final.max():.1f} | {crashes} |")
    raise SystemExit(f"no diagnostics for task `{task}`")


HEADERS = {
    "fetchreach": "| eval | final distance mean [m] | final distance max [m] | closest mean [m] |\n"
                  "|---|---:|---:|---:|",
    "parking": "| eval | closest to the box, median [m] | closest, worst [m] | final, median [m] "
               "| ended early |\n|---|---:|---:|---:|---:|",
    "acc": "| eval | smallest gap [m] | smallest gap, median [m] | final gap, median [m] "
           "| final gap range [m] | crashes: initial gap / fastest closing (min v_rel) |\n"
           "|---|---:|---:|---:|---:|---|",
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("task", choices=sorted(HEADERS))
    parser.add_argument("folders", nargs="+", type=Path)
    args = parser.parse_args(argv)
    print(HEADERS[args.task])
    for folder in args.folders:
        print(row(args.task, folder))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
