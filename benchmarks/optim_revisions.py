"""The `cma-vec` optimiser alone (no model), the checkout's `mbrl/optim.py` against the same
file at other git revisions, loaded side by side in one process and timed in turns.

One control step is what the planner does per step: a fresh optimiser at x0 = 0, sigma 0.5,
the [-1, 1] box, `iterations` generations of `samples` candidates on a cheap cost of the
clipped candidates (bench_planner.py's `optimiser alone` cost). Every (revision, sampler) takes
its turn on each step, so a shared box's load spreads evenly over them; the table is the median
ms per step. Used for docs/planner.md's `cma-vec` levers (the levers' intermediate edits were
never committed: only committed revisions can be compared).

usage: OMP_NUM_THREADS=1 python benchmarks/optim_revisions.py 7d88a08 060f800 [--config 60x5x3000]
           [--samplers numpy,torch32] [--steps 20] [--clock cpu] [--quick]
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_name, "1")  # before numpy and torch load, as the planner runs

import argparse  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import types  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter, "cpu": time.process_time}


def optim_at(rev: str | None) -> types.ModuleType:
    """`mbrl/optim.py` of the checkout (`rev` None) or of git revision `rev`, as a module of
    its own (the file imports nothing of mbrl, so any revision's loads beside the others)."""
    if rev is None:
        source = (ROOT / "mbrl" / "optim.py").read_text()
    else:
        source = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:mbrl/optim.py"],
                                check=True, capture_output=True, text=True).stdout
    module = types.ModuleType(f"optim_{rev or 'checkout'}")
    sys.modules[module.__name__] = module  # dataclasses look their module up by name
    exec(compile(source, f"{rev or 'checkout'}:mbrl/optim.py", "exec"), module.__dict__)
    return module


def control_step(optim: types.ModuleType, sampler: str, H: int, iterations: int,
                 samples: int) -> Callable[[int], None]:
    def cost(x: Any) -> list[float]:
        out: list[float] = ((np.clip(np.asarray(x), -1, 1) - 0.3) ** 2).sum(1).tolist()
        return out

    def step(seed: int) -> None:
        opt = optim.make_optimizer("cma-vec", np.zeros(H), 0.5, samples, lower=-1.0,
                                   upper=1.0, seed=seed, options={"sampler": sampler})
        for _ in range(iterations):
            x = opt.ask()
            opt.tell(x, cost(x))
    return step


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("revs", nargs="*", help="git revisions to compare with the checkout")
    parser.add_argument("--config", default="60x5x3000", help="HxITERATIONSxSAMPLES")
    parser.add_argument("--samplers", default="numpy,torch32")
    parser.add_argument("--steps", type=int, default=20, help="timed control steps")
    parser.add_argument("--warmup", type=int, default=3, help="untimed steps first")
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="cpu")
    parser.add_argument("--quick", action="store_true", help="smoke run: 10x2x50, 2 steps")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    if args.quick:
        args.config, args.steps, args.warmup = "10x2x50", 2, 1
    H, iterations, samples = (int(v) for v in args.config.split("x"))
    steps = {}
    for rev in [*args.revs, None]:
        optim = optim_at(rev)
        for sampler in args.samplers.split(","):
            name = f"{rev or 'checkout'}, sampler={sampler}"
            steps[name] = control_step(optim, sampler, H, iterations, samples)
    now = CLOCKS[args.clock]
    times: dict[str, list[float]] = {name: [] for name in steps}
    for i in range(args.warmup + args.steps):
        for name, step in steps.items():
            t = now()
            step(i)
            if i >= args.warmup:
                times[name].append((now() - t) * 1e3)
    print(f"cma-vec alone at {args.config}, {args.clock} clock, median of {args.steps} steps "
          f"(load {os.getloadavg()[0]:.1f})")
    print("| revision, sampler | ms / control step |\n|---|---:|")
    for name, ms in times.items():
        print(f"| {name} | {statistics.median(ms):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
