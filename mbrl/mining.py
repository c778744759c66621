"""`mbrl mine`: requirement mining on a system, Breach's ReqMining loop.

What goes in: a parametric spec (`param NAME in [LO, HI]`, docs/language.md "Parameters")
whose schema names the system (an env; the transmission's `stlc/AutoTrans-v0`), a budget of
simulations per falsification, a number of rounds, a seed and an output folder.
What comes out, in DIR:

- `initial_K.csv`: the first traces, simulated from uniformly random free inputs;
- `NAME.schema.toml`, a copy of the spec's schema, and per round r `round_R.stl` (the spec's
  file with the parameters written in as that round's mined values, `spec_text`) and, when the
  falsifier broke it, `round_R.csv` (the counterexample: a `time` column and every schema
  signal), so `stlc eval round_R.stl --trace round_R.csv`
  re-scores it below 0;
- `mined.json`, last: `{"params": final values, "converged", "simulations" (total),
  "initial_simulations", "rounds": [{"round", "params", "simulations", "falsified",
  "robustness", "spec", "counterexample"}], ...}`.

The loop: mine the tightest values on the traces so far (`stlc.mine`: every trace satisfies
the spec there), bind them (`stlc.compile(spec, params=...)`), falsify the bound requirement
with `mbrl falsify`'s search (`mbrl.falsify.run.falsify_run`, within `--budget` simulations),
add the counterexample to the traces and repeat, until a falsification finds none (the values
are then the system's, as far as the budget can tell: `converged`) or `--rounds` rounds.
Only real simulations count: the initial ones plus each round's.

How it uses `mbrl.falsify` (not changed): `build_system` is
`mbrl.falsify.command.build_search`, which `mbrl falsify` builds on too (the search space over
the env's actions and declared parameters, the batch simulator or the step loop; with
`--controller`, a fixed controller in the loop and the parameters alone); it compiles no spec,
as the spec is parametric here; each round makes a `Problem` with the bound spec's kernel.

Exit status: 0 done (converged or not), 1 when no value of the ranges is met by the traces
(`mined.json` says which), 2 bad input (a spec without parameters, a bad budget, a folder that
holds something else), never a traceback.
"""

from __future__ import annotations

import argparse
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from mbrl.stages import UsageError
from stlc.cli_parser import doc_page

MINED = "mined.json"


def add_mine_parser(sub: Any) -> None:
    """Register `mbrl mine` on the `mbrl` subparsers (called by `mbrl.cli.build_parser`)."""
    from mbrl.falsify.search import SEARCHERS

    help_text = ("mine the tightest parameter values a system meets: mine on the traces, "
                 "falsify on the system, add the counterexample, repeat")
    p = sub.add_parser("mine", help=help_text, description=help_text + "; "
                       f"{doc_page('mining')}. Exit 0 done, 1 no "
                       "value of the ranges holds, 2 bad input.")
    p.add_argument("task", metavar="SPEC",
                   help="a spec file with parameters (its `schema` line names the env)")
    p.add_argument("--spec", default="", metavar="NAME",
                   help="which spec of the file [the file's only one]")
    p.add_argument("--budget", type=int, default=300, metavar="N",
                   help="at most N simulations per falsification [300]")
    p.add_argument("--rounds", type=int, default=10, metavar="R",
                   help="at most R mine-then-falsify rounds [10]")
    p.add_argument("--initial", type=int, default=4, metavar="K",
                   help="traces simulated from random inputs before the first round [4]")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="the random inputs' seed; round r falsifies with seed S + r [0]")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="results folder")
    p.add_argument("--optimizer", default="cmaes", metavar="NAME",
                   help=f"{' or '.join(SEARCHERS)} [cmaes]")
    p.add_argument("--inputs", default="piecewise:4", metavar="SHAPE",
                   help="the free input signals: `piecewise:K` or `per-step` [piecewise:4]")
    p.add_argument("--controller", default=None, metavar="RUN_DIR|module:function",
                   help="a fixed controller in the loop (a `mbrl run` folder: its MPC; or a "
                        "function state -> action): the search then sets only the env's "
                        "free parameters, as `mbrl falsify --controller` does")
    p.add_argument("--horizon", type=float, default=None, metavar="SECONDS",
                   help="simulated time [the env's episode length]")
    p.add_argument("--batch", type=int, default=None, metavar="N",
                   help="candidates per batch [4 + 1.5 ln D]")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a folder's earlier `mbrl mine` results")
    p.add_argument("--quiet", action="store_true", help="no progress")


@dataclass
class System:
    """What every round searches: the env's adapter, the parametric spec, the search space,
    the system under test, and the batch size."""

    adapter: Any
    spec: Any
    space: Any
    loop: Any
    batch: int

    def traces(self, states: list[np.ndarray]) -> list[np.ndarray]:
        """State trajectories -> `(T, S)` traces in the schema's column order."""
        return [np.asarray(self.adapter.signals(s), dtype=np.float64) for s in states]


def _needs_params(spec: Any) -> None:
    if not spec.params:
        raise UsageError(f"spec `{spec.name}` has no parameters to mine: declare one with "
                         f"`param NAME in [LO, HI]` and use it in the spec "
                         f"({doc_page('language')} \"Parameters\"); `mbrl falsify` tests a spec "
                         "without them")


def build_system(args: argparse.Namespace) -> System:
    """The adapter, the parametric spec, the search space and the loop (see the docstring)."""
    from mbrl.falsify.command import build_search, check_search_options

    check_search_options(args, ("budget", "rounds", "initial"))
    search = build_search(args, _needs_params)
    return System(search.adapter, search.spec, search.space, search.loop, search.batch)


# -- the loop --------------------------------------------------------------------------------
@dataclass
class Round:
    number: int
    params: dict[str, float]
    simulations: int
    falsified: bool
    robustness: float
    states: np.ndarray | None


@dataclass
class Outcome:
    initial: list[np.ndarray]
    """the initial state trajectories"""
    rounds: list[Round]
    params: dict[str, float] | None
    """the final values (mined on every trace); None when no value holds"""
    converged: bool
    no_value: str = ""
    """why no value holds (`stlc.mine.NoValue`'s message)"""

    @property
    def simulations(self) -> int:
        return len(self.initial) + sum(r.simulations for r in self.rounds)


def _mine(spec: Any, traces: list[np.ndarray]) -> dict[str, float]:
    import stlc

    return dict(stlc.mine(spec, traces).values)


def mine_loop(system: System, *, budget: int, rounds: int, initial: int, seed: int,
              optimizer: str = "cmaes", on_round: Any = None) -> Outcome:
    """The ReqMining loop (module docstring); `on_round(Round)` after each round."""
    import stlc
    from mbrl.falsify.run import Problem, falsify_run
    from stlc import NoValue

    unit = np.random.default_rng(seed).uniform(size=(initial, system.space.dim))
    actions, parameters = system.space.decode(unit)
    first = system.loop.run(actions, parameters, seed)
    traces = system.traces(first)
    outcome = Outcome(first, [], None, False)
    try:
        for r in range(1, rounds + 1):
            values = _mine(system.spec, traces)
            kernel = stlc.compile(system.spec, backend="numpy", params=values)
            problem = Problem(system.adapter, kernel, system.space, system.loop)
            result = falsify_run(problem, optimizer, budget, seed + r, system.batch)
            done = Round(r, values, result.simulations, result.falsified,
                         float(result.robustness), result.states)
            outcome.rounds.append(done)
            if on_round is not None:
                on_round(done)
            if not result.falsified:
                outcome.converged = True
                break
            assert result.states is not None
            traces += system.traces([result.states])
        outcome.params = _mine(system.spec, traces)
    except NoValue as exc:
        outcome.no_value = str(exc)
    return outcome


# -- the folder ------------------------------------------------------------------------------
def _ours(path: Path) -> bool:
    return path.is_file() and (path.name == MINED or path.name.endswith(".schema.toml")
                               or path.name.startswith(("round_", "initial_")))


def _prepare(out: Path, overwrite: bool) -> None:
    """Refuse a folder holding anything but our own earlier results (those need
    `--overwrite`), before any simulation."""
    hint = "pass another --out, or --overwrite to redo it"
    if out.exists() and not out.is_dir():
        raise UsageError(f"`{out}` is not a folder")
    if not out.exists():
        return
    present = [p for p in out.iterdir() if p.name != f".{MINED}.lock"]
    if not present:
        return
    if not (out / MINED).is_file() or not all(_ours(p) for p in present):
        raise UsageError(f"`{out}` is not empty and holds no `mbrl mine` results "
                         f"(`{MINED}`); {hint}")
    if not overwrite:
        raise UsageError(f"`{out}` already holds `mbrl mine` results (`{MINED}`); {hint}")


_COMMENT = re.compile(r"#[^\n]*")


def _shown(param: Any, value: float, declared: str, dt: float | None) -> str:
    """A mined value as the file writes it where the parameter was: a time in seconds when
    its range was written in seconds (12 digits: exact in the checker's decimal conversion),
    else in steps; a value in radians when its range was an angle."""
    if param.kind == "time":
        if param.seconds:
            return f"{value:.12g}s"
        if dt and re.search(r"\d\s*s\b", declared):
            return f"{value * dt:.12g}s"
        return str(int(value))
    shown = f"{value!r} rad" if re.search(r"\b(deg|rad)\b", declared) else repr(value)
    return f"({shown})" if value < 0 or " " in shown else shown


def spec_text(spec: Any, values: dict[str, float], dt: float | None) -> str | None:
    """The spec's file with each parameter's declaration turned into a comment and its uses
    (whole words outside comments) into its value: a plain spec file that `stlc eval`
    takes. None when the rewritten file does not check."""
    import stlc

    source = spec.source
    if source is None or not source.text:
        return None
    text: str = source.text
    shown: dict[str, str] = {}
    for param in sorted(spec.params, key=lambda p: -p.span.start):
        declared = text[param.span.start:param.span.end]
        shown[param.name] = _shown(param, values[param.name], declared, dt)
        text = (text[:param.span.start] + f"# {declared}, mined: {shown[param.name]}"
                + text[param.span.end:])
    pieces, last = [], 0
    for comment in [*_COMMENT.finditer(text), None]:
        code = text[last:comment.start() if comment else len(text)]
        for name, literal in shown.items():
            code = re.sub(rf"(?<![\w.]){re.escape(name)}(?!\w)", literal, code)
        pieces.append(code + (comment.group() if comment else ""))
        last = comment.end() if comment else len(text)
    rewritten = "".join(pieces)
    try:
        search = (Path(source.path).parent,) if source.path else ()
        program = stlc.check(stlc.parse(rewritten, source.path), search=search)
        program.spec(spec.name)
    except (stlc.StlError, KeyError, ValueError):
        return None
    return rewritten


def _seconds(system: System, values: dict[str, float] | None) -> dict[str, float] | None:
    """Time parameters in seconds too (a discrete-time one is mined in steps)."""
    if values is None:
        return None
    dt = system.adapter.dt
    return {p.name: float(f"{values[p.name] * dt:.12g}") for p in system.spec.params
            if p.kind == "time" and dt and not p.seconds}


def write_results(system: System, outcome: Outcome, out: Path,
                  settings: dict[str, Any]) -> dict[str, Any]:
    """Every file of the folder, `mined.json` last; each published atomically."""
    from mbrl.falsify.command import write_trace_csv
    from mbrl.falsify.run import Problem
    from stlc import publish, publish_text

    problem = Problem(system.adapter, None, system.space, system.loop)  # type: ignore[arg-type]

    def csv(path: Path, states: np.ndarray) -> str:
        publish(path, lambda tmp: write_trace_csv(problem, states, tmp), overwrite=True)
        return path.name

    schema = Path(system.adapter.schema_path)  # beside the round specs, which name it
    publish(out / schema.name, lambda tmp: tmp.write_bytes(schema.read_bytes()),
            overwrite=True)
    initial = [csv(out / f"initial_{k:02d}.csv", s) for k, s in enumerate(outcome.initial)]
    rows = []
    for r in outcome.rounds:
        spec_name = f"round_{r.number:02d}.stl"
        text = spec_text(system.spec, r.params, system.adapter.dt)
        if text is not None:
            publish_text(out / spec_name, text, overwrite=True)
        trace = (csv(out / f"round_{r.number:02d}.csv", r.states)
                 if r.falsified and r.states is not None else None)
        rows.append({"round": r.number, "params": r.params,
                     "params_seconds": _seconds(system, r.params),
                     "simulations": r.simulations, "falsified": r.falsified,
                     "robustness": r.robustness if np.isfinite(r.robustness) else None,
                     "spec": spec_name if text is not None else None,
                     "counterexample": trace})
    report = {"spec_file": settings["spec_file"], "spec": system.spec.name,
              "params": outcome.params, "params_seconds": _seconds(system, outcome.params),
              "converged": outcome.converged, "no_value": outcome.no_value or None,
              "simulations": outcome.simulations,
              "initial_simulations": len(outcome.initial), "initial": initial,
              "rounds": rows, "settings": settings}
    publish_text(out / MINED, json.dumps(report, indent=1) + "\n", overwrite=True)
    return report


def mine_command(args: argparse.Namespace, io: IO[str]) -> int:
    """`mbrl mine`: see the module docstring. Returns the exit code."""
    from mbrl.outputs import claim

    system = build_system(args)
    out: Path = args.out
    _prepare(out, args.overwrite)  # refusals before any simulation
    source = system.spec.source
    settings = {"spec_file": str(Path(source.path).resolve()) if source and source.path
                else args.task, "spec": system.spec.name, "env": system.adapter.env_id,
                "optimizer": args.optimizer,
                "inputs": args.inputs if args.controller is None else None,
                "controller": args.controller, "steps": system.space.steps,
                "dt": system.adapter.dt, "budget": args.budget,
                "rounds": args.rounds, "initial": args.initial, "seed": args.seed,
                "batch": system.batch}

    def on_round(r: Round) -> None:
        if not args.quiet:
            what = (f"falsified after {r.simulations} simulations (robustness "
                    f"{r.robustness:.6g})" if r.falsified
                    else f"not falsified in {r.simulations} simulations")
            io.write(f"round {r.number}: {r.params} -> {what}\n")

    with claim(out / MINED):
        _prepare(out, args.overwrite)
        for path in [p for p in out.iterdir() if _ours(p)] if args.overwrite else []:
            path.unlink()
        if not args.quiet:
            io.write(f"mining `{system.spec.name}` of {settings['spec_file']} on "
                     f"{settings['env']}: {system.space.describe()}; {args.initial} random "
                     f"traces, then up to {args.rounds} rounds of {args.optimizer} with "
                     f"budget {args.budget}\n")
        outcome = mine_loop(system, budget=args.budget, rounds=args.rounds,
                            initial=args.initial, seed=args.seed, optimizer=args.optimizer,
                            on_round=on_round)
        report = write_results(system, outcome, out, settings)
    if outcome.params is None:
        io.write(f"no value holds: {outcome.no_value} -> {out / MINED}\n")
        return 1
    state = "converged" if outcome.converged else f"not converged in {args.rounds} rounds"
    io.write(f"mined {report['params']} ({state}) with {report['simulations']} simulations "
             f"-> {out / MINED}\n")
    return 0


__all__ = ["MINED", "Outcome", "Round", "System", "add_mine_parser", "build_system",
           "mine_command", "mine_loop", "write_results"]
