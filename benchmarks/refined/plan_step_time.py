"""Median wall time of one MPC control step (`act`) per planner setting, interleaved so the
box's load hits every setting alike, and the mean robustness (under the model) of the plan each
setting picks from the same states (6 dataset states, 3 repetitions with the planner's seeds).
It compares gradient steps with more CMA-ES generations at equal time (docs/results.md).

usage: python benchmarks/refined/plan_step_time.py TASK MODEL 'NAME:FIELD=V,FIELD=V' ...
       (FIELDs are mbrl.config.PlanConfig's; the dataset is MODEL's folder's dataset.npz)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mbrl.config import PlanConfig
from mbrl.envs import get_adapter
from mbrl.evaluate import make_planner
from mbrl.model import load_checkpoint


def setting(arg: str) -> tuple[str, PlanConfig]:
    name, _, rest = arg.partition(":")
    kw: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition("=")
        kind = type(getattr(PlanConfig(), key))
        kw[key] = (value == "True") if kind is bool else kind(value)
    return name, PlanConfig(**kw)


def main(argv: list[str]) -> int:
    if len(argv) < 3:
        print(__doc__.strip().splitlines()[-2], file=sys.stderr)
        return 2
    torch.set_num_threads(1)
    task, checkpoint = argv[0], argv[1]
    adapter = get_adapter(task)
    model, _ = load_checkpoint(checkpoint)
    data = np.load(Path(checkpoint).with_name("dataset.npz"))
    key = "states" if "states" in data else next(iter(data.keys()))
    states = data[key].reshape(-1, data[key].shape[-1])[:: max(1, len(data[key]) // 7)][:6]
    settings = [(name, make_planner(adapter, model, plan, 0))
                for name, plan in map(setting, argv[2:])]
    times: dict[str, list[float]] = {name: [] for name, _ in settings}
    rhos: dict[str, list[float]] = {name: [] for name, _ in settings}
    for _ in range(3):
        for name, planner in settings:
            planner.reset()
            for s in states:
                t0 = time.perf_counter()
                planner.act(s.astype(np.float64))
                times[name].append(time.perf_counter() - t0)
                assert planner.last_plan is not None
                rhos[name].append(planner.last_plan.robustness)
    base = np.median(times[settings[0][0]])
    for name, _ in settings:
        m = np.median(times[name])
        print(f"{name:32s} {1000 * m:8.1f} ms/step  x{m / base:.2f}  planned rho mean "
              f"{np.mean(rhos[name]):+.5f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
