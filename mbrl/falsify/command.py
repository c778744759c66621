"""`mbrl falsify`: R seeded runs against one spec, written into one resumable folder.

What goes in: the parsed command line (`add_falsify_parser`): the spec file (or a shipped
task), `--spec`, `--runs`, `--budget`, `--seed`, `--out`, `--optimizer`, `--inputs`,
`--horizon`, `--batch`, `--controller`, `--overwrite`, `--quiet`.
What comes out, in DIR:

- `settings.json`: what the runs were asked (written first; a folder holding it with the same
  settings is resumed, with other settings refused);
- per run k: `run_K.csv` (a `time` column and every schema signal of its least robust
  simulation: the counterexample when it falsified), `run_K.png` (its plot, `mbrl.plots`) and
  `run_K.json`, the run's marker, published last (`mbrl.outputs.publish_stage`): a killed
  command resumes at the first run without one;
- `results.json`, last: `{"runs": [{"seed", "falsified", "simulations", "robustness",
  "counterexample", ...}], "falsification_rate", "simulations_mean", "simulations_median",
  ...}` (`counterexample`: the CSV's path relative to DIR, null when the run did not falsify;
  the mean and median are over the falsified runs, as ARCH-COMP reports them).

Every problem with what was asked is a `UsageError` (exit 2) before any simulation: an unknown
optimiser or input shape, a budget or run count below 1, nothing free to search, a horizon the
env cannot give, a folder that holds something else.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import json
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from mbrl.envs.base import raised_at
from mbrl.falsify.run import Problem, RunResult, falsify_run
from mbrl.falsify.search import SEARCHERS, default_batch
from mbrl.falsify.space import InputShape, SearchSpace, parameter_box
from mbrl.falsify.system import (
    BatchLoop,
    Controller,
    FunctionController,
    StepLoop,
    batch_simulator,
    free_parameters,
)
from mbrl.stages import UsageError
from stlc.cli_parser import doc_page

SETTINGS = "settings.json"
RESULTS = "results.json"
_LOCK = f".{RESULTS}.lock"  # `mbrl.outputs.claim`'s, held while a command works in the folder


def add_falsify_parser(sub: Any) -> None:
    """Register `mbrl falsify` on the `mbrl` subparsers (called by `mbrl.cli.build_parser`)."""
    help_text = "search inputs that violate a spec (falsification) on the real simulated env"
    p = sub.add_parser("falsify", help=help_text, description=help_text + "; "
                       f"{doc_page('falsification')}. Exit 0 when every run ended, falsified "
                       "or not.")
    p.add_argument("task", metavar="SPEC",
                   help="your spec file (its `schema` line finds the schema, which names the "
                        "env) or a shipped task (cartpole, mountaincar, acc, ...)")
    p.add_argument("--spec", default="", metavar="NAME",
                   help="which spec of the file [the task's own, else the file's only one]")
    p.add_argument("--runs", type=int, default=1, metavar="R", help="independent runs [1]")
    p.add_argument("--budget", type=int, default=300, metavar="N",
                   help="at most N simulations per run [300]")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="run k uses seed S + k (searcher and env reset) [0]")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="results folder (resumed when it holds an unfinished run with the same "
                        "settings)")
    p.add_argument("--optimizer", default="cmaes", metavar="NAME",
                   help=f"{' or '.join(SEARCHERS)} [cmaes]")
    p.add_argument("--inputs", default="piecewise:4", metavar="SHAPE",
                   help="the free input signals: `piecewise:K` (K control points per input, "
                        "held constant) or `per-step` [piecewise:4]")
    p.add_argument("--horizon", type=float, default=None, metavar="SECONDS",
                   help="simulated time (steps when the schema has no `dt`) [the env's "
                        "episode length]")
    p.add_argument("--batch", type=int, default=None, metavar="N",
                   help="candidates per batch (the CMA-ES population) [4 + 1.5 ln D]")
    p.add_argument("--controller", default=None, metavar="RUN_DIR|module:function",
                   help="close the loop with a fixed controller: a `mbrl run` folder (its MPC) "
                        "or a function state -> action; then only the env's parameters are "
                        "searched")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a folder's finished or different results")
    p.add_argument("--quiet", action="store_true", help="no progress")


# -- what is asked ---------------------------------------------------------------------------
def check_search_options(args: argparse.Namespace, counts: tuple[str, ...]) -> None:
    """The options `mbrl falsify` and `mbrl mine` share: each of `counts` (attribute names of
    flags that count something) at least 1, `--batch` at least 2, a known `--optimizer`, a
    positive `--horizon`."""
    for name in counts:
        value = getattr(args, name)
        if value < 1:
            raise UsageError(f"--{name} must be at least 1, got {value}")
    if args.batch is not None and args.batch < 2:
        raise UsageError(f"--batch must be at least 2, got {args.batch}")
    if args.optimizer not in SEARCHERS:
        import difflib

        close = difflib.get_close_matches(args.optimizer, SEARCHERS, n=1)
        raise UsageError(f"unknown --optimizer `{args.optimizer}` (known: "
                         f"{', '.join(SEARCHERS)})"
                         + (f"; did you mean `{close[0]}`?" if close else ""))
    if args.horizon is not None and not (args.horizon > 0 and np.isfinite(args.horizon)):
        raise UsageError(f"--horizon must be a positive number, got {args.horizon}")


def simulation_steps(adapter: Any, horizon: float | None, batched: bool) -> int:
    """The steps a simulation runs: `--horizon`, else the env's episode length. The step loop
    cannot go beyond that length (the env truncates); a batch simulator may."""
    limit = adapter.max_episode_steps or adapter.time_limit
    if horizon is None:
        if not limit:
            raise UsageError(f"the env `{adapter.env_id}` has no episode length; give --horizon")
        return int(limit)
    steps = round(horizon / adapter.dt) if adapter.dt else round(horizon)
    if steps < 1:
        raise UsageError(f"--horizon {horizon:g} is shorter than one step "
                         f"(dt = {adapter.dt} s)")
    if limit and steps > limit and not batched:
        raise UsageError(f"--horizon {horizon:g} is {steps} steps, beyond the env's episode "
                         f"length of {limit} steps (`max_episode_steps` in the schema)")
    return int(steps)


def load_controller(text: str, spec: str) -> Controller:
    """`--controller`: a `mbrl run` folder (its model and plan settings: the MPC) or
    `module:function` (a function state -> action)."""
    folder = Path(text)
    if folder.is_dir():
        return _mpc_controller(folder)
    module, sep, attr = text.partition(":")
    if not sep or not module or not attr:
        raise UsageError(f"--controller `{text}`: not a folder, and not `module:function`")
    try:
        function = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise UsageError(f"--controller `{text}`: {exc}") from None
    except MemoryError:
        raise
    except Exception as exc:  # the user's module raised on import
        raise UsageError(f"--controller `{text}`: importing `{module}` raised "
                         f"{type(exc).__name__}{raised_at(exc)}: {exc}") from None
    if not callable(function):
        raise UsageError(f"--controller `{text}` is not a function")
    del spec
    return FunctionController(function, text)


class _MpcController:
    def __init__(self, planner: Any) -> None:
        self.planner = planner

    def reset(self) -> None:
        self.planner.reset()

    def act(self, state: np.ndarray) -> np.ndarray:
        return np.asarray(self.planner.act(state.astype(np.float32)), dtype=np.float64)


def _mpc_controller(folder: Path) -> Controller:
    import tomllib

    from mbrl.model import load_checkpoint
    from mbrl.task import Task

    config, model = folder / "config.toml", folder / "model.pt"
    if not config.is_file() or not model.is_file():
        raise UsageError(f"--controller `{folder}` is not a `mbrl run` folder (it needs "
                         "`config.toml` and `model.pt`)")
    try:
        named = tomllib.loads(config.read_text(encoding="utf-8")).get("task")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise UsageError(f"--controller `{config}`: {exc}") from None
    task = Task.resolve(str(named), config)
    return _MpcController(task.planner(load_checkpoint(model)[0]))


@dataclass
class Search:
    """What a search over an env is made of, before any spec is compiled (`mbrl falsify` and
    `mbrl mine` build it the same way): the adapter, the spec (not compiled: it may be
    parametric), the input shape (None with a controller), the env's free parameters, the
    steps a simulation runs, the search space, the system under test and the batch size."""

    adapter: Any
    spec: Any
    inputs: InputShape | None
    parameters: tuple[tuple[str, float, float], ...]
    steps: int
    space: SearchSpace
    loop: BatchLoop | StepLoop
    batch: int


def build_search(args: argparse.Namespace,
                 check_spec: Callable[[Any], None] | None = None) -> Search:
    """The search `args` ask for (`--inputs`, `--controller`, `--horizon`, `--batch` over the
    task's env); `check_spec` refuses a spec the command cannot use, right after loading it.
    Every problem is a `UsageError`."""
    from mbrl.envs import get_adapter
    from mbrl.spec import load_spec

    try:
        inputs: InputShape | None = InputShape.parse(args.inputs)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    adapter = get_adapter(args.task)  # unknown tasks, bad schemas and specs fail here
    spec = load_spec(adapter, args.spec)
    if check_spec is not None:
        check_spec(spec)
    try:
        parameters = parameter_box(free_parameters(adapter),
                                   f"`{adapter.env_id}`'s falsify_parameters")
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    controller = load_controller(args.controller, args.spec) if args.controller else None
    if controller is not None:
        inputs = None
    simulate = batch_simulator(adapter) if controller is None else None
    steps = simulation_steps(adapter, args.horizon, simulate is not None)
    space = SearchSpace(steps, adapter.action_low, adapter.action_high, inputs, parameters)
    if space.dim == 0:
        chooser = "the controller chooses its actions" if controller else "it has no actions"
        raise UsageError(f"nothing to search: {chooser} and `{adapter.env_id}` declares no "
                         f"free parameters (`falsify_parameters`, {doc_page('falsification')})")
    loop = BatchLoop(simulate) if simulate is not None else StepLoop(adapter, steps, controller)
    return Search(adapter, spec, inputs, parameters, steps, space, loop,
                  args.batch or default_batch(space.dim))


def build_problem(args: argparse.Namespace) -> tuple[Problem, dict[str, Any]]:
    """The problem every run shares, and the settings that define it (`settings.json`)."""
    from mbrl.spec import compile_spec

    check_search_options(args, ("runs", "budget"))
    search = build_search(args)
    adapter, spec = search.adapter, search.spec
    text = Path(spec.source.path).read_bytes() if spec.source and spec.source.path else b""
    settings = {"spec_file": str(Path(spec.source.path).resolve() if spec.source and
                                 spec.source.path else args.task),
                "spec": spec.name, "spec_sha256": hashlib.sha256(text).hexdigest(),
                "task": adapter.name, "env": adapter.env_id, "optimizer": args.optimizer,
                "inputs": str(search.inputs) if search.inputs else None,
                "controller": args.controller, "steps": search.steps, "dt": adapter.dt,
                "parameters": [list(p) for p in search.parameters], "budget": args.budget,
                "batch": search.batch, "runs": args.runs, "seed": args.seed,
                "batched": search.loop.batched}
    problem = Problem(adapter, compile_spec(spec, "numpy"), search.space, search.loop)
    return problem, settings


# -- the folder ------------------------------------------------------------------------------
def _run_name(k: int) -> str:
    return f"run_{k:03d}"


def _prepare(out: Path, settings: dict[str, Any], overwrite: bool, *, check: bool = False) \
        -> int:
    """Check `out` before any work; the number of runs already finished there (resumed).
    With `overwrite` our old files are removed, unless `check` (a first look, changing
    nothing)."""
    hint = "pass another --out, or --overwrite to redo it"
    if out.exists() and not out.is_dir():
        raise UsageError(f"`{out}` is not a folder")
    if not out.exists() or not any(p.name != _LOCK for p in out.iterdir()):
        return 0
    ours = out / SETTINGS
    try:
        old = json.loads(ours.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        raise UsageError(f"`{out}` is not empty and holds no `mbrl falsify` results "
                         f"(`{SETTINGS}`); {hint}") from None
    if overwrite:
        for path in [] if check else out.iterdir():  # only what this command writes
            if path.is_file() and (path.name in (SETTINGS, RESULTS) or
                                   path.name.startswith("run_")):
                path.unlink()
        return 0
    if old != settings:
        raise UsageError(f"`{out}` holds `mbrl falsify` results with other settings "
                         f"(`{ours}`); {hint}")
    if (out / RESULTS).exists():
        raise UsageError(f"`{out}` already holds these finished results (`{RESULTS}`); {hint}")
    done = 0
    while done < settings["runs"] and (out / f"{_run_name(done)}.json").exists():
        done += 1
    return done


def write_trace_csv(problem: Problem, states: np.ndarray, path: Path) -> None:
    """`time` (seconds; steps without a `dt`) and every schema signal, one row per sample,
    in full precision (`repr`), so `stlc eval` re-scores exactly what was scored."""
    adapter = problem.adapter
    signals = adapter.signals(np.asarray(states, dtype=np.float64))
    names = list(adapter.schema.names)
    timed = "time" not in names
    kinds = [adapter.schema[n].type for n in names]
    lines = [",".join((["time"] if timed else []) + names)]
    dt = adapter.dt
    for k, row in enumerate(signals):
        cells = [repr(k * dt) if dt else str(k)] if timed else []
        cells += [str(int(v)) if kind == "bool" else repr(float(v))
                  for v, kind in zip(row, kinds, strict=True)]
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _run_row(result: RunResult, name: str) -> dict[str, Any]:
    trace = f"{name}.csv" if result.states is not None else None
    return {"seed": result.seed, "falsified": result.falsified,
            "simulations": result.simulations,
            "robustness": result.robustness if np.isfinite(result.robustness) else None,
            "counterexample": trace if result.falsified else None,
            "trace": trace, "plot": f"{name}.png" if trace else None,
            "restarts": result.restarts, "cpu_seconds": round(result.cpu_seconds, 3),
            "wall_seconds": round(result.wall_seconds, 3), "candidate": result.candidate}


def _publish_run(problem: Problem, result: RunResult, out: Path, k: int, spec_name: str) -> \
        dict[str, Any]:
    from mbrl.outputs import publish_stage
    from mbrl.plots import draw_episodes, write_png

    name = _run_name(k)
    row = _run_row(result, name)
    text = json.dumps(row, indent=1)
    siblings: list[tuple[Path, Any]] = []
    if result.states is not None:
        states = result.states
        verdict = "falsified" if result.falsified else "not falsified"
        title = (f"{spec_name}: {verdict} after {result.simulations} simulations, "
                 f"ρ = {result.robustness:.4g}")
        siblings = [
            (out / f"{name}.csv", lambda tmp: write_trace_csv(problem, states, tmp)),
            (out / f"{name}.png", lambda tmp: write_png(draw_episodes(
                problem.adapter, problem.kernel, [states], title), tmp))]
    publish_stage(out / f"{name}.json", lambda tmp: tmp.write_text(text, encoding="utf-8"),
                  siblings, overwrite=True)
    return row


def summary(rows: list[dict[str, Any]], settings: dict[str, Any]) -> dict[str, Any]:
    """results.json: the runs, the falsification rate, and the mean and median simulations of
    the falsified runs (None when none falsified)."""
    counts = [r["simulations"] for r in rows if r["falsified"]]
    return {"runs": rows, "falsification_rate": len(counts) / len(rows),
            "falsified": len(counts),
            "simulations_mean": statistics.fmean(counts) if counts else None,
            "simulations_median": statistics.median(counts) if counts else None,
            "cpu_seconds": round(sum(r["cpu_seconds"] for r in rows), 3),
            "wall_seconds": round(sum(r["wall_seconds"] for r in rows), 3),
            "settings": settings}


def falsify_command(args: argparse.Namespace, io: IO[str]) -> int:
    """`mbrl falsify`: see the module docstring. Returns the exit code (0)."""
    from mbrl.outputs import claim
    from mbrl.progress import bar
    from stlc import publish_text

    problem, settings = build_problem(args)
    out: Path = args.out
    _prepare(out, settings, args.overwrite, check=True)  # refusals before anything is written
    with claim(out / RESULTS):  # of two commands on one folder, one works, one is refused
        done = _prepare(out, settings, args.overwrite)
        publish_text(out / SETTINGS, json.dumps(settings, indent=1) + "\n", overwrite=True)
        if not args.quiet:
            io.write(f"falsifying `{settings['spec']}` of {settings['spec_file']} on "
                     f"{settings['env']} ({'batched' if settings['batched'] else 'step loop'}):"
                     f" {problem.space.describe()}; {args.optimizer}, batch "
                     f"{settings['batch']}, budget {args.budget}\n")
        rows = [json.loads((out / f"{_run_name(k)}.json").read_text(encoding="utf-8"))
                for k in range(done)]
        if done and not args.quiet:
            io.write(f"resuming: {done} of {args.runs} runs done before with these settings\n")
        for k in range(done, args.runs):
            seed = args.seed + k
            with bar(total=args.budget, desc=f"run {k + 1}/{args.runs}", unit="sim",
                     enabled=not args.quiet) as progress:
                def on_batch(used: int, best: float, progress: Any = progress) -> None:
                    progress.update(used - progress.n)
                    progress.set_postfix_str(f"ρ min {best:.4g}", refresh=False)

                result = falsify_run(problem, args.optimizer, args.budget, seed,
                                     settings["batch"], on_batch)
            rows.append(_publish_run(problem, result, out, k, settings["spec"]))
            if not args.quiet:
                what = (f"falsified after {result.simulations} simulations"
                        if result.falsified else f"not falsified in {result.simulations}")
                io.write(f"run {k + 1}/{args.runs} (seed {seed}): {what}, least robustness "
                         f"{result.robustness:.6g} -> {out / rows[-1]['trace']}\n"
                         if rows[-1]["trace"] else f"run {k + 1}: nothing simulated\n")
        report = summary(rows, settings)
        publish_text(out / RESULTS, json.dumps(report, indent=1) + "\n", overwrite=True)
    io.write(f"{report['falsified']}/{args.runs} falsified"
             + (f", simulations mean {report['simulations_mean']:.1f} median "
                f"{report['simulations_median']:g}" if report["falsified"] else "")
             + f" -> {out / RESULTS}\n")
    return 0


__all__ = ["Search", "add_falsify_parser", "build_problem", "build_search",
           "check_search_options", "falsify_command", "summary", "write_trace_csv"]
