"""The stages of a run, in order: collect -> train -> evaluate, and `run` doing all three.

What goes in: the resolved task (`mbrl.task.Task`: its adapter, checked spec and `RunConfig`,
made once by `mbrl.cli.resolve_config`, or once per run by `mbrl.reproduce`) and the paths a
stage reads and writes. No stage resolves the task's name again. What comes out: the stage's
files, its marker published last (`mbrl.outputs`), and one line on `io` saying what was done.

    do_collect(task, out)                -> dataset.npz   (random controller, Algorithm 1)
    do_train(task, data, out)            -> model.pt      (+ model_losses.json, .png)
    do_evaluate(task, model, out)        -> results.json  (+ results.md, trajectories.npz,
                                                           episodes.png, traces/episode_K.csv
                                                           for `stlc eval`; a line per episode)
    do_run(task, run_dir)                -> the three, resuming an unfinished run

Both command lines over them call these same functions: `mbrl collect|train|evaluate|run`
(`mbrl.cli`) and `mbrl reproduce` (`mbrl.reproduce`), so a row of the reproduce table is exactly
what `mbrl run` gives with the same settings. A problem with what the user asked for is a
`UsageError` (exit 2). Heavy modules (torch, gymnasium) are imported inside the stages, on
first use.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:  # an annotation only: the task (and its adapter) is made by the caller
    from mbrl.episode import EpisodeResult
    from mbrl.task import Task


class UsageError(Exception):
    """A problem with what the user asked for (exit 2)."""


# Each stage has one marker, the file whose presence means "done": dataset.npz (collect),
# model.pt (train), eval/results.json (evaluate). It is published last (`mbrl.outputs`), so a
# kill never leaves a marker beside missing or half-written files; files without their marker
# are leftovers of an unfinished run and are replaced, not refused.
def _refuse_existing(marker: Path, overwrite: bool, hint: str = "pass --overwrite to replace "
                     "it") -> None:
    """Fail before any work when the marker exists (and at publication, in a race)."""
    from stlc import clear_dead_reservation, refuse_special

    refuse_special(marker)
    clear_dead_reservation(marker)
    if marker.exists() and not overwrite:
        raise UsageError(f"`{marker}` already exists; {hint}")


def do_collect(task: Task, out: Path, *, overwrite: bool, progress: bool,
               io: IO[str]) -> Path:
    from mbrl.data import collect, save_dataset

    _refuse_existing(out, overwrite)
    c = task.config.collect
    dataset = collect(task.adapter, c.n_traj, c.collect_seed,
                      action_repeat=c.action_repeat, max_steps=c.max_steps or None,
                      progress=progress)
    save_dataset(dataset, out, overwrite=overwrite)  # no-clobber: one of two racers wins
    io.write(f"collected {len(dataset)} transitions from {c.n_traj} trajectories "
             f"in {dataset.metadata['collect_seconds']:.1f} s -> {out}\n")
    return out


def _json_writer(data: Any) -> Callable[[Path], object]:
    return _text_writer(json.dumps(data, indent=1))


def _text_writer(text: str) -> Callable[[Path], object]:
    return lambda tmp: tmp.write_text(text, encoding="utf-8")


def do_train(task: Task, data: Path, out: Path, *, overwrite: bool, progress: bool,
             io: IO[str]) -> Path:
    from mbrl.data import load_dataset
    from mbrl.errors import TrainingError
    from mbrl.model import checkpoint_writer, train_model
    from mbrl.outputs import publish_stage
    from mbrl.plots import draw_losses, write_png

    _refuse_existing(out, overwrite)
    config, adapter = task.config, task.adapter
    dataset = load_dataset(data, adapter)
    try:
        result = train_model(dataset, config.train, model_action=adapter.model_action,
                             model_inputs=list(adapter.model_inputs),
                             model_targets=list(adapter.model_targets), progress=progress)
    except TrainingError as exc:
        raise TrainingError(f"`{data}`: {exc}") from None
    history = result.history()
    meta = {"task": adapter.name, "dataset": str(data), "transitions": len(dataset),
            "n_traj": dataset.metadata.get("n_traj"),
            "action_repeat": dataset.metadata.get("action_repeat"),
            "train": asdict(config.train), "state_labels": list(adapter.state_labels),
            "best_epoch": result.best_epoch,
            "best_val_loss": result.val_loss[result.best_epoch], "val_rmse": result.val_rmse}
    publish_stage(
        out, checkpoint_writer(result.model, meta),
        [(out.with_name(out.stem + "_losses.json"), _json_writer(history)),
         (out.with_name(out.stem + "_losses.png"),
          lambda tmp: write_png(draw_losses([(config.task, history)],
                                            f"{config.task}: dynamics model loss"), tmp))],
        overwrite=overwrite)
    io.write(f"trained {len(result.val_loss)} epochs (best {result.best_epoch + 1}, val MSE "
             f"{result.val_loss[result.best_epoch]:.2e}) in {result.seconds:.1f} s -> {out}\n")
    return out


def do_evaluate(task: Task, model: Path, out: Path, *, overwrite: bool, progress: bool,
                io: IO[str], mapper: Any = None, policy: str = "mpc") -> dict[str, Any]:
    """Evaluate the MPC planner over `model` (`policy="mpc"`), or the uniform random
    baseline on the same seeds (`policy="random"`: no model read), into `out`."""
    from mbrl.evaluate import evaluate
    from mbrl.outputs import publish_stage
    from mbrl.plots import draw_episodes, write_png
    from mbrl.report import (
        TRACES,
        markdown_table,
        results_json,
        trace_csv,
        trace_name,
        write_trajectories,
    )

    results_path = out / "results.json"
    _refuse_existing(results_path, overwrite, "pass --overwrite or another --out")
    config, adapter = task.config, task.adapter
    kernel = task.kernel  # for the figure
    meta = {} if policy == "random" else _checked_model(task, model)
    e = config.evaluate
    io.write(f"evaluating {e.episodes} episode{'s' if e.episodes != 1 else ''} of "
             f"{'the random policy' if policy == 'random' else 'MPC'} "
             f"(a line as each one ends)\n")
    io.flush()
    started = time.perf_counter()
    results = evaluate(config.task, model, config.plan, episodes=e.episodes,
                       eval_seed=e.eval_seed, workers=e.workers, max_steps=e.episode_steps,
                       progress=progress, mapper=mapper, spec=task.spec, adapter=adapter,
                       on_episode=episode_logger(e.episodes, io), policy=policy)
    report = results_json(config.task, config.to_dict(), results)
    report["policy"] = policy
    report["model"] = None if policy == "random" else {
        "path": str(model), "n_traj": meta.get("n_traj"),
        "action_repeat": meta.get("action_repeat"), "val_rmse": meta.get("val_rmse")}
    report["wall_seconds"] = round(time.perf_counter() - started, 2)
    cfg: dict[str, Any] = {"n_traj": meta.get("n_traj"), "iterations": config.plan.iterations,
                           "samples": config.plan.samples, "horizon": config.plan.horizon}
    if policy == "random":  # no model, no search
        cfg = dict.fromkeys(cfg, "–")
    label = "random" if policy == "random" else "ours"
    table = markdown_table([(label, cfg, report["summary"])], config.task)
    markdown = f"# {config.task}\n\n{table}"
    traces = [(out / TRACES / trace_name(k), r) for k, r in enumerate(results)]
    traces_out = [(path, _text_writer(trace_csv(adapter, r, k, path, task.spec)))
                  for k, (path, r) in enumerate(traces)]
    _remove_stale_traces(out / TRACES, len(results))
    publish_stage(
        results_path, _json_writer(report),
        [*traces_out,
         (out / "results.md", lambda tmp: tmp.write_text(markdown, encoding="utf-8")),
         (out / "trajectories.npz", lambda tmp: write_trajectories(results, tmp)),
         (out / "episodes.png",
          lambda tmp: write_png(draw_episodes(adapter, kernel, [r.states for r in results],
                                              labels=[f"seed {r.seed}" for r in results]), tmp))],
        overwrite=overwrite, hint="pass --overwrite or another --out")
    io.write(table)
    return report


def episode_line(k: int, episodes: int, result: EpisodeResult) -> str:
    """What `mbrl evaluate` prints as episode `k` (0-based) of `episodes` finishes."""
    verdict = "satisfied" if result.satisfied else "violated"
    if result.robustness > 0 and not result.satisfied:
        verdict = "violated: the env ended it early as a failure"
    success = "" if result.success is None else \
        f", success {'yes' if result.success else 'no'}"
    early = " (ended early)" if result.terminated else ""
    return (f"episode {k + 1}/{episodes} (seed {result.seed}): ρ = {result.robustness:.4g} "
            f"({verdict}), {result.steps} steps{early}{success}, {result.seconds:.1f} s\n")


def episode_logger(episodes: int, io: IO[str]) -> Callable[[int, EpisodeResult], None]:
    """An `on_episode` for `mbrl.evaluate.evaluate`: one line on `io` per finished episode,
    flushed at once, so a long evaluation shows it is alive where no bar is drawn."""
    def log(k: int, result: EpisodeResult) -> None:
        io.write(episode_line(k, episodes, result))
        io.flush()

    return log


def _remove_stale_traces(folder: Path, episodes: int) -> None:
    """Episode trace files of an earlier evaluation with more episodes: never beside the new
    ones (only our own `episode_<k>.csv` names, k >= `episodes`, are removed)."""
    import re

    if not folder.is_dir():
        return
    for path in folder.iterdir():
        m = re.fullmatch(r"episode_(\d+)\.csv", path.name)
        if m and int(m[1]) >= episodes and path.is_file() and not path.is_symlink():
            path.unlink()


def _checked_model(task: Task, model: Path) -> dict[str, Any]:
    """The checkpoint's metadata, after checking it is a model of this task's sizes."""
    from mbrl.errors import CheckpointError
    from mbrl.model import load_checkpoint

    config, adapter = task.config, task.adapter
    if not model.exists():
        raise UsageError(f"no model at `{model}`; run `mbrl train {config.task}` first")
    dynamics, meta = load_checkpoint(model)
    if meta.get("task") != adapter.name:
        raise UsageError(f"`{model}` is a model of task `{meta.get('task')}`, "
                         f"not `{adapter.name}`")
    if (dynamics.state_dim, dynamics.action_dim) != (adapter.state_dim, adapter.action_dim):
        raise CheckpointError(f"`{model}`: a model of {dynamics.state_dim} state and "
                              f"{dynamics.action_dim} action entries, but task `{config.task}` "
                              f"has {adapter.state_dim} and {adapter.action_dim}")
    return dict(meta)


RUN_MARKERS = ("eval/results.json", "model.pt", "dataset.npz")
"""the stage markers of a run directory of one round, last stage first (the order they are
retired in)"""

ONPOLICY_SEED_OFFSET = 1_000_000
"""round r's on-policy episodes are reset with eval_seed + ONPOLICY_SEED_OFFSET * (r - 1) + k:
never an evaluation episode's seed"""


def run_plan(config: Any) -> list[tuple[str, str]]:
    """`(stage, marker)` of a run directory, in order (markers relative to it).

    One round (the paper): collect -> `dataset.npz`, train -> `model.pt`, evaluate ->
    `eval/results.json`. With `collect.rounds` = K > 1, round 1's model is
    `round_1/model.pt`, and each round r >= 2 adds `rollout r` (the MPC of round r - 1's model
    on `onpolicy_episodes` episodes: `round_r/episodes/`), `extend r` (the data so far plus
    those transitions: `round_r/dataset.npz`) and `train r` (round K's is `model.pt`)."""
    rounds = config.collect.rounds
    plan = [("collect", "dataset.npz")]
    for r in range(1, rounds + 1):
        if r >= 2:
            plan += [(f"rollout {r}", f"round_{r}/episodes/results.json"),
                     (f"extend {r}", f"round_{r}/dataset.npz")]
        name = "train" if rounds == 1 else f"train {r}"
        plan.append((name, "model.pt" if r == rounds else f"round_{r}/model.pt"))
    return [*plan, ("evaluate", "eval/results.json")]


def _run_stages(run_dir: Path, task: Task, overwrite: bool) -> list[str]:
    """The stages `mbrl run` does in `run_dir`: all of them in a new (or empty) folder or with
    --overwrite; in the folder of an unfinished run with the same settings, those whose marker
    is missing (a killed run is resumed). Anything else is refused before any work."""
    from stlc import clear_dead_reservation

    config_file = run_dir / "config.toml"
    plan = run_plan(task.config)
    stages = [stage for stage, _ in plan]
    if run_dir.exists() and not run_dir.is_dir():
        raise UsageError(f"run directory `{run_dir}` is not a folder")
    if overwrite or not run_dir.exists() or not any(run_dir.iterdir()):
        return stages
    hint = "pass another --run-dir, or --overwrite to redo it"
    for name in RUN_MARKERS:  # a killed writer's empty reservation is no marker
        clear_dead_reservation(run_dir / name)
    if (run_dir / "eval" / "results.json").exists():
        raise UsageError(f"run directory `{run_dir}` is not empty: it holds a finished run; "
                         + hint)
    try:
        same = config_file.read_text(encoding="utf-8") == task.config.to_toml()
    except (OSError, UnicodeDecodeError):
        raise UsageError(f"run directory `{run_dir}` is not empty and holds no mbrl run "
                         f"(`config.toml`); {hint}") from None
    if not same:
        raise UsageError(f"run directory `{run_dir}` is not empty: it holds an unfinished run "
                         f"with other settings (`{config_file}`); {hint}")
    markers = [run_dir / marker for _, marker in plan]
    first = next(i for i, marker in enumerate(markers) if not marker.exists())
    later = [m for m in markers[first + 1:] if m.exists()]
    if later:  # markers are written in stage order: someone removed an earlier one
        raise UsageError(f"`{later[0]}` exists but `{markers[first]}` does not, so it cannot "
                         f"be trusted; {hint}")
    return stages[first:]


def _onpolicy_task(task: Task, r: int) -> Task:
    """The task whose evaluation is round r's on-policy episodes."""
    from dataclasses import replace

    from mbrl.task import Task as TaskClass

    config = task.config
    episodes = replace(config.evaluate, episodes=config.collect.onpolicy_episodes,
                       eval_seed=config.evaluate.eval_seed + ONPOLICY_SEED_OFFSET * (r - 1))
    return TaskClass(task.adapter, replace(config, evaluate=episodes), task.spec)


def _do_stage(task: Task, run_dir: Path, plan: dict[str, Path], stage: str, *,
              overwrite: bool, progress: bool, io: IO[str]) -> None:
    """One stage of `run_plan` (not `evaluate`)."""
    from mbrl.data import add_episodes, load_dataset, save_dataset

    kind, _, number = stage.partition(" ")
    r = int(number or 1)
    data = plan["collect"] if r == 1 else plan[f"extend {r}"]
    if kind == "collect":
        do_collect(task, data, overwrite=overwrite, progress=progress, io=io)
    elif kind == "train":
        do_train(task, data, plan[stage], overwrite=overwrite, progress=progress, io=io)
    elif kind == "rollout":
        previous = plan["train 1" if r == 2 else f"train {r - 1}"]
        io.write(f"round {r}: {task.config.collect.onpolicy_episodes} on-policy episodes with "
                 f"`{previous}`\n")
        do_evaluate(_onpolicy_task(task, r), previous, plan[stage].parent,
                    overwrite=overwrite, progress=progress, io=io)
    else:  # extend
        before = load_dataset(plan["collect"] if r == 2 else plan[f"extend {r - 1}"],
                              task.adapter)
        grown = add_episodes(before, plan[f"rollout {r}"].with_name("trajectories.npz"),
                             task.config.collect.onpolicy_repeat)
        save_dataset(grown, data, overwrite=overwrite)
        io.write(f"round {r}: {len(before)} + {len(grown) - len(before)} on-policy "
                 f"transitions -> {data}\n")


def do_run(task: Task, run_dir: Path, *, overwrite: bool, progress: bool,
           io: IO[str]) -> None:
    from stlc import publish_text, refuse_special

    todo = _run_stages(run_dir, task, overwrite)
    plan = {stage: run_dir / marker for stage, marker in run_plan(task.config)}
    if overwrite:  # later stages first: no marker may outlive what it was made from
        markers = list(reversed(plan.values()))
        for marker in markers:
            refuse_special(marker)  # --overwrite replaces regular files only: check them all
        for marker in markers:
            marker.unlink(missing_ok=True)
    publish_text(run_dir / "config.toml", task.config.to_toml(), overwrite=True)
    for stage in [s for s in plan if s != "evaluate" and s not in todo]:
        io.write(f"{stage}: done before with these settings, kept {plan[stage]}\n")
    for stage in [s for s in todo if s != "evaluate"]:
        _do_stage(task, run_dir, plan, stage, overwrite=overwrite, progress=progress, io=io)
    do_evaluate(task, run_dir / "model.pt", run_dir / "eval", overwrite=overwrite,
                progress=progress, io=io)
    io.write(f"results in {run_dir}/\n")


__all__ = ["ONPOLICY_SEED_OFFSET", "RUN_MARKERS", "UsageError", "do_collect", "do_evaluate",
           "do_run", "do_train", "run_plan"]
