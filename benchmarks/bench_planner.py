"""Cost of one MPC control step against its FLOP floor: the model rollout, its levers, the planners.

What goes in: command-line settings (horizon x iterations x samples configurations, each with
its model's hidden widths; number of timed steps; torch threads) and optionally a trained
CartPole checkpoint (`--model`).
What comes out: markdown tables per configuration on stdout (and `--json PATH`):

- the **FLOP floor**: the model's matrix work per control step (2 x samples x H x iterations x
  the sum of in x out over its layers) over the sgemm rate measured in the same run, on the
  rollout's own shapes: a single-threaded `torch.mm` (samples x h) @ (h x h) of the model's
  widest hidden-to-hidden layer, timed as one control step's worth of calls, interleaved with
  the methods below so that the machine's load falls on it too;
- the **levers** (the rollout alone, cumulative from the top): the network as trained (normalise,
  `nn.Sequential`, unnormalise) under `no_grad`, + `torch.inference_mode`, + the normalisers folded
  into the first and last layers, + fused elementwise work (`addmm` then the activation in place,
  the last layer as `W h^T`: `predict` before 0669d64), + the trace preallocated and the actions
  time-major (`MPCPlanner._rollout`), + the action map once a generation
  (`MPCPlanner(action_map=...)`, as `mbrl.evaluate.make_planner` builds it), + `predict`'s
  staleness key read from the modules' tables, + every intermediate in per-thread scratch arrays
  (`mbrl.model.FoldedNetwork`: the eager `predict`), + the first layer + ReLU and the ReLU + last
  layer + state add as `mbrl.fused`'s numba loops (the fused `predict`, `MBRL_PREDICT=fused`);
  then, against the staleness-key row, the
  first layer as one `addmm` on an (N, S + A) block (not shipped: it rounds differently); with
  `--compile`, `predict` through `torch.compile` (its compile time printed);
- the **methods**, each one's median milliseconds per control step: `rollout` (the model calls
  alone, as the planner makes them; also with the fused predict), `rollout + spec` (plus one
  compiled torch kernel call per generation), `planner[<backend>]` (`mbrl.planner.MPCPlanner`
  with pycma `cma`, also with pycma's own `BoundTransform`, `cma-vec` with the defaults, with
  run C's (eager predict, numpy sampler), with each sampler, with torch32 and the fused
  predict, `cem`) and `pytorch-mppi` (`pytorch_mppi.MPPI`, same
  samples, horizon and generations, the spec as its terminal cost); each one's own work (the same
  method timed with a free model: optimiser, spec, glue), its share of the step, the spec's
  part of it (the free rollout with the spec less without) and the share without the spec, its
  ratio to the floor and to pytorch-mppi; the planners run as `mbrl.evaluate.make_planner`
  builds them (`model.predict` on mapped actions, `action_map=` the adapter's);
- one control step's optimiser work alone (no model) for each way of driving pycma, which is
  where the settings in `mbrl.optim.PyCMA` come from.

The model is `mbrl.model.DynamicsModel` (CartPole-sized: state 4, action 1, fed the sign-mapped
action the env applies) with the configuration's hidden widths, random weights and non-trivial
normalisers, unless `--model` is given; the objective is `specs/cartpole.stl` compiled for
torch. Each control step plans from a fresh state drawn near the upright equilibrium; the
methods take turns on each state, so the load of a shared machine falls evenly on all of them.
`os.getloadavg()` is printed before and after each configuration.

Threads: numpy's BLAS (OpenBLAS) is pinned to one thread by setting `OPENBLAS_NUM_THREADS=1`
before numpy is imported (pycma's small linear algebra gains nothing from threads and would
compete with torch); torch gets `--threads` (default 1: the floor is a single-thread floor).

Run: ``.venv/bin/python benchmarks/bench_planner.py`` (a few minutes); ``--quick`` for a smoke
run; ``--skip-methods`` for the floor and the levers only.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy loads its BLAS

import argparse
import json
import math
import platform
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mbrl.floor import CLOCKS, model_flops, sgemm_shape, sgemm_step

ROOT = Path(__file__).resolve().parents[1]
Step = Callable[[np.ndarray], Any]


@dataclass(frozen=True)
class Task:
    model: Any
    """the `mbrl.model.DynamicsModel`"""
    dynamics: Callable[..., torch.Tensor]
    """what `mbrl.evaluate.make_planner` hands the planner: `predict` on the applied action"""
    action_map: Callable[[torch.Tensor], torch.Tensor]
    objective: Callable[[torch.Tensor], torch.Tensor]
    described: str


def build_task(model_path: str | None, hidden: tuple[int, ...]) -> Task:
    """The model, the planner's dynamics and objective on the real CartPole adapter and spec."""
    import stlc
    from mbrl.envs import get_adapter
    from mbrl.model import DynamicsModel, load_checkpoint

    adapter = get_adapter("cartpole")
    if model_path:
        model, _ = load_checkpoint(model_path)
        described = f"trained checkpoint `{model_path}` ({'x'.join(map(str, model.hidden))})"
    else:
        torch.manual_seed(0)
        model = DynamicsModel(4, 1, hidden=hidden)
        with torch.no_grad():  # normalisers that are not the identity, so folding them counts
            model.in_mean.normal_(0.0, 0.1)
            model.in_std.uniform_(0.5, 2.0)
            model.out_mean.normal_(0.0, 0.01)
            model.out_std.uniform_(0.01, 0.1)
        described = f"{'x'.join(map(str, hidden))} ReLU MLP, random weights (seed 0)"
    model.eval()
    kernel = stlc.compile(stlc.load(ROOT / "specs" / "cartpole.stl").spec("balance"),
                          backend="torch")

    def dynamics(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = model.predict(states, adapter.model_action(actions))
        return out

    def objective(trace: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = kernel(adapter.signals(trace))
        return out

    return Task(model, dynamics, adapter.model_action, objective, described)


def free_dynamics(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """A model that costs (almost) nothing: the same shapes, one elementwise op."""
    return states + 0.01 * actions


def rollout_only(dynamics: Callable[..., torch.Tensor], objective: Callable | None, H: int,
                 iterations: int, samples: int, *, inference: bool = True,
                 reuse: bool = True,
                 action_map: Callable[[torch.Tensor], torch.Tensor] | None = None) -> Step:
    """The model calls of one control step (and the spec once a generation, if given).

    `reuse`: the planner's rollout (`MPCPlanner._rollout`: the trace preallocated once, the
    actions time-major); otherwise the rollout as it was (a list of states stacked at the end,
    each step's actions a strided column). `inference`: `torch.inference_mode`, else `no_grad`.
    `action_map`: applied to a generation's actions at once, as `MPCPlanner(action_map=...)`
    does (the dynamics then takes mapped actions).
    """
    generator = torch.Generator().manual_seed(0)
    actions = torch.rand(iterations, samples, H, 1, generator=generator) * 2 - 1
    time_major = actions.transpose(1, 2).contiguous()  # (iterations, H, samples, 1)
    trace = torch.empty(samples, H + 1, 4)

    def one_step(state: np.ndarray) -> None:
        s0 = torch.as_tensor(state, dtype=torch.float32)
        for g in range(iterations):
            s = s0.expand(samples, -1)
            if reuse:
                trace[:, 0] = s
                block = time_major[g] if action_map is None else action_map(time_major[g])
                for t in range(H):
                    s = dynamics(s, block[t])
                    trace[:, t + 1] = s
                scored = trace
            else:
                states = [s]
                for t in range(H):
                    s = dynamics(s, actions[g, :, t])
                    states.append(s)
                scored = torch.stack(states, dim=1)
            if objective is not None:
                objective(scored)

    def step(state: np.ndarray) -> None:
        with torch.inference_mode() if inference else torch.no_grad():
            one_step(state)

    return step


def lever_dynamics(task: Task) -> dict[str, Callable[..., torch.Tensor]]:
    """The model step at each lever, for `lever_steps`."""
    from mbrl.model import FoldedNetwork

    model, action_map = task.model, task.action_map
    folded: FoldedNetwork = model.folded()
    linears = [m for m in model.net if isinstance(m, torch.nn.Linear)]
    first = torch.cat([folded.first_state[model.input_index], folded.first_action]).t()
    first_state, first_action = folded.first_state, folded.first_action
    first_block = torch.cat([first_state, first_action])  # (S + A, h1)
    cache: dict[str, Any] = {}

    def walked() -> FoldedNetwork:
        # predict's staleness key as it was: ids and versions over parameters() and buffers()
        key = tuple((id(t), -1 if t.is_inference() else t._version)
                    for t in [*model.parameters(), *model.buffers()])
        if cache.get("key") != key:
            cache["key"], cache["folded"] = key, model.folded()
        out: FoldedNetwork = cache["folded"]
        return out

    def unfolded(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = model.unfolded_predict(states, action_map(actions))
        return out

    def folded_unfused(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        # the folded weights, but the network's own sequence of ops: gather and concatenate
        # the input, `linear`, an activation that allocates, `linear` for the last layer
        x = torch.cat([states.index_select(1, model.input_index), action_map(actions)], dim=1)
        h = torch.relu(torch.nn.functional.linear(x, first, folded.first_bias))
        for layer in linears[1:-1]:
            h = torch.relu(torch.nn.functional.linear(h, layer.weight, layer.bias))
        return states + torch.nn.functional.linear(h, folded.last, folded.last_bias)

    def fused_before(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        # `predict` before 0669d64: the generic staleness key, the first layer as K = S and
        # K = A `addmm`s, fresh arrays for every intermediate (the same ops otherwise)
        f = walked()
        h = torch.addmm(f.first_bias, states, first_state).addmm_(actions, first_action)
        h = torch.relu_(h)
        for weight, bias in f.hidden:
            h = torch.relu_(torch.addmm(bias, h, weight.t()))
        return torch.add(states, torch.addmm(f.last_bias[:, None], f.last, h.t()).t())

    def fused_before_mapped(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return fused_before(states, action_map(actions))

    def cheap_key(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        f = model.folded()  # the staleness key read from the modules' tables
        h = torch.addmm(f.first_bias, states, first_state).addmm_(actions, first_action)
        h = torch.relu_(h)
        for weight, bias in f.hidden:
            h = torch.relu_(torch.addmm(bias, h, weight.t()))
        return torch.add(states, torch.addmm(f.last_bias[:, None], f.last, h.t()).t())

    def one_block(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        f = model.folded()  # + the first layer one `addmm` on a concatenated (N, S + A) block
        h = torch.relu_(torch.addmm(f.first_bias, torch.cat([states, actions], 1), first_block))
        for weight, bias in f.hidden:
            h = torch.relu_(torch.addmm(bias, h, weight.t()))
        return torch.add(states, torch.addmm(f.last_bias[:, None], f.last, h.t()).t())

    eager_model, fused_model = with_predict(model, False), with_predict(model, True)

    def shipped(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        # the cheap key, two first-layer products, scratch arrays: the eager `predict`
        out: torch.Tensor = eager_model.predict(states, actions)
        return out

    def numba_fused(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        # + the first layer + ReLU and ReLU + last layer + state add as `mbrl.fused`'s loops
        out: torch.Tensor = fused_model.predict(states, actions)
        return out

    return {"unfolded": unfolded, "folded": folded_unfused, "fused": fused_before_mapped,
            "fused premapped": fused_before, "cheap key": cheap_key, "one block": one_block,
            "shipped": shipped, "numba fused": numba_fused}


def with_predict(model: Any, fused: bool) -> Any:
    """A copy of `model` whose `predict` runs the eager torch ops or `mbrl.fused`'s loops
    (`DynamicsModel.fused`), whatever the default (`MBRL_PREDICT`)."""
    import copy

    from mbrl import fused as fused_kernels

    if fused and not fused_kernels.available():
        raise SystemExit("bench_planner: the fused predict needs numba: pip install numba")
    twin = copy.deepcopy(model)
    twin.fused = fused
    return twin


def lever_steps(task: Task, H: int, iterations: int, samples: int,
                compile_model: bool) -> tuple[dict[str, Step], dict[str, float]]:
    """The rollout at each lever, cumulative; and the compile seconds of `torch.compile`."""
    d = lever_dynamics(task)
    a_map = task.action_map
    steps = {
        "network as trained, no_grad, trace stacked": rollout_only(
            d["unfolded"], None, H, iterations, samples, inference=False, reuse=False),
        "+ inference_mode": rollout_only(d["unfolded"], None, H, iterations, samples,
                                         reuse=False),
        "+ normalisers folded into first/last layer": rollout_only(
            d["folded"], None, H, iterations, samples, reuse=False),
        "+ fused: addmm, activation in place, last layer W h^T (predict before 0669d64)":
            rollout_only(d["fused"], None, H, iterations, samples, reuse=False),
        "+ trace preallocated, actions time-major": rollout_only(
            d["fused"], None, H, iterations, samples),
        "+ action map once a generation (MPCPlanner action_map=; the planner before 0669d64)":
            rollout_only(d["fused premapped"], None, H, iterations, samples, action_map=a_map),
        "+ staleness key from the modules' tables, not parameters()/buffers()": rollout_only(
            d["cheap key"], None, H, iterations, samples, action_map=a_map),
        "+ intermediates in per-thread scratch arrays (out=) (= predict, eager)":
            rollout_only(d["shipped"], None, H, iterations, samples, action_map=a_map),
        "+ first layer + ReLU, ReLU + last layer + state add as numba loops (= predict, fused)":
            rollout_only(d["numba fused"], None, H, iterations, samples, action_map=a_map),
        "cheap key + first layer one addmm on an (N, S+A) block (not shipped: rounding)":
            rollout_only(d["one block"], None, H, iterations, samples, action_map=a_map),
    }
    compile_seconds: dict[str, float] = {}
    if compile_model:
        compiled = torch.compile(task.model.predict, dynamic=False)
        started = time.perf_counter()
        try:
            with torch.inference_mode():
                compiled(torch.zeros(samples, 4), torch.zeros(samples, 1))
        except Exception as exc:  # no compiler, no cache dir: say so, keep the other rows
            print(f"torch.compile failed: {type(exc).__name__}: {str(exc)[:200]}\n")
        else:
            compile_seconds["torch.compile"] = time.perf_counter() - started
            name = "planner's rollout, model step through torch.compile (not shipped)"
            steps[name] = rollout_only(compiled, None, H, iterations, samples, action_map=a_map)
    return steps, compile_seconds


def planner_step(dynamics: Callable[..., torch.Tensor], objective: Callable, H: int,
                 iterations: int, samples: int, backend: str,
                 options: dict[str, Any] | None = None,
                 action_map: Callable[[torch.Tensor], torch.Tensor] | None = None) -> Step:
    """`MPCPlanner.act` as `mbrl.evaluate.make_planner` builds it (the model on mapped actions,
    the action map once a generation)."""
    from mbrl.config import PlanConfig
    from mbrl.planner import MPCPlanner

    plan = PlanConfig(horizon=H, iterations=iterations, samples=samples, optimizer=backend,
                      options=dict(options or {}))
    mpc = MPCPlanner(dynamics, objective, -1.0, 1.0, plan, seed=0, action_map=action_map)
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
               iterations: int, samples: int,
               action_map: Callable[[torch.Tensor], torch.Tensor],
               eager: Callable[..., torch.Tensor] | None = None,
               fused: Callable[..., torch.Tensor] | None = None) -> dict[str, Step]:
    """Every method timed in the main table, on `model` (which takes mapped actions);
    `eager`, `fused`: the model with the eager and the fused predict (default: `model`)."""
    eager, fused = eager or model, fused or model
    import cma  # type: ignore[import-untyped]

    def mapped(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return model(states, action_map(actions))

    def plan(backend: str, options: dict[str, Any] | None = None) -> Step:
        return planner_step(model, objective, H, iterations, samples, backend, options,
                            action_map)

    def plan_with(backend: str, options: dict[str, Any], other: Callable[..., torch.Tensor]
                  ) -> Step:
        return planner_step(other, objective, H, iterations, samples, backend, options,
                            action_map)

    return {
        "rollout": rollout_only(model, None, H, iterations, samples, action_map=action_map),
        "rollout + spec": rollout_only(model, objective, H, iterations, samples,
                                       action_map=action_map),
        "rollout, fused predict": rollout_only(fused, None, H, iterations, samples,
                                               action_map=action_map),
        "planner[cma] (pycma)": plan("cma"),
        "planner[cma+BoundTransform]": plan(
            "cma", {"BoundaryHandler": cma.BoundTransform, "bounds": [-1, 1]}),
        "planner[cma-vec] (the defaults)": plan("cma-vec"),
        "planner[cma-vec, sampler=numpy, eager predict] (run C's defaults)": plan_with(
            "cma-vec", {"sampler": "numpy"}, eager),
        "planner[cma-vec, sampler=numpy]": plan("cma-vec", {"sampler": "numpy"}),
        "planner[cma-vec, sampler=torch32]": plan("cma-vec", {"sampler": "torch32"}),
        "planner[cma-vec, sampler=torch32, fused predict]": plan_with(
            "cma-vec", {"sampler": "torch32"}, fused),
        "planner[cem]": plan("cem"),
        "pytorch-mppi": mppi_step(mapped, objective, H, iterations, samples),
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
        "  + CMA_diagonal=True": ours("cma", {"pycma": {"CMA_diagonal": True}}),
        "optimizer `cma-vec` (its default sampler)": ours("cma-vec"),
        "optimizer `cma-vec`, sampler=numpy": ours("cma-vec", {"sampler": "numpy"}),
        "optimizer `cma-vec`, sampler=torch32": ours("cma-vec", {"sampler": "torch32"}),
        "optimizer `cem`": ours("cem"),
    }


VARIANTS: dict[str, tuple[bool, str]] = {
    "eager predict, numpy sampler": (False, "numpy"),
    "fused predict, numpy sampler": (True, "numpy"),
    "eager predict, torch32 sampler": (False, "torch32"),
    "fused predict, torch32 sampler": (True, "torch32"),
}
"""The planner variants `--fixed-seed` and `--closed-loop` compare, the first the reference:
(`DynamicsModel.fused`, cma-vec's `sampler`)."""


def fixed_seed_comparison(task: Task, H: int, iterations: int, samples: int,
                          states: np.ndarray) -> dict[str, Any]:
    """Each variant's chosen action and best robustness on the same states and seeds (one
    planner each, called on the states in turn: warm starts and step seeds as in an episode);
    and each predict's largest one-step error against the network in float64."""
    runs = {name: planner_step(with_predict(task.model, fused).predict, task.objective, H,
                               iterations, samples, "cma-vec", {"sampler": sampler},
                               task.action_map)
            for name, (fused, sampler) in VARIANTS.items()}
    # and the eager predict against itself before 0669d64 (the lever row): bit for bit
    d = lever_dynamics(task)
    for name, dynamics in (("predict before", d["fused premapped"]),
                           ("predict now", d["shipped"])):
        runs[name] = planner_step(dynamics, task.objective, H, iterations, samples, "cma-vec",
                                  {"sampler": "numpy"}, task.action_map)
    out: dict[str, list[tuple[float, float]]] = {name: [] for name in runs}
    for state in states:
        for name, act in runs.items():
            action = float(np.asarray(act(state))[0])
            planner = act.__self__  # type: ignore[attr-defined]
            out[name].append((action, planner.last_plan.robustness))
    generator = torch.Generator().manual_seed(1)
    s = torch.randn(samples, 4, generator=generator) * 0.05
    a = task.action_map(torch.rand(samples, 1, generator=generator) * 2 - 1)
    with torch.inference_mode():
        step_diff = float((d["fused premapped"](s, a) - d["shipped"](s, a)).abs().max())
    return {"runs": out, "predict_error": predict_errors(task, samples),
            "predict_max_abs_diff": step_diff}


def predict_errors(task: Task, samples: int) -> dict[str, float]:
    """Max |predict - the network in float64| over `samples` random states and actions."""
    generator = torch.Generator().manual_seed(1)
    s = torch.randn(samples, 4, generator=generator) * 0.05
    a = task.action_map(torch.rand(samples, 1, generator=generator) * 2 - 1)
    import copy

    reference = copy.deepcopy(task.model).double()
    with torch.no_grad():
        exact = reference.unfolded_predict(s.double(), a.double())
    errors = {}
    with torch.inference_mode():
        for name, fused in (("eager", False), ("fused", True)):
            got = with_predict(task.model, fused).predict(s, a)
            errors[name] = float((got.double() - exact).abs().max())
    return errors


def paired(reference: list[float], other: list[float]) -> str:
    """mean(other - reference) +- its standard error."""
    diffs = [y - x for x, y in zip(reference, other, strict=True)]
    spread = statistics.stdev(diffs) / math.sqrt(len(diffs)) if len(diffs) > 1 else math.nan
    return f"{statistics.mean(diffs):+.5f} ± {spread:.5f}"


def print_fixed_seed(result: dict[str, Any]) -> None:
    runs = result["runs"]
    names = list(runs)
    reference = runs[names[0]]
    errors = result["predict_error"]
    print(f"Fixed seeds, {len(reference)} control steps (one planner each, called on the "
          f"states in turn); one-step max |predict - float64 network|: eager "
          f"{errors['eager']:.2e}, fused {errors['fused']:.2e}; max |eager predict now - "
          f"before 0669d64| = {result['predict_max_abs_diff']:.2e}\n")
    rows = []
    for name in names:
        pairs = list(zip(reference, runs[name], strict=True))
        same = sum(x[0] == y[0] for x, y in pairs)
        same_sign = sum(np.sign(x[0]) == np.sign(y[0]) for x, y in pairs)
        rows.append((name, f"{same}/{len(pairs)}", f"{same_sign}/{len(pairs)}",
                     f"{statistics.mean(y[1] for y in runs[name]):.5f}",
                     paired([x[1] for x in reference], [y[1] for y in runs[name]])))
    print_table(("cma-vec planner", f"actions identical to `{names[0]}`",
                 "same sign (the applied action)", "mean best robustness",
                 "paired Δ to the first row ± s.e."), rows)


def closed_loop(task: Task, H: int, iterations: int, samples: int, seeds: list[int],
                steps: int) -> dict[str, Any]:
    """Each variant in a closed loop on the real CartPole env (`mbrl.evaluate.make_planner`,
    the eval seed's reset state, `steps` control steps): per seed, the best plan's robustness
    under the model at each step and the executed margin 0.1 - max |x| so far."""
    from mbrl.config import PlanConfig
    from mbrl.envs import get_adapter
    from mbrl.evaluate import make_planner

    adapter = get_adapter("cartpole")
    plan = PlanConfig(horizon=H, iterations=iterations, samples=samples, optimizer="cma-vec")
    out: dict[str, dict[int, dict[str, Any]]] = {name: {} for name in VARIANTS}
    for seed in seeds:
        for name, (fused, sampler) in VARIANTS.items():
            planner: Any = make_planner(adapter, with_predict(task.model, fused), plan,
                                        seed - 1000)
            planner.optimizer_options = {"sampler": sampler}
            env = adapter.make_env(seed)
            obs, _ = env.reset(seed=seed)
            planner.reset()
            xs, planned = [float(obs[0])], []
            started = time.process_time()
            for _ in range(steps):
                action = planner.act(adapter.state_from_obs(obs))
                planned.append(float(planner.last_plan.robustness))
                obs, *_ = env.step(adapter.env_action(np.asarray(action, dtype=np.float32)))
                xs.append(float(obs[0]))
            env.close()
            out[name][seed] = {"planned": planned, "executed": 0.1 - max(map(abs, xs)),
                               "cpu_s": time.process_time() - started}
            print(f"  seed {seed} {name}: planned mean {statistics.mean(planned):.5f}, "
                  f"executed {out[name][seed]['executed']:.5f}", file=sys.stderr, flush=True)
    return out


def print_closed_loop(result: dict[str, Any], steps: int) -> None:
    names = list(result)
    reference = result[names[0]]
    seeds = list(reference)
    print(f"Closed loops on the real env, seeds {seeds[0]}..{seeds[-1]} ({len(seeds)}), "
          f"{steps} control steps each\n")
    rows = []
    for name in names:
        runs = result[name]
        planned = [statistics.mean(runs[s]["planned"]) for s in seeds]
        executed = [runs[s]["executed"] for s in seeds]
        rows.append((name, f"{statistics.mean(planned):.5f}",
                     paired([statistics.mean(reference[s]["planned"]) for s in seeds], planned),
                     f"{statistics.mean(executed):.5f}",
                     paired([reference[s]["executed"] for s in seeds], executed),
                     f"{sum(e > 0 for e in executed)}/{len(seeds)}",
                     f"{statistics.mean(runs[s]['cpu_s'] for s in seeds) / steps * 1e3:.0f}"))
    print_table(("cma-vec planner", "planned ρ (mean of step means)", "paired Δ ± s.e.",
                 "executed margin 0.1 - max|x|", "paired Δ ± s.e.", "margin > 0",
                 "CPU ms / step"), rows)


FLOOR_OP = "hidden layer: mm (the floor's op)"


def op_costs(task: Task, samples: int, clock: str, reps: int = 200) -> dict[str, float]:
    """Microseconds per call of each op `predict` makes at `samples` rows (the best of 7 runs
    of `reps` calls), the rate-setting matmul first; the rest is Python and dispatch."""
    model = task.model
    f = model.folded()
    generator = torch.Generator().manual_seed(0)
    s = torch.rand(samples, model.state_dim, generator=generator)
    a = torch.rand(samples, model.action_dim, generator=generator)
    weight, bias = f.hidden[0] if f.hidden else (f.first_state.t(), f.first_bias)
    h = torch.rand(samples, weight.shape[1], generator=generator)
    out = torch.empty(samples, weight.shape[0])
    first = torch.empty(samples, f.first_state.shape[1])
    delta = torch.empty(f.last.shape[0], samples)
    trace = torch.empty(samples, 3, model.state_dim)
    from mbrl import fused as fused_kernels

    eager, fused_model = with_predict(model, False), with_predict(model, True)
    block = torch.cat([f.first_state, f.first_action]).numpy()
    first_loop = fused_kernels.first_layer(model.state_dim, model.action_dim)
    last_loop = fused_kernels.last_layer(model.state_dim)
    out_state = torch.empty_like(s)
    ops: dict[str, Callable[[], Any]] = {
        "predict, all of it": lambda: eager.predict(s, a),
        "predict fused, all of it": lambda: fused_model.predict(s, a),
        FLOOR_OP: lambda: torch.mm(h, weight.t(), out=out),
        "hidden layer: addmm with its bias": lambda: torch.addmm(bias, h, weight.t(), out=out),
        "activation in place (relu_), one layer": lambda: out.relu_(),
        "first layer, state part: addmm K = S": lambda: torch.addmm(
            f.first_bias, s, f.first_state, out=first),
        "first layer, action part: addmm_ K = A": lambda: first.addmm_(a, f.first_action),
        "last layer: addmm W h^T": lambda: torch.addmm(f.last_bias[:, None], f.last, h.t(),
                                                       out=delta),
        "state + delta^T": lambda: torch.add(s, delta.t(), out=torch.empty_like(s)),
        "fused: first layer + ReLU (numba loop)": lambda: first_loop(
            s.numpy(), a.numpy(), block, f.first_bias.numpy(), first.numpy()),
        "fused: ReLU + last layer + state add (numba loop)": lambda: last_loop(
            h.numpy(), f.last.numpy(), f.last_bias.numpy(), s.numpy(), out_state.numpy()),
        "the planner's trace write": lambda: trace[:, 1].copy_(s),
        "staleness key (folded())": lambda: model.folded(),
    }
    now = CLOCKS[clock]
    result = {}
    with torch.inference_mode():
        for name, op in ops.items():
            for _ in range(10):
                op()
            best = math.inf
            for _ in range(7):
                t = now()
                for _ in range(reps):
                    op()
                best = min(best, (now() - t) / reps * 1e6)
            result[name] = best
    return result


def time_interleaved(methods: dict[str, Step], states: np.ndarray, warmup: int,
                     clock: str = "wall") -> dict[str, list[float]]:
    """Milliseconds per control step of each method, the methods taking turns on each state.

    Taking turns spreads the load of a shared machine evenly over the methods. `clock`:
    ``"wall"`` (perf_counter) or ``"cpu"`` (this process's CPU time: on a box shared with
    other jobs, the time the step would take on a core of its own, less the caches and memory
    bandwidth the other jobs take; one thread, so CPU time is not summed over several).
    """
    now = CLOCKS[clock]
    out: dict[str, list[float]] = {name: [] for name in methods}
    for i, state in enumerate(states):
        for name, step in methods.items():
            t = now()
            step(state)
            if i >= warmup:
                out[name].append((now() - t) * 1e3)
    return out


def parse_config(text: str) -> tuple[int, int, int, tuple[int, ...]]:
    """`HxITERATIONSxSAMPLES@WIDTHxWIDTH` -> (H, iterations, samples, hidden)."""
    setting, _, widths = text.partition("@")
    H, iterations, samples = (int(v) for v in setting.split("x"))
    return H, iterations, samples, tuple(int(w) for w in (widths or "200x200").split("x"))


def print_table(header: tuple[str, ...], rows: list[tuple[Any, ...]]) -> None:
    print("| " + " | ".join(header) + " |")
    print("|---|" + "---:|" * (len(header) - 1))
    for row in rows:
        print("| " + " | ".join(str(v) for v in row) + " |")
    print()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--configs", default="60x5x3000@64x64,10x5x1000@200x200",
                        help="comma-separated HxITERATIONSxSAMPLES@HIDDEN (default: %(default)s;"
                             " the hidden widths are ignored with --model)")
    parser.add_argument("--steps", type=int, default=20, help="timed control steps per method")
    parser.add_argument("--warmup", type=int, default=3, help="untimed steps first")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="wall",
                        help="wall time, or this process's CPU time (a shared box; one thread "
                             "only) (default: %(default)s)")
    parser.add_argument("--model", help="a trained CartPole checkpoint instead of random weights")
    parser.add_argument("--compile", action="store_true",
                        help="also time the model step through torch.compile")
    parser.add_argument("--skip-methods", action="store_true",
                        help="the floor and the levers only (no planner or optimiser tables)")
    parser.add_argument("--json", help="also write the results here")
    parser.add_argument("--quick", action="store_true", help="tiny smoke run")
    parser.add_argument("--ops", action="store_true",
                        help="instead of timing steps: the cost of each op of one predict call")
    parser.add_argument("--fixed-seed", type=int, default=0, metavar="STEPS",
                        help="instead of timing: compare the planner's actions on STEPS states "
                             "with the eager and the fused predict and cma-vec's two samplers")
    parser.add_argument("--closed-loop", type=int, default=0, metavar="STEPS",
                        help="instead of timing: the same four variants in closed loops of "
                             "STEPS control steps on the real CartPole env (needs --model)")
    parser.add_argument("--seeds", default="1000-1005",
                        help="eval seeds of --closed-loop, FIRST-LAST (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.quick:
        args.configs, args.steps, args.warmup = "5x2x50@16x16", 2, 1
    if args.clock == "cpu" and args.threads != 1:
        parser.error("--clock cpu sums the CPU time of every thread; use it with --threads 1")
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    states = rng.normal(0.0, 0.05, size=(max(args.warmup + args.steps, args.fixed_seed), 4)
                        ).astype(np.float32)

    print(f"# bench_planner: torch {torch.__version__} with {args.threads} "
          f"threads, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}; "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cpus; "
          f"median of {args.steps} control steps, {args.clock} clock\n")
    results: dict[str, Any] = {"threads": args.threads, "clock": args.clock, "configs": {}}
    for config in args.configs.split(","):
        H, iterations, samples, hidden = parse_config(config)
        task = build_task(args.model, hidden)
        if args.ops:
            print(f"## predict's ops at {samples} rows; {task.described}\n")
            costs = op_costs(task, samples, args.clock)
            print_table(("op (one call)", "µs", "/ the mm"),
                        [(name, f"{us:.1f}", f"{us / costs[FLOOR_OP]:.2f}")
                         for name, us in costs.items()])
            results["configs"][config] = costs
            continue
        if args.closed_loop:
            if not args.model:
                parser.error("--closed-loop needs a trained CartPole model (--model)")
            first, _, last = args.seeds.partition("-")
            seeds = list(range(int(first), int(last or first) + 1))
            print(f"## H={H}, {iterations} iterations x {samples} samples; {task.described}\n")
            looped = closed_loop(task, H, iterations, samples, seeds, args.closed_loop)
            print_closed_loop(looped, args.closed_loop)
            results["configs"][config] = looped
            continue
        if args.fixed_seed:
            print(f"## H={H}, {iterations} iterations x {samples} samples; {task.described}\n")
            compared = fixed_seed_comparison(task, H, iterations, samples,
                                             states[:args.fixed_seed])
            print_fixed_seed(compared)
            results["configs"][config] = compared
            continue
        load_before = os.getloadavg()
        flops = model_flops(task.model, samples, H, iterations)
        shape = sgemm_shape(task.model, samples)
        levers, compile_seconds = lever_steps(task, H, iterations, samples, args.compile)
        timed: dict[str, Step] = {"sgemm": sgemm_step(shape, H * iterations), **levers}
        real: dict[str, Step] = {}
        free: dict[str, Step] = {}
        if not args.skip_methods:
            # The same methods with the model replaced by a free one time each method's own
            # work (optimiser, spec, glue) directly, instead of as a small difference of two
            # noisy numbers on a shared machine.
            premapped = task.model.predict
            real = methods_on(premapped, task.objective, H, iterations, samples,
                              task.action_map, with_predict(task.model, False).predict,
                              with_predict(task.model, True).predict)
            free = methods_on(free_dynamics, task.objective, H, iterations, samples,
                              task.action_map)
        times = time_interleaved({**timed, **real, **{f"free:{k}": v for k, v in free.items()}},
                                 states, args.warmup, args.clock)
        median = {name: statistics.median(t) for name, t in times.items()}
        sgemm_ms = median["sgemm"]
        rate = 2 * shape[0] * shape[1] * shape[2] * H * iterations / (sgemm_ms * 1e-3)
        floor = flops / rate * 1e3
        load_after = os.getloadavg()
        print(f"## H={H}, {iterations} iterations x {samples} samples; {task.described}\n")
        print(f"FLOP floor {floor:.1f} ms: {flops / 1e9:.2f} GFLOP a control step at "
              f"{rate / 1e9:.1f} GFLOP/s (torch.mm {shape[0]}x{shape[1]} @ {shape[1]}x"
              f"{shape[2]}, {args.threads} thread(s), median of {args.steps} steps of "
              f"{H * iterations} calls); load average {load_before[0]:.2f} before, "
              f"{load_after[0]:.2f} after.\n")
        print_table(("rollout lever (cumulative)", "ms / step", "/ floor"),
                    [(name, f"{median[name]:.1f}", f"{median[name] / floor:.2f}")
                     for name in levers])
        for name, seconds in compile_seconds.items():
            print(f"{name}: {seconds:.1f} s to compile (first call)\n")
        entry: dict[str, Any] = {
            "flops": flops, "sgemm_gflops": rate / 1e9, "floor_ms": floor,
            "load_before": load_before, "load_after": load_after,
            "levers": {name: median[name] for name in levers}, "compile_s": compile_seconds}
        if real:
            steps = {name: median[name] for name in real}
            own = {name: median[f"free:{name}"] for name in real}
            mppi = steps["pytorch-mppi"]
            # the spec's share of each method's own work, timed on its own: the free model's
            # rollout with and without the spec
            spec = max(0.0, own["rollout + spec"] - own["rollout"])

            bare = ("rollout", "rollout, fused predict")  # the model calls alone, no spec
            rest = {name: own[name] - (spec if name not in bare else 0.0) for name in steps}
            print_table(
                ("method", "ms / step", "/ floor", "own work, ms (free model)", "own share",
                 "of which spec, ms", "own work without spec: share", "/ pytorch-mppi"),
                [(name, f"{ms:.1f}", f"{ms / floor:.2f}", f"{own[name]:.1f}",
                  "" if name in bare else f"{own[name] / ms:.0%}",
                  "" if name in bare else f"{spec:.1f}",
                  "" if name.startswith("rollout") else f"{rest[name] / ms:.0%}",
                  f"{ms / mppi:.2f}")
                 for name, ms in steps.items()])
            print("own share = own work / ms per step; the spec is the compiled torch kernel "
                  "called once a generation (own work of `rollout + spec` less `rollout`).\n")
            variants = time_interleaved(optimiser_variants(H, iterations, samples), states,
                                        args.warmup, args.clock)
            optimiser_ms = {name: statistics.median(t) for name, t in variants.items()}
            print_table(("optimiser alone (no model), one control step", "ms (median)"),
                        [(name, f"{ms:.1f}") for name, ms in optimiser_ms.items()])
            entry.update({"step": steps, "own": own, "spec_ms": spec,
                          "optimiser": optimiser_ms})
        results["configs"][config] = entry
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
