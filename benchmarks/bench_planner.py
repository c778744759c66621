"""Cost of one MPC control step: the model rollout alone against each planner on the same model.

What goes in: command-line settings (horizon x iterations x samples configurations, number of
timed steps, torch threads) and optionally a trained CartPole checkpoint (`--model`).
What comes out: a markdown table per configuration on stdout (and `--json PATH`): the median
milliseconds per control step of

- `rollout`: the model calls alone (iterations x H batched calls on `samples` rows), the floor;
- `rollout + spec`: plus one compiled torch kernel call per generation (no optimiser);
- `planner[<backend>]`: `mbrl.planner.MPCPlanner` with pycma (`cma`; also pycma's own
  `BoundTransform` bounds handling, `cma+BoundTransform`, to show what our settings save),
  the vectorised `cma-vec`, and `cem`;
- `pytorch-mppi`: `pytorch_mppi.MPPI` with the same samples, horizon and generations (one
  `command` per generation, the spec scored as its terminal cost over the whole trace);

and each one's own work (the same method timed with a free model: optimiser, spec, glue), its
share of the step, and the step's ratio to pytorch-mppi. A second
table times one control step's optimiser work alone (no model) for each way of driving pycma,
which is where the settings in `mbrl.optim.PyCMA` come from.

The model is the paper's 2x200 MLP (`mbrl.model.DynamicsModel`, CartPole-sized: state 4,
action 1, fed the sign-mapped action the env applies), random weights unless `--model` is
given; the objective is `specs/cartpole.stl` compiled for torch. Each control step plans from a
fresh state drawn near the upright equilibrium; the methods take turns on each state, so the
load of a shared machine falls evenly on all of them.

Threads: numpy's BLAS (OpenBLAS) is pinned to one thread by setting `OPENBLAS_NUM_THREADS=1`
before numpy is imported (pycma's small linear algebra gains nothing from threads and would
compete with torch); torch gets `--threads` (default 2, the box's cores).

Run: ``.venv/bin/python benchmarks/bench_planner.py`` (about a minute); ``--quick`` for a smoke
run.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy loads its BLAS

import argparse
import json
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
Step = Callable[[np.ndarray], Any]


def build_task(model_path: str | None) -> tuple[Callable[..., torch.Tensor],
                                                Callable[[torch.Tensor], torch.Tensor], str]:
    """(dynamics, objective, model description) on the real CartPole adapter and spec."""
    import stlc
    from mbrl.envs import get_adapter
    from mbrl.model import DynamicsModel, load_checkpoint

    adapter = get_adapter("cartpole")
    if model_path:
        model, _ = load_checkpoint(model_path)
        described = f"trained checkpoint `{model_path}`"
    else:
        torch.manual_seed(0)
        model = DynamicsModel(4, 1, hidden=(200, 200))
        described = "2x200 ReLU MLP, random weights (seed 0)"
    model.eval()
    kernel = stlc.compile(stlc.load(ROOT / "specs" / "cartpole.stl").spec("balance"),
                          backend="torch")

    def dynamics(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = model.predict(states, adapter.model_action(actions))
        return out

    def objective(trace: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = kernel(adapter.signals(trace))
        return out

    return dynamics, objective, described


def free_dynamics(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """A model that costs (almost) nothing: the same shapes, one elementwise op."""
    return states + 0.01 * actions


def rollout_only(dynamics: Callable[..., torch.Tensor], objective: Callable | None, H: int,
                 iterations: int, samples: int) -> Step:
    generator = torch.Generator().manual_seed(0)
    actions = torch.rand(iterations, samples, H, 1, generator=generator) * 2 - 1

    @torch.inference_mode()
    def step(state: np.ndarray) -> None:
        s0 = torch.as_tensor(state, dtype=torch.float32)
        for g in range(iterations):
            s = s0.expand(samples, -1)
            trace = [s]
            for t in range(H):
                s = dynamics(s, actions[g, :, t])
                trace.append(s)
            if objective is not None:
                objective(torch.stack(trace, dim=1))

    return step


def planner_step(dynamics: Callable[..., torch.Tensor], objective: Callable, H: int,
                 iterations: int, samples: int, backend: str,
                 options: dict[str, Any] | None = None) -> Step:
    from mbrl.planner import MPCPlanner

    mpc = MPCPlanner(dynamics, objective, -1.0, 1.0, H, iterations, samples, optimizer=backend,
                     seed=0, optimizer_options=options)
    return mpc.act


def mppi_step(dynamics: Callable[..., torch.Tensor], objective: Callable, H: int,
              iterations: int, samples: int) -> Step:
    from pytorch_mppi import MPPI

    current: list[torch.Tensor] = []

    def running_cost(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return torch.zeros(states.shape[0])

    def terminal_cost(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        predicted = states[0]  # (K, H, S); prepend the current state, as our planner does
        trace = torch.cat([current[0].expand(predicted.shape[0], 1, -1), predicted], dim=1)
        return -objective(trace)

    mppi = MPPI(dynamics, running_cost, 4, torch.tensor([[0.25]]), num_samples=samples,
                horizon=H, terminal_state_cost=terminal_cost, u_min=torch.tensor([-1.0]),
                u_max=torch.tensor([1.0]))

    @torch.inference_mode()
    def step(state: np.ndarray) -> torch.Tensor:
        s = torch.as_tensor(state, dtype=torch.float32)
        current[:] = [s.view(1, 1, -1)]
        action = mppi.command(s)
        for _ in range(iterations - 1):
            action = mppi.command(s, shift_nominal_trajectory=False)
        return action

    return step


def methods_on(model: Callable[..., torch.Tensor], objective: Callable, H: int,
               iterations: int, samples: int) -> dict[str, Step]:
    """Every method timed in the main table, on `model`."""
    import cma  # type: ignore[import-untyped]

    return {
        "rollout": rollout_only(model, None, H, iterations, samples),
        "rollout + spec": rollout_only(model, objective, H, iterations, samples),
        "planner[cma] (pycma)": planner_step(model, objective, H, iterations, samples, "cma"),
        "planner[cma+BoundTransform]": planner_step(
            model, objective, H, iterations, samples, "cma",
            {"BoundaryHandler": cma.BoundTransform, "bounds": [-1, 1]}),
        "planner[cma-vec]": planner_step(model, objective, H, iterations, samples, "cma-vec"),
        "planner[cem]": planner_step(model, objective, H, iterations, samples, "cem"),
        "pytorch-mppi": mppi_step(model, objective, H, iterations, samples),
    }


def optimiser_variants(H: int, iterations: int, samples: int) -> dict[str, Step]:
    """One control step's ask/tell work alone (no model), for each way of driving pycma.

    Each variant builds a fresh optimiser (as the planner does per step) and runs `iterations`
    generations on a cheap cost over the clipped candidates.
    """
    import cma  # type: ignore[import-untyped]

    from mbrl.optim import make_optimizer

    dim = H  # one action per step (CartPole)
    quiet = {"popsize": samples, "verbose": -9, "verb_log": 0, "verb_disp": 0, "seed": 1}

    def cost(x: np.ndarray) -> list[float]:
        out: list[float] = ((np.clip(x, -1, 1) - 0.3) ** 2).sum(1).tolist()
        return out

    def raw_pycma(options: dict[str, Any], clip_before_tell: bool, check_points: Any) -> Step:
        def step(_: np.ndarray) -> None:
            es = cma.CMAEvolutionStrategy(np.zeros(dim), 0.5, {**quiet, **options})
            for _ in range(iterations):
                x = es.ask()
                told = [np.clip(v, -1, 1) for v in x] if clip_before_tell else x
                es.tell(told, cost(np.asarray(x)), check_points=check_points)
        return step

    def ours(name: str, options: dict[str, Any] | None = None) -> Step:
        def step(_: np.ndarray) -> None:
            opt = make_optimizer(name, np.zeros(dim), 0.5, samples, lower=-1.0, upper=1.0,
                                 options=options)
            for _ in range(iterations):
                x = opt.ask()
                opt.tell(x, cost(x.numpy()))
        return step

    return {
        "pycma, its bounds handling (BoundTransform)": raw_pycma({"bounds": [-1, 1]}, False, None),
        "pycma, BoundaryHandler=None, tell clipped": raw_pycma(
            {"BoundaryHandler": None}, True, None),
        "  + check_points=False": raw_pycma({"BoundaryHandler": None}, True, False),
        "  + ask_geno = optimizer `cma`": ours("cma"),
        "  + CMA_diagonal=True": ours("cma", {"CMA_diagonal": True}),
        "optimizer `cma-vec`": ours("cma-vec"),
        "optimizer `cem`": ours("cem"),
    }


def time_interleaved(methods: dict[str, Step], states: np.ndarray, warmup: int
                     ) -> dict[str, list[float]]:
    """Milliseconds per control step of each method, the methods taking turns on each state.

    Taking turns spreads the load of a shared machine evenly over the methods.
    """
    out: dict[str, list[float]] = {name: [] for name in methods}
    for i, state in enumerate(states):
        for name, step in methods.items():
            t = time.perf_counter()
            step(state)
            if i >= warmup:
                out[name].append((time.perf_counter() - t) * 1e3)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--configs", default="10x5x1000,60x3x300",
                        help="comma-separated HxITERATIONSxSAMPLES (default: %(default)s)")
    parser.add_argument("--steps", type=int, default=30, help="timed control steps per method")
    parser.add_argument("--warmup", type=int, default=3, help="untimed steps first")
    parser.add_argument("--threads", type=int, default=2, help="torch intra-op threads")
    parser.add_argument("--model", help="a trained CartPole checkpoint instead of random weights")
    parser.add_argument("--json", help="also write the results here")
    parser.add_argument("--quick", action="store_true", help="tiny smoke run")
    args = parser.parse_args(argv)
    if args.quick:
        args.configs, args.steps, args.warmup = "5x2x50", 2, 1
    torch.set_num_threads(args.threads)
    dynamics, objective, described = build_task(args.model)
    rng = np.random.default_rng(0)
    states = rng.normal(0.0, 0.05, size=(args.warmup + args.steps, 4)).astype(np.float32)

    print(f"# bench_planner: {described}; torch {torch.__version__} with {args.threads} "
          f"threads, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}; "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cpus; "
          f"median of {args.steps} control steps\n")
    results: dict[str, Any] = {"model": described, "threads": args.threads, "configs": {}}
    for config in args.configs.split(","):
        H, iterations, samples = (int(v) for v in config.split("x"))
        # The same methods with the model replaced by a free one time each method's own work
        # (optimiser, spec, glue) directly, instead of as a small difference of two noisy
        # numbers on a shared machine.
        real = methods_on(dynamics, objective, H, iterations, samples)
        free = methods_on(free_dynamics, objective, H, iterations, samples)
        times = time_interleaved({**real, **{f"free:{k}": v for k, v in free.items()}},
                                 states, args.warmup)
        medians = {name: statistics.median(times[name]) for name in real}
        own = {name: statistics.median(times[f"free:{name}"]) for name in real}
        floor, mppi = medians["rollout"], medians["pytorch-mppi"]
        print(f"## H={H}, {iterations} iterations x {samples} samples\n")
        print("| method | ms / step | own work, ms (free model) | own share | / pytorch-mppi |")
        print("|---|---:|---:|---:|---:|")
        for name, ms in medians.items():
            share = "" if name == "rollout" else f"{own[name] / ms:.0%}"
            print(f"| {name} | {ms:.1f} | {own[name]:.1f} | {share} | {ms / mppi:.2f} |")
        print(f"\nrollout floor {floor:.1f} ms; own share = own work / ms per step.\n")
        variants = time_interleaved(optimiser_variants(H, iterations, samples), states,
                                    args.warmup)
        optimiser_ms = {name: statistics.median(t) for name, t in variants.items()}
        print("| optimiser alone (no model), one control step | ms (median) |")
        print("|---|---:|")
        for name, ms in optimiser_ms.items():
            print(f"| {name} | {ms:.1f} |")
        print()
        results["configs"][config] = {"step": medians, "own": own, "optimiser": optimiser_ms}
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
