"""The trained CartPole models that docs/planner.md's and docs/results.md's CartPole
measurements pass as `--model`: the 2x64 one (`runs/P1/model64.pt` and
`runs/P3/cartpole/model64.pt` on the day, git-ignored folders) and, with `--hidden 200 200`,
the task's default 2x200 one (`runs/exp/cartpole/model.pt`).

docs/results.md's recipe (CartPole): `mbrl collect cartpole` with the task's defaults (2000
uniform random trajectories, seeded), then `mbrl train cartpole --hidden W W` (100 epochs,
seeded); the 2x64 model trains in about 65 s on one core to val MSE 3.7e-6 (normalised).
Writes DIR/dataset.npz and DIR/model64.pt (DIR/model.pt for 2x200); refuses to replace them,
as `mbrl` does, unless `--overwrite`. `--quick` is a smoke run (20 trajectories, 2 epochs): a
model of the same shape, not the measured one.

usage: OMP_NUM_THREADS=1 python benchmarks/cartpole_model.py DIR [--hidden 64 64] [--quick]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from mbrl.cli import main as mbrl


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path, help="folder for dataset.npz and the checkpoint")
    parser.add_argument("--hidden", type=int, nargs="+", default=[64, 64],
                        help="hidden widths (default 64 64: model64.pt; 200 200: model.pt)")
    parser.add_argument("--quick", action="store_true",
                        help="smoke run: 20 trajectories, 2 epochs")
    parser.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    args = parser.parse_args(argv)
    label = "x".join(map(str, args.hidden))
    name = {"200x200": "model.pt", "64x64": "model64.pt"}.get(label, f"model{label}.pt")
    data, model = args.out / "dataset.npz", args.out / name
    common = ["--quiet"] + (["--overwrite"] if args.overwrite else [])
    collect = ["collect", "cartpole", "--out", str(data), *common]
    train = ["train", "cartpole", "--data", str(data), "--out", str(model), "--hidden",
             *map(str, args.hidden), *common]
    if args.quick:
        collect += ["--n-traj", "20"]
        train += ["--max-epochs", "2"]
    if data.exists() and not args.overwrite:
        collect = []  # one dataset serves both widths, as in docs/results.md
    for command in (collect, train):
        code = mbrl(command) if command else 0
        if code != 0:
            return code
    print(f"wrote {model} (data: {data})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
