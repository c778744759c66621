"""The `mbrl` command line: collect data, train the model, evaluate MPC, or all three.

    mbrl collect  TASK [--out runs/TASK/dataset.npz]
    mbrl train    TASK [--data runs/TASK/dataset.npz] [--out runs/TASK/model.pt]
    mbrl evaluate TASK [--model runs/TASK/model.pt] [--out runs/TASK/eval] [--policy random]
    mbrl run      TASK [--run-dir runs/TASK]
    mbrl reproduce [--tasks T,...] [--settings paper|cheap|both] [--out runs/reproduce]
    mbrl init     ENV_ID --out DIR      (a schema and a spec to start your own task from)
    mbrl falsify  SPEC --out DIR [--runs R --budget N ...]  (search inputs that violate a spec)
    mbrl mine     SPEC --out DIR [--budget N --rounds R ...]  (the tightest values a system meets)

TASK is a shipped task (`cartpole`) or your own `.stl` file (`my_task/pendulum.stl`), whose
`schema` line finds the schema that names the env (docs/own-task.md). Every command reads the
task's config (`mbrl/configs/TASK.toml`, the paper's Table I; `default.toml` for a task without
one), then `--config FILE` on top, then flags (one per config field; `mbrl run --help` lists them
with their documentation). This module is the thin layer: the argument parser, `resolve_config`,
`dispatch` and `main` (errors -> exit codes); the stages themselves are `mbrl.stages` (`mbrl
reproduce` runs the same ones). Each stage has a marker, the file that says it is done
(`dataset.npz`, `model.pt`, `results.json`), published last and atomically (`mbrl.outputs`); an
existing marker is refused unless `--overwrite` is given, files without their marker are leftovers
of an interrupted run and are replaced. `run` resumes an unfinished run directory made with the
same settings (its `config.toml`) and refuses any other non-empty one. The task is resolved once
(`resolve_config` -> `mbrl.task.Task`: one adapter, the spec file read and checked once) and the
stages are handed that object. Every command checks the `mbrl` extra first (`--help` needs none of
it). Exit codes: 0 ok, 1 the spec or schema has errors, 2 usage, I/O or a bad file (a missing or
existing output, a bad dataset, checkpoint or config, a missing extra, a training that diverged),
101 a bug in mbrl.
"""

from __future__ import annotations

import argparse
import sys
import traceback
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING

from mbrl.config import RUN_ONLY, ConfigError, config_sources, flag_fields
from mbrl.planning import POLICIES
from mbrl.stages import UsageError, do_collect, do_evaluate, do_run, do_train
from stlc.cli_parser import HintingParser
from stlc.exitcodes import EXIT_BUG, EXIT_ERRORS, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE

if TYPE_CHECKING:  # an annotation only; the adapters load with the first command that needs one
    from mbrl.task import Task

COMMANDS: dict[str, tuple[str, tuple[str, ...]]] = {
    "collect": ("collect random-controller transitions (Algorithm 1) into a .npz", ("collect",)),
    "train": ("train the dynamics model on a dataset", ("train",)),
    "evaluate": ("run MPC with a trained model for K seeded episodes", ("plan", "evaluate")),
    "run": ("collect, train and evaluate into one run directory",
            ("collect", "train", "plan", "evaluate")),
}


def _default_shown(value: object) -> str:
    """A setting of `default.toml` as `--help` shows it: `(default: 20)`, `(default: on)`."""
    if isinstance(value, bool):
        return " (default: on)" if value else " (default: off)"
    if isinstance(value, list | tuple):
        value = " ".join(map(str, value))
    return f" (default: {value})" if value not in (None, "") else ""


def _add_config_flags(parser: argparse.ArgumentParser, sections: Sequence[str],
                      run: bool = False) -> None:
    """A flag per config field of `sections`; `RUN_ONLY` fields only for `mbrl run` (`run`).
    Each help ends with the value of a task without its own config (`default.toml`)."""
    from mbrl.config import DEFAULT_CONFIG, load_config

    defaults = load_config(DEFAULT_CONFIG)
    groups = {section: parser.add_argument_group(
        f"[{section}] settings", "defaults: mbrl/configs/TASK.toml, then --config; "
        "(default: X) is the value of a task without its own config (default.toml)")
        for section in sections}
    for section, name, kind, doc in flag_fields():
        if section not in sections or (name in RUN_ONLY and not run):
            continue
        group = groups[section]
        flag = "--" + name.replace("_", "-")
        doc = (doc + _default_shown(getattr(getattr(defaults, section), name))).replace(
            "%", "%%")
        if kind is bool:
            group.add_argument(flag, dest=name, action=argparse.BooleanOptionalAction,
                                default=None, help=doc)
        elif typing.get_origin(kind) is list:
            (item,) = typing.get_args(kind)
            group.add_argument(flag, dest=name, type=item, nargs="+", default=None,
                                metavar="N", help=doc)
        else:
            group.add_argument(flag, dest=name, type=kind, default=None,
                                metavar=kind.__name__.upper(), help=doc)


def build_parser() -> argparse.ArgumentParser:
    parser = HintingParser(
        prog="mbrl", description="Model-based RL from STL specs: learned dynamics + MPC.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command, (help_text, sections) in COMMANDS.items():
        p = sub.add_parser(command, help=help_text, description=help_text)
        p.add_argument("task", metavar="TASK",
                       help="a shipped task (cartpole, mountaincar, fetchreach, acc, parking) "
                            "or your own spec file, e.g. my_task/pendulum.stl (its `schema` line "
                            "finds the schema, which names the env)")
        p.add_argument("--config", type=Path, help="TOML file with [collect]/[train]/[plan]/"
                       "[evaluate] sections, applied on top of the task's defaults")
        p.add_argument("--overwrite", action="store_true",
                       help="replace existing outputs instead of refusing")
        p.add_argument("--quiet", action="store_true", help="no progress bars")
        if command == "collect":
            p.add_argument("--out", type=Path, help="dataset file [runs/TASK/dataset.npz]")
        if command == "train":
            p.add_argument("--data", type=Path, help="dataset [runs/TASK/dataset.npz]")
            p.add_argument("--out", type=Path, help="checkpoint [runs/TASK/model.pt]")
        if command == "evaluate":
            p.add_argument("--model", type=Path, help="checkpoint [runs/TASK/model.pt]")
            p.add_argument("--out", type=Path, help="results folder [runs/TASK/eval; "
                           "runs/TASK/eval_random with --policy random]")
            p.add_argument("--policy", choices=POLICIES, default="mpc",
                           help="what drives the episodes: `mpc`, the planner over --model, "
                                "or `random`, uniform random actions on the same seeds (a "
                                "baseline; needs no model)")
        if command == "run":
            p.add_argument("--run-dir", type=Path, help="output folder [runs/TASK]")
        _add_config_flags(p, sections, run=command == "run")
    p = sub.add_parser(
        "init", help="write a schema and a spec to start from for a Gymnasium env",
        description="Write DIR/NAME.schema.toml (the env, its dt, one signal per observation "
        "entry with its source and bounds) and DIR/NAME.stl (a spec that checks, with "
        "examples); rename the signals, write your spec, then `mbrl run DIR/NAME.stl`.")
    p.add_argument("env_id", metavar="ENV_ID",
                   help="a Gymnasium id (`Pendulum-v1`), or `module:Id` as gymnasium.make takes")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="folder for the two files (created; existing files are never replaced)")
    p.add_argument("--name", help="the schema's name [from ENV_ID: `pendulum`]")
    p.add_argument("--env-kwargs", metavar="TOML", default="",
                   help="keyword arguments for gymnasium.make, as a TOML inline table: "
                        "'{ continuous = true }'")
    from mbrl.reproduce import add_reproduce_parser  # `mbrl reproduce`: every task, one table

    add_reproduce_parser(sub, _add_config_flags)
    from mbrl.falsify.command import add_falsify_parser  # `mbrl falsify`: docs/falsification.md

    add_falsify_parser(sub)
    from mbrl.mining import add_mine_parser  # `mbrl mine`: requirement mining on a system

    add_mine_parser(sub)
    return parser


def resolve_config(args: argparse.Namespace, io: IO[str] | None = None) -> Task:
    """The command's task, resolved once (`mbrl.task.Task.resolve`) and handed down to every
    stage: its adapter (unknown tasks and unusable schemas fail here, located), its settings
    (the task's shipped config, or the defaults of a task without one, then `--config`, then
    flags) and its checked spec (a spec that does not check fails before any work); with
    `io`, says which settings it used."""
    from mbrl.task import Task

    task = Task.resolve(args.task, args.config, vars(args))
    if io is not None:
        fields = {name for _, name, _, _ in flag_fields()}
        flags = [f"--{k.replace('_', '-')}" for k, v in vars(args).items()
                 if v is not None and k in fields]
        sources = config_sources(args.task, args.config,
                                 defaults=Task.config_name(task.adapter))
        c = task.config
        io.write(f"settings: {', then '.join(sources)}"
                 + (f", then {' '.join(flags)}" if flags else "") + "\n"
                 f"  n_traj={c.collect.n_traj} hidden={c.train.hidden} horizon={c.plan.horizon} "
                 f"iterations={c.plan.iterations} samples={c.plan.samples} "
                 f"episodes={c.evaluate.episodes} spec={c.plan.spec or '(the only one)'}"
                 + (f" rounds={c.collect.rounds}" if c.collect.rounds > 1 else "") + "\n")
    return task


def do_init(args: argparse.Namespace, io: IO[str]) -> int:
    import tomllib

    from mbrl.scaffold import ScaffoldError, init

    try:
        kwargs = tomllib.loads(f"kwargs = {args.env_kwargs or '{}'}")["kwargs"]
    except tomllib.TOMLDecodeError as exc:
        raise ScaffoldError(f"--env-kwargs must be a TOML inline table such as "
                            f"'{{ continuous = true }}': {exc}") from None
    if not isinstance(kwargs, dict):
        raise ScaffoldError("--env-kwargs must be a TOML inline table such as "
                            "'{ continuous = true }'")
    schema_path, spec_path = init(args.env_id, args.out, name=args.name, env_kwargs=kwargs)
    io.write(f"wrote {schema_path}\nwrote {spec_path}\n"
             f"next: rename the signals in {schema_path.name} into what they mean, write your "
             f"spec in {spec_path.name}, check it with `stlc check {spec_path}`, then "
             f"`mbrl run {spec_path}`\n")
    return EXIT_OK


def dispatch(args: argparse.Namespace, io: IO[str]) -> int:
    from mbrl.extras import MBRL_MODULES, require

    if args.command == "init":
        require("gymnasium", extra="mbrl", by="`mbrl init`")
        return do_init(args, io)

    for module in MBRL_MODULES:  # before any work (and before anything imports them)
        require(module, extra="mbrl", by=f"`mbrl {args.command}`")
    if args.command == "reproduce":
        from mbrl.reproduce import reproduce_command

        return reproduce_command(args, io)
    if args.command == "falsify":
        from mbrl.falsify.command import falsify_command

        return falsify_command(args, io)
    if args.command == "mine":
        from mbrl.mining import mine_command

        return mine_command(args, io)
    task = resolve_config(args, io if args.command == "run" else None)
    progress = not args.quiet
    task_dir = Path("runs") / task.adapter.name
    if args.command == "collect":
        do_collect(task, args.out or task_dir / "dataset.npz", overwrite=args.overwrite,
                   progress=progress, io=io)
    elif args.command == "train":
        do_train(task, args.data or task_dir / "dataset.npz", args.out or task_dir / "model.pt",
                 overwrite=args.overwrite, progress=progress, io=io)
    elif args.command == "evaluate":
        default_out = task_dir / ("eval_random" if args.policy == "random" else "eval")
        do_evaluate(task, args.model or task_dir / "model.pt", args.out or default_out,
                    overwrite=args.overwrite, progress=progress, io=io, policy=args.policy)
    else:
        do_run(task, args.run_dir or task_dir, overwrite=args.overwrite, progress=progress,
               io=io)
    return EXIT_OK


def main(argv: Sequence[str] | None = None, out: IO[str] | None = None,
         err: IO[str] | None = None) -> int:
    from mbrl.data import DatasetError
    from mbrl.envs import UnknownTaskError
    from mbrl.errors import CheckpointError, EnvError, TrainingError
    from mbrl.extras import missing_extra
    from mbrl.scaffold import ScaffoldError
    from mbrl.spec import SpecNotFoundError
    from stlc import OutputError, StlError, render_text, use_colour

    out = out or sys.stdout
    err = err or sys.stderr
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else EXIT_USAGE
    if not args.command:
        parser.print_help(err)
        return EXIT_USAGE
    try:
        return dispatch(args, out)
    except StlError as exc:
        err.write(render_text(exc.diagnostics, exc.sources, colour=use_colour(err)))
        return EXIT_ERRORS
    except (UsageError, ConfigError, DatasetError, CheckpointError, TrainingError, OutputError,
            UnknownTaskError, SpecNotFoundError, ScaffoldError, EnvError) as exc:
        err.write(f"mbrl: error: {exc}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        err.write("mbrl: interrupted\n")
        return EXIT_INTERRUPTED
    except MemoryError:
        err.write("mbrl: error: out of memory; a setting (`hidden`, `samples`, `horizon`, "
                  "`batch_size`) may be too large for this machine\n")
        return EXIT_USAGE
    except OSError as exc:  # the file system said no (permissions, a full disk, ...)
        where = f"`{exc.filename}`: " if exc.filename else ""
        err.write(f"mbrl: error: {where}{exc.strerror or exc}\n")
        return EXIT_USAGE
    except Exception as exc:
        missing = missing_extra(exc, by=f"`mbrl {args.command}`")
        if missing is not None:  # MissingExtraError, or an extra imported deep below
            err.write(f"mbrl: error: {missing}\n")
            return EXIT_USAGE
        # a bug in mbrl: say so, with the trace for the report
        err.write("mbrl: internal error (a bug in mbrl, please report it):\n")
        err.write(traceback.format_exc())
        return EXIT_BUG


def entry() -> None:
    raise SystemExit(main())


if __name__ == "__main__":
    entry()
