"""`mbrl reproduce`: every task collect -> train -> evaluate, then one table beside Table I.

What goes in: a list of tasks, which settings (`paper` = each task's `mbrl/configs/<task>.toml`,
the paper's Table I; `cheap` = the cheapest settings the team measured, `CHEAP` below), one or
more training-data scales (`--traj-scale 0.1` = "10x fewer training trajectories"), and the
usual config flags on top of every run (tiny budgets for tests, `--episodes`, `--workers`).
What comes out, under `--out` (default `runs/reproduce`):

    <task>/<setting>[_x<scale>]/   config.toml, dataset.npz, model.pt, eval/, stages.json
    summary.json                   one row per (task, setting, scale) + the paper's Table I rows
    summary.md                     the same as a markdown table, with the command and date

and, with `--write-docs`, that table replaces only the block between `<!-- reproduce:begin -->`
and `<!-- reproduce:end -->` in `docs/results.md` (or `--docs FILE`).

The stages are `mbrl run`'s own (`mbrl.stages.do_collect`, `do_train`, `do_evaluate`), so a row
here is exactly what `mbrl run` would give with the same flags. `stages.json` records each finished
stage's inputs (the config sections it depends on) and wall time; `--resume` skips a stage whose
output exists and whose record matches, and refuses one whose record differs; `--redo STAGE`
redoes that stage and the ones after it (new evaluate settings on the same data and model).
An existing, non-empty out dir is refused unless `--resume`, `--redo` or `--force` (redo
everything) is given.

Episodes run in the local process pool of `mbrl.workers` (`--workers N`), or as Ray tasks
with `--ray-address ADDR` (`local` starts a private Ray instance); each episode depends only on
its seed, so the results are identical whatever runs them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import stat
import time
import typing
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

from mbrl.config import RunConfig, apply_overrides, flag_fields, from_data, load_config, validate
from mbrl.episode import EpisodeResult
from mbrl.extras import MissingExtraError, require
from mbrl.registration import TASKS as RECORDS
from mbrl.registration import TaskRecord, paper_tasks
from mbrl.report import (
    PAPER_LABEL,
    RESULT_HEADINGS,
    paper_cells,
    paper_row,
    result_cells,
    table_row,
)
from mbrl.stages import UsageError, do_collect, do_evaluate, do_train
from mbrl.task import Task
from mbrl.workers import EpisodeJob, EpisodeMapper
from stlc import publish_text
from stlc.cli_parser import doc_page

TASKS: tuple[str, ...] = paper_tasks()  # the paper's order: cartpole ... parking

CHEAP: dict[str, dict[str, dict[str, Any]]] = {
    name: record.cheap for name, record in RECORDS.items() if record.cheap}
"""each task's cheapest measured settings (`TaskRecord.cheap`, cited there), by task"""


def _record(task: str) -> TaskRecord | None:
    return RECORDS.get(task)


SETTINGS = ("paper", "cheap")
RAY_MISSING = str(MissingExtraError("ray", "ray", "`--ray-address`"))
BEGIN, END = "<!-- reproduce:begin -->", "<!-- reproduce:end -->"
DOCS_HEADING = "## All tasks in one table (`mbrl reproduce`)\n\n"


# -- the command line ----------------------------------------------------------------------------
def add_reproduce_parser(sub: Any, add_config_flags: Callable[..., None]) -> None:
    """Register `mbrl reproduce` on the `mbrl` subparsers (called by `mbrl.cli.build_parser`)."""
    help_text = "run every task (collect, train, evaluate) and write the results table"
    p = sub.add_parser("reproduce", help=help_text, description=help_text)
    p.add_argument("--tasks", default=",".join(TASKS),
                   help=f"comma-separated tasks [{','.join(TASKS)}]")
    p.add_argument("--settings", choices=("paper", "cheap", "both"), default="paper",
                   help="paper = Table I (mbrl/configs/TASK.toml); cheap = the cheapest "
                   f"settings measured ({doc_page('results')}); both [paper]")
    p.add_argument("--traj-scale", default="1.0", metavar="S[,S...]",
                   help="multiply every N_traj by S (0.1 = 10x fewer training trajectories); "
                   "several scales give one row each [1.0]")
    p.add_argument("--ray-address", metavar="ADDR",
                   help="run episodes as Ray tasks on this cluster (`local`: a private "
                   "instance); needs `pip install 'stlc[ray]'`")
    p.add_argument("--out", type=Path, default=Path("runs/reproduce"),
                   help="output folder [runs/reproduce]")
    p.add_argument("--resume", action="store_true",
                   help="continue an existing out dir: skip stages already done with the "
                   "same settings")
    p.add_argument("--force", action="store_true",
                   help="redo every stage in an existing out dir, replacing its outputs")
    p.add_argument("--redo", choices=STAGES, metavar="STAGE",
                   help="as --resume, but redo this stage and the ones after it, replacing "
                   "their outputs (e.g. `--redo evaluate` with other evaluate settings keeps "
                   "the data and the model)")
    p.add_argument("--write-docs", action="store_true",
                   help="replace the reproduce block of --docs with the table")
    p.add_argument("--docs", type=Path, default=Path("docs/results.md"),
                   help="markdown file holding the reproduce markers [docs/results.md]")
    p.add_argument("--figures", type=Path, default=None,
                   help="folder for each task's figures (model losses, robustness over the "
                   "episodes) [figures/reproduce beside --docs with --write-docs, else "
                   "OUT/figures]")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_config_flags(p, ("collect", "train", "plan", "evaluate"))


@dataclass(frozen=True)
class Run:
    """One row of the table: a task at one setting and one data scale."""

    task: str
    setting: str
    scale: float
    config: RunConfig
    adapter: Any = field(default=None, compare=False, repr=False)
    """the task's adapter, made once per task by `plan_runs` and shared by its runs (None:
    made when the run is)"""

    def resolved(self) -> Task:
        """The run's task for the stages: the shared adapter, this run's settings and spec."""
        from mbrl.envs import get_adapter

        return Task(self.adapter or get_adapter(self.task), self.config)

    @property
    def name(self) -> str:
        return self.setting if self.scale == 1 else f"{self.setting}_x{self.scale:g}"

    @property
    def label(self) -> str:
        return self.setting if self.scale == 1 else f"{self.setting}, N_traj × {self.scale:g}"


def _parse_scales(text: str) -> list[float]:
    try:
        scales = [float(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise UsageError(f"--traj-scale: expected numbers such as 1.0,0.1, not `{text}`") from None
    if not scales or any(not (math.isfinite(s) and s > 0) for s in scales):
        raise UsageError(f"--traj-scale: scales must be positive, not `{text}`")
    return scales


def _parse_tasks(text: str) -> dict[str, Any]:
    """Each task named once, with its adapter (made once: every run of the task shares it)."""
    from mbrl.envs import get_adapter

    tasks = [t.strip() for t in text.split(",") if t.strip()]
    if not tasks:
        raise UsageError("--tasks: name at least one task")
    # unknown or unavailable tasks fail here, with suggestions
    return {task: get_adapter(task) for task in dict.fromkeys(tasks)}


def plan_runs(args: argparse.Namespace) -> list[Run]:
    """Every (task, setting, scale) with its resolved config; all config errors before any work."""
    settings = SETTINGS if args.settings == "both" else (args.settings,)
    runs = []
    for task, adapter in _parse_tasks(args.tasks).items():
        for setting in settings:
            base = load_config(task)
            if setting == "cheap":
                base = from_data(CHEAP.get(task, {}), f"mbrl.reproduce.CHEAP[{task!r}]", base)
            for scale in _parse_scales(args.traj_scale):
                config = apply_overrides(base, vars(args))
                n_traj = max(1, round(config.collect.n_traj * scale))
                config = replace(config, collect=replace(config.collect, n_traj=n_traj))
                runs.append(Run(task, setting, scale, validate(config), adapter))
    return runs


def command_line(args: argparse.Namespace) -> str:
    """The canonical `mbrl reproduce ...` for these arguments (for summary.md and the docs)."""
    words = ["mbrl", "reproduce", "--tasks", args.tasks, "--settings", args.settings]
    if args.traj_scale != "1.0":
        words += ["--traj-scale", args.traj_scale]
    for _, name, kind, _ in flag_fields():
        value = getattr(args, name, None)
        if value is None:
            continue
        flag = "--" + name.replace("_", "-")
        if kind is bool:
            words.append(flag if value else "--no-" + flag[2:])
        elif typing.get_origin(kind) is list:
            words += [flag, *map(str, value)]
        else:
            words += [flag, str(value)]
    if args.out != Path("runs/reproduce"):
        words += ["--out", str(args.out)]
    if getattr(args, "figures", None) is not None:
        words += ["--figures", str(args.figures)]
    return shlex.join(words)


# -- running -------------------------------------------------------------------------------------
def _stage_keys(config: RunConfig) -> dict[str, dict[str, Any]]:
    """What each stage's output depends on (workers excluded: they never change a result)."""
    d = config.to_dict()
    evaluate = {k: v for k, v in d["evaluate"].items() if k != "workers"}
    collect = {"task": config.task, "collect": d["collect"]}
    train = {**collect, "train": d["train"]}
    return {"collect": collect, "train": train,
            "evaluate": {**train, "plan": d["plan"], "evaluate": evaluate}}


def _load_record(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    try:
        record: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:  # JSON or UTF-8 errors are ValueErrors
        raise UsageError(f"`{path}` is unreadable ({exc}); pass --force to redo the run") from None
    if not isinstance(record, dict) or not all(
            isinstance(v, dict) and isinstance(v.get("seconds", 0), int | float)
            for v in record.values()):
        raise UsageError(f"`{path}` is not a stages record; pass --force to redo the run")
    return record


STAGES = ("collect", "train", "evaluate")


def _outputs(run_dir: Path) -> dict[str, Path]:
    return {"collect": run_dir / "dataset.npz", "train": run_dir / "model.pt",
            "evaluate": run_dir / "eval" / "results.json"}


def stages_to_run(run: Run, run_dir: Path, *, force: bool,
                  redo: str | None = None) -> list[str]:
    """The stages to (re)do: from the first one not done with these settings (or `redo`,
    whichever comes first) to the end. A stage is done when its output exists and
    `stages.json` records it with these settings; the record is written after the output, so
    an output without a record is a leftover of a killed run and is simply redone.

    Raises `UsageError` where one of those would replace an output recorded with other
    settings that neither `--force` nor `--redo` released, so a refused command has changed
    nothing."""
    if force:
        return list(STAGES)
    released = STAGES.index(redo) if redo else len(STAGES)
    record = _load_record(run_dir / "stages.json")
    keys, outputs = _stage_keys(run.config), _outputs(run_dir)
    for i, stage in enumerate(STAGES):
        done = record.get(stage)
        if i < released and outputs[stage].exists() and done \
                and done.get("config") == keys[stage]:
            continue
        for j, later in enumerate(STAGES[i:], i):  # every later stage depends on this one
            made = record.get(later)
            if j < released and outputs[later].exists() and made \
                    and made.get("config") != keys[later]:
                raise UsageError(f"`{outputs[later]}` was made with other settings than this "
                                 f"command's; pass --redo {later} to redo it and what "
                                 "follows, --force to redo everything, or another --out")
        return list(STAGES[i:])
    return []


def run_one(run: Run, run_dir: Path, todo: Sequence[str], *, progress: bool,
            mapper: EpisodeMapper | None, io: IO[str]) -> dict[str, Any]:
    """The `todo` stages (`stages_to_run`) into `run_dir`; the run's summary row."""
    record_path = run_dir / "stages.json"
    record = _load_record(record_path) if todo != list(STAGES) else {}
    keys, outputs = _stage_keys(run.config), _outputs(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    publish_text(run_dir / "config.toml", run.config.to_toml(), overwrite=True)
    task = run.resolved()
    for stage in STAGES:
        if stage not in todo:
            io.write(f"{run.task}/{run.name}: {stage} done before, skipped\n")
            continue
        started = time.perf_counter()
        if stage == "collect":
            do_collect(task, outputs[stage], overwrite=True, progress=progress, io=io)
        elif stage == "train":
            do_train(task, outputs["collect"], outputs[stage], overwrite=True,
                     progress=progress, io=io)
        else:
            do_evaluate(task, outputs["train"], run_dir / "eval", overwrite=True,
                        progress=progress, io=io, mapper=mapper)
        record[stage] = {"config": keys[stage],
                         "seconds": round(time.perf_counter() - started, 2)}
        publish_text(record_path, json.dumps(record, indent=1), overwrite=True)
    report = json.loads(outputs["evaluate"].read_text(encoding="utf-8"))
    row = summary_row(run, report, {s: record[s]["seconds"] for s in STAGES}, run_dir)
    facts = _record(run.task)
    if facts is not None and facts.bound:
        row["bound"] = bound_summary(run, report, io)
    row["floor"] = step_floor(run, outputs["train"], report)
    return row


def step_floor(run: Run, checkpoint: Path, report: dict[str, Any]) -> dict[str, Any] | None:
    """A control step's CPU time against its FLOP floor (`mbrl.floor.floor_ms`, measured now,
    in this process on one torch thread with the CPU clock), or None where the model has no
    `nn.Linear` network or the episodes have no CPU time (a `results.json` from before it was
    recorded).

    The step time is the episodes' CPU seconds over their steps (`EpisodeResult.cpu_seconds`:
    each in the process that ran it, on one thread), so it is the same clock as the floor and
    a loaded box inflates neither much. It covers the whole step (planner, model, env), the
    floor only the rollouts' matrix work."""
    import torch

    from mbrl.floor import floor_ms
    from mbrl.model import load_checkpoint

    cpu_per_step = report["summary"].get("cpu_seconds_per_step")
    if cpu_per_step is None:
        return None
    model, _ = load_checkpoint(checkpoint)
    plan = run.config.plan
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        floor = floor_ms(model, plan.samples, plan.horizon, plan.iterations, clock="cpu")
    except (AttributeError, ValueError):  # no `net` of nn.Linear layers: no floor
        return None
    finally:
        torch.set_num_threads(threads)
    ms = 1e3 * float(cpu_per_step)
    return {"ms_per_step": ms, **floor, "ratio": ms / floor["floor_ms"]}


def bound_summary(run: Run, report: dict[str, Any], io: IO[str]) -> dict[str, Any] | None:
    """Each episode's robustness against its start's proven bound (`mbrl.bounds.against_bound`,
    over the episode's own length), or None without scipy (said on `io`, the row kept)."""
    from mbrl.bounds import STEPS, against_bound

    steps = run.config.evaluate.episode_steps or STEPS
    episodes = [(int(e["seed"]), float(e["robustness"])) for e in report["episodes"]]
    try:
        return against_bound(episodes, steps)
    except MissingExtraError as exc:
        io.write(f"{run.task}/{run.name}: no ρ / bound: {exc}\n")
        return None


def summary_row(run: Run, report: dict[str, Any], seconds: dict[str, float],
                run_dir: Path) -> dict[str, Any]:
    s = report["summary"]
    n = s["episodes"]
    success = s["success"]
    c = run.config
    record = _record(run.task)
    return {
        "task": run.task, "setting": run.setting, "traj_scale": run.scale, "label": run.label,
        "run_dir": str(run_dir),
        "n_traj": c.collect.n_traj, "action_repeat": c.collect.action_repeat,
        "hidden": list(c.train.hidden), "iterations": c.plan.iterations,
        "samples": c.plan.samples, "horizon": c.plan.horizon, "episodes": n,
        "robustness_mean": s["robustness_mean"], "robustness_std": s["robustness_std"],
        "satisfied": s["satisfied"],
        "reward_mean": s["reward_mean"], "reward_std": s["reward_std"],
        "success": success, "success_rate": None if success is None else success / n,
        "crash_rate": (1 - success / n if record is not None and record.crash
                       and success is not None else None),
        "seconds": {**seconds, "total": round(sum(seconds.values()), 2)},
        "seconds_per_episode": s["seconds_per_episode_mean"],
    }


def ray_mapper(address: str) -> EpisodeMapper:
    """Episodes as Ray tasks (one CPU each), yielded in job order. Needs the `ray` extra."""
    ray: Any = require("ray", extra="ray", by="`--ray-address`")
    try:
        ray.init(address=None if address == "local" else address, ignore_reinit_error=True)
    except Exception as exc:  # a cluster that is not there, or a local one that did not start
        where = "a local Ray instance" if address == "local" else f"the Ray cluster at {address}"
        raise UsageError(f"could not start or reach {where}: {exc}") from None
    remote = ray.remote(num_cpus=1)(_ray_episode)

    def mapper(run_job: Callable[[EpisodeJob], EpisodeResult],
               jobs: Sequence[EpisodeJob]) -> Iterator[EpisodeResult]:
        del run_job  # the Ray task calls the same `mbrl.workers.run_job` on the worker
        refs = [remote.remote(job) for job in jobs]  # submit all, then collect in order
        for ref in refs:
            yield ray.get(ref)

    return mapper


def _ray_episode(job: EpisodeJob) -> EpisodeResult:
    import torch

    from mbrl.workers import run_job

    torch.set_num_threads(1)  # one CPU per task, as the local pool's workers
    return run_job(job)


# -- the outputs ---------------------------------------------------------------------------------
HEADINGS = ("task", "run", *RESULT_HEADINGS, "ρ / bound", "ms / step", "/ floor", "crash rate",
            "wall time [s]")


def _floor_cells(row: dict[str, Any]) -> list[str]:
    f = row.get("floor")
    if not f:
        return ["–", "–"]
    return [f"{f['ms_per_step']:.0f}", f"{f['ratio']:.2f}"]


def _bound_cell(row: dict[str, Any]) -> str:
    b = row.get("bound")
    if not b or b["ratio_mean"] is None:
        return "–"
    return f"{b['ratio_mean']:.2f} ({b['satisfied_of_satisfiable']}/{b['satisfiable']} ρ > 0)"


def bound_table(rows: Sequence[dict[str, Any]]) -> str:
    """Per seed, the proven bound and each bounded row's ρ and ρ / bound ("" if none)."""
    bounded = [r for r in rows if r.get("bound")]
    if not bounded:
        return ""
    seeds = list(dict.fromkeys(e["seed"] for r in bounded for e in r["bound"]["per_seed"]))
    lines = []
    for task in dict.fromkeys(r["task"] for r in bounded):
        mine = [r for r in bounded if r["task"] == task]
        b0 = mine[0]["bound"]
        lines += ["", f"{task}: ρ against the proven bound per start (`mbrl.bounds`: the "
                  f"±10 N MILP dual bound over {b0['steps']} steps, {b0['time_limit']:g} s a "
                  "start; ρ / bound is left out where the bound is ≤ 0, an unsatisfiable "
                  "start; the mean is over the others).", "",
                  table_row(["seed", "bound", *(h for r in mine for h in
                                                (f"{r['label']}: ρ", "ρ / bound"))]),
                  "|" + "---:|" * (2 + 2 * len(mine))]
        for seed in seeds:
            cells: list[str] = [str(seed)]
            for i, r in enumerate(mine):
                e = next((e for e in r["bound"]["per_seed"] if e["seed"] == seed), None)
                if i == 0:
                    cells.append("–" if e is None else f"{e['bound']:.4f}")
                cells += ["–", "–"] if e is None else [
                    f"{e['rho']:+.4f}", "–" if e["ratio"] is None else f"{e['ratio']:.2f}"]
            lines.append(table_row(cells))
        lines.append(table_row(["mean", "", *(c for r in mine for c in
                                              ("", _bound_cell(r)))]))
    return "\n".join(lines) + "\n"


def markdown(rows: Sequence[dict[str, Any]], command: str, date: str) -> str:
    """The table: our rows per task, then that task's Table I row (their cells as
    `mbrl evaluate`'s `results.md` writes them: `mbrl.report.result_cells`, `paper_cells`)."""
    lines = [f"Made by `{command}` on {date} (UTC).", "",
             "Rows: `paper` = Table I's settings (`mbrl/configs/TASK.toml`); `cheap` = the "
             "cheapest settings measured in the sections below (`CHEAP` in "
             "`mbrl/reproduce.py`); `N_traj × S` = the same with S times the training "
             "trajectories. ρ > 0 counts episodes whose executed trajectory satisfies the spec; "
             "success is the env's own (ACC: no crash); ρ / bound (CartPole) is the mean over "
             "the satisfiable starts of ρ over the start's proven upper bound (per seed "
             "below the table); ms / step is a control step's CPU time (one thread, the "
             "episodes' mean), / floor its ratio to the FLOP floor measured in the same run "
             "(`mbrl.floor`: the model's FLOPs a step over the measured single-thread sgemm "
             "rate; rows whose model has `nn.Linear` layers); wall time covers collect, train "
             "and evaluate.", "",
             table_row(HEADINGS), "|" + "---|" * len(HEADINGS)]
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    for task in tasks:
        for r in (r for r in rows if r["task"] == task):
            crash = "–" if r["crash_rate"] is None else f"{r['crash_rate']:.0%}"
            lines.append(table_row([task, r["label"], *result_cells(r, r), _bound_cell(r),
                                    *_floor_cells(r), crash, f"{r['seconds']['total']:.0f}"]))
        paper = paper_cells(task)
        if paper is not None:
            lines.append(table_row([task, PAPER_LABEL, *paper, "–", "–", "–", "–", "–"]))
    return "\n".join(lines) + "\n" + bound_table(rows)


def make_figures(rows: Sequence[dict[str, Any]], folder: Path) -> dict[str, list[Path]]:
    """Per task, under `folder/<task>/`: the model loss curves of its rows and the robustness so
    far over the first episodes of each row (`mbrl.plots.report`). Returns the files made."""
    from mbrl.plots import report

    made: dict[str, list[Path]] = {}
    for task in dict.fromkeys(r["task"] for r in rows):
        mine = [r for r in rows if r["task"] == task]
        out = folder / task
        report(task, [(r["label"], [Path(r["run_dir"]) / "eval"]) for r in mine], out)
        made[task] = sorted(out.glob("*.png"))
    return made


def figure_lines(made: dict[str, list[Path]], base: Path) -> str:
    """Markdown links to the figures, relative to `base` (the docs file's folder)."""
    lines = []
    for task, files in made.items():
        links = ", ".join(f"[{f.stem}]({Path(os.path.relpath(f, base)).as_posix()})"
                          for f in files)
        lines.append(f"- {task}: {links}")
    return "Figures (model losses; robustness so far over the first episodes of each row):\n\n" \
        + "\n".join(lines) + "\n"


def replace_block(text: str, block: str, where: str) -> str:
    """`text` with only what lies between the reproduce markers replaced by `block`."""
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise UsageError(f"`{where}` must hold `{BEGIN}` once, followed by `{END}` once")
    head, rest = text.split(BEGIN)
    _, tail = rest.split(END)
    return f"{head}{BEGIN}\n{block}{END}{tail}"


def reproduce_command(args: argparse.Namespace, io: IO[str]) -> int:
    """`mbrl reproduce`: see the module docstring. Returns the exit code (0)."""
    if args.force and (args.resume or args.redo):
        raise UsageError("--force excludes --resume and --redo")
    runs = plan_runs(args)
    if args.write_docs:  # a bad docs file fails now, not after hours of episodes
        replace_block(_read_docs(args.docs), "", str(args.docs))
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise UsageError(f"`{out}` is not a folder")
    if out.exists() and any(out.iterdir()) and not (args.resume or args.force or args.redo):
        raise UsageError(f"`{out}` is not empty; pass --resume to continue it, --force to "
                         "redo it, or another --out")
    # every refusal before any work: a refused command changes nothing
    todo = [stages_to_run(run, out / run.task / run.name, force=args.force, redo=args.redo)
            for run in runs]
    mapper = ray_mapper(args.ray_address) if args.ray_address else None
    rows = [run_one(run, out / run.task / run.name, stages, progress=not args.quiet,
                    mapper=mapper, io=io) for run, stages in zip(runs, todo, strict=True)]
    command = command_line(args)
    date = datetime.now(UTC).strftime("%Y-%m-%d %H:%M")
    summary = {"command": command, "date": date, "rows": rows,
               "paper": {r["task"]: paper_row(r["task"]) for r in rows},
               "cheap": {r["task"]: CHEAP.get(r["task"]) for r in rows
                         if r["setting"] == "cheap"}}
    figures: Path = args.figures or (args.docs.parent / "figures" / "reproduce"
                                     if args.write_docs else out / "figures")
    made = make_figures(rows, figures)
    table = markdown(rows, command, date)
    if made:
        base = args.docs.parent if args.write_docs else out
        table += "\n" + figure_lines(made, base)
    publish_text(out / "summary.md", table, overwrite=True)
    publish_text(out / "summary.json", json.dumps(summary, indent=1), overwrite=True)  # last
    io.write(table)
    if args.write_docs:
        text = replace_block(_read_docs(args.docs), DOCS_HEADING + table, str(args.docs))
        publish_text(args.docs, text, overwrite=True)
        io.write(f"table written into {args.docs}\n")
    io.write(f"summary in {out}/summary.json and summary.md\n")
    return 0


def _read_docs(path: Path) -> str:
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):  # a FIFO would block the command
            raise UsageError(f"cannot read `{path}`: not a regular file")
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"cannot read `{path}`: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise UsageError(f"cannot read `{path}`: not UTF-8 text") from None


__all__ = ["CHEAP", "TASKS", "add_reproduce_parser", "markdown", "plan_runs", "ray_mapper",
           "replace_block", "reproduce_command"]
