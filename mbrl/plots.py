"""Figures: model loss curves and closed-loop episodes (matplotlib, written to files, no display).

What goes in: a training history (`TrainResult.history()` / `losses.json`), or evaluation
episodes with the task adapter and its numpy kernel.
What comes out: PNG files. `plot_losses` is the paper's loss figure (train and validation MSE
per epoch, log scale, one or more runs); `plot_episodes` draws every schema signal over time,
with the thresholds the spec's predicates compare it with (`stlc.signal_thresholds`, as
`stlc plot` draws them) and a legend naming each episode, and the robustness of the executed
trajectory so far (kernel at t = 0 on each prefix). Each file is
published atomically (`stlc.files.publish`): a kill never leaves half a PNG. `draw_losses` /
`draw_episodes` return the figure and `write_png` writes one to an exact path, for callers that
publish several files together (`mbrl.outputs.publish_stage`).
"""

from __future__ import annotations

import contextlib
import sys
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stlc import publish, signal_thresholds


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")  # files only: never needs a display
    import matplotlib.pyplot as plt

    return plt


@contextlib.contextmanager
def _user_text() -> Iterator[None]:
    """Laying out text a user wrote (a schema's units): a glyph the font lacks is drawn as a
    box, not warned about on standard error with matplotlib's paths."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"Glyph \d+ .*missing from", category=UserWarning)
        yield


def write_png(fig: Any, path: str | Path) -> None:
    """Write `fig` as PNG to exactly `path` (no suffix added), then free it."""
    try:
        with _user_text():
            fig.savefig(path, format="png")
    finally:
        _pyplot().close(fig)


def _publish_png(fig: Any, path: str | Path, overwrite: bool) -> Path:
    try:
        return publish(Path(path), lambda tmp: write_png(fig, tmp), overwrite=overwrite)
    finally:
        _pyplot().close(fig)


def plot_losses(histories: Sequence[tuple[str, dict[str, Any]]], path: str | Path,
                title: str = "dynamics model loss", *, overwrite: bool = True) -> Path:
    """`histories` = (label, {"train_loss": [...], "val_loss": [...], "best_epoch": k})."""
    return _publish_png(draw_losses(histories, title), path, overwrite)


def draw_losses(histories: Sequence[tuple[str, dict[str, Any]]],
                title: str = "dynamics model loss") -> Any:
    """The loss figure of `plot_losses` (a matplotlib Figure)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5, 3.4), dpi=120)
    for i, (label, h) in enumerate(histories):
        colour = f"C{i}"
        epochs = np.arange(1, len(h["train_loss"]) + 1)
        ax.plot(epochs, h["train_loss"], color=colour, lw=1.2, label=f"{label} train")
        ax.plot(epochs, h["val_loss"], color=colour, lw=1.2, ls="--", label=f"{label} val")
        best = h.get("best_epoch")
        if best is not None and 0 <= best < len(epochs):
            ax.plot(best + 1, h["val_loss"][best], "o", color=colour, ms=4)
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE (normalised delta)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def robustness_so_far(kernel: Any, signals: np.ndarray) -> np.ndarray:
    """`kernel` at t = 0 on every prefix `signals[:t+1]`, `(T,)`."""
    return np.array([float(kernel(signals[: t + 1])) for t in range(len(signals))])


def plot_episodes(adapter: Any, kernel: Any, episodes: Sequence[np.ndarray], path: str | Path,
                  title: str = "", max_episodes: int = 5, *, overwrite: bool = True,
                  labels: Sequence[str] | None = None) -> Path:
    """Signals over time and robustness so far for the first `max_episodes` trajectories."""
    return _publish_png(draw_episodes(adapter, kernel, episodes, title, max_episodes, labels),
                        path, overwrite)


def draw_episodes(adapter: Any, kernel: Any, episodes: Sequence[np.ndarray], title: str = "",
                  max_episodes: int = 5, labels: Sequence[str] | None = None) -> Any:
    """The episode figure of `plot_episodes` (a matplotlib Figure): each signal's panel with
    the thresholds the spec's predicates compare it with (`stlc.signal_thresholds`: dotted
    lines, the band of `abs(x) < c` shaded, each predicate written beside its level), and a
    legend naming each episode (`labels[k]`, e.g. its seed; else `episode k + 1`)."""
    plt = _pyplot()
    names = list(adapter.schema.names)
    shown = names[:6]
    n = len(shown) + 1
    fig, axes = plt.subplots(n, 1, figsize=(6, 1.5 * n + 0.6), dpi=110, sharex=True)
    dt = adapter.dt or 1.0
    for k, states in enumerate(episodes[:max_episodes]):
        sig = adapter.signals(np.asarray(states, dtype=np.float64))
        t = np.arange(len(sig)) * dt
        label = labels[k] if labels is not None and k < len(labels) else f"episode {k + 1}"
        for ax, name in zip(axes[:-1], shown, strict=False):
            ax.plot(t, sig[:, names.index(name)], color=f"C{k}", lw=1, label=label)
        axes[-1].plot(t, robustness_so_far(kernel, sig), color=f"C{k}", lw=1, label=label)
    spec = getattr(kernel, "spec", None)  # the checked spec the kernel scores
    levels = signal_thresholds(spec) if spec is not None else {}
    for ax, name in zip(axes[:-1], shown, strict=False):
        unit = adapter.schema[name].unit
        # a unit is the user's text: `$` in it is a dollar, not matplotlib's maths
        ax.set_ylabel(f"{name}" + (f" [{unit}]" if unit else ""), fontsize=8, parse_math=False)
        ax.grid(alpha=0.3)
        _draw_thresholds(ax, levels.get(name, []))
    axes[-1].axhline(0, color="k", lw=0.8)
    axes[-1].set_ylabel("ρ so far", fontsize=8)
    axes[-1].set_xlabel("time [s]" if adapter.dt else "step")
    axes[-1].grid(alpha=0.3)
    if episodes:
        axes[0].legend(fontsize=7, loc="best", framealpha=0.8)
    fig.suptitle(title or f"{adapter.name}: closed-loop episodes", fontsize=10)
    with _user_text():
        fig.tight_layout()
    return fig


def _draw_thresholds(ax: Any, levels: Sequence[tuple[float, str]]) -> None:
    """Each level a dotted line; a predicate with two levels (`abs(x) < c`) its band shaded;
    each predicate written once, inside the axis below its highest level."""
    by_predicate: dict[str, list[float]] = {}
    for level, predicate in levels:
        ax.axhline(level, color="0.35", ls=":", lw=1.0)
        by_predicate.setdefault(predicate, []).append(level)
    for predicate, values in by_predicate.items():
        if len(values) == 2:
            ax.axhspan(min(values), max(values), color="0.5", alpha=0.08, lw=0)
        ax.annotate(predicate, (1.0, max(values)), xycoords=("axes fraction", "data"),
                    xytext=(-4, -2), textcoords="offset points", ha="right", va="top",
                    fontsize=7, color="0.25")


def report(task: str, runs: Sequence[tuple[str, Sequence[Path]]], out: Path) -> str:
    """A results table for `runs` (label, eval folders) and their figures under `out`.

    Each eval folder is what `mbrl evaluate --out` wrote; its model's loss history is read from
    the checkpoint's `<stem>_losses.json` beside the model. Returns the markdown table.
    """
    import json

    from mbrl.data import read_episodes
    from mbrl.envs import get_adapter
    from mbrl.evaluate import compile_kernel
    from mbrl.report import markdown_table, summarise_rows

    adapter = get_adapter(task)
    kernels: dict[str, Any] = {}  # one per spec the runs optimised (a task file may hold several)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    histories: dict[str, tuple[str, dict[str, Any]]] = {}
    for label, folders in runs:
        # several folders under one label are pooled (the same settings on more seeds)
        parts = [json.loads((f / "results.json").read_text()) for f in folders]
        data = parts[0]
        plan = data["config"]["plan"]
        cfg = {"n_traj": data["model"]["n_traj"], "iterations": plan["iterations"],
               "samples": plan["samples"], "horizon": plan["horizon"]} \
            if data.get("model") is not None else dict.fromkeys(
                ("n_traj", "iterations", "samples", "horizon"), "–")  # --policy random
        for other in parts[1:]:
            o_plan = other["config"]["plan"]
            if (other.get("policy", "mpc") != data.get("policy", "mpc")
                    or (data.get("model") is not None
                        and ({k: o_plan[k] for k in ("iterations", "samples", "horizon")}
                             != {k: cfg[k] for k in ("iterations", "samples", "horizon")}
                             or other["model"]["path"] != data["model"]["path"]))):
                raise ValueError(f"`{label}`: pooled folders differ in model or plan settings")
        rows.append((label, cfg, summarise_rows([e for p in parts for e in p["episodes"]])))
        model = Path(data["model"]["path"]) if data.get("model") else None  # None: random
        losses = model.with_name(model.stem + "_losses.json") if model is not None else None
        if model is not None and losses is not None and losses.is_file() \
                and str(losses) not in histories:
            from mbrl.model import load_checkpoint

            meta = load_checkpoint(model)[1] if model.is_file() else {}
            name = f"N_traj={cfg['n_traj']}"
            if (meta.get("action_repeat") or 1) > 1:
                name += f", repeat {meta['action_repeat']}"
            if "train" in meta:
                name += ", " + "×".join(str(h) for h in meta["train"]["hidden"])
            histories[str(losses)] = (name, json.loads(losses.read_text()))
        episodes = []
        seeds = []
        for folder, part in zip(folders, parts, strict=True):
            stored = read_episodes(folder / "trajectories.npz", adapter.state_dim)
            if len(stored) != part["summary"]["episodes"]:
                raise ValueError(f"`{folder / 'trajectories.npz'}` holds {len(stored)} "
                                 f"episodes, `results.json` {part['summary']['episodes']}")
            episodes += [states for states, _ in stored]
            seeds += [f"seed {e['seed']}" for e in part["episodes"]]
        slug = "".join(c if c.isascii() and c.isalnum() else "_" for c in label).strip("_")
        spec = str(data["config"]["plan"].get("spec", ""))
        if spec not in kernels:
            kernels[spec] = compile_kernel(adapter, spec)
        plot_episodes(adapter, kernels[spec], episodes, out / f"episodes_{slug}.png",
                      title=f"{task}: {label}", labels=seeds)
    if histories:
        plot_losses(list(histories.values()), out / "losses.png",
                    title=f"{task}: dynamics model loss")
    return markdown_table(rows, task)


def main(argv: Sequence[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m mbrl.plots",
        description="results table and figures for evaluation folders of one task")
    parser.add_argument("task")
    parser.add_argument("runs", nargs="+", metavar="LABEL=EVAL_DIR[,EVAL_DIR...]",
                        help="one table row per label; several folders are pooled")
    parser.add_argument("--out", type=Path, required=True, help="figure folder")
    args = parser.parse_args(argv)
    pairs = []
    for item in args.runs:
        label, sep, folder = item.rpartition("=")  # labels may hold "=", paths rarely do
        if not sep:
            parser.error(f"expected LABEL=EVAL_DIR, not {item!r}")
        pairs.append((label, [Path(f) for f in folder.split(",")]))
    from mbrl.data import DatasetError
    from mbrl.envs import UnknownTaskError
    from mbrl.errors import CheckpointError
    from mbrl.extras import missing_extra, require
    from stlc import OutputError

    try:
        require("matplotlib", extra="mbrl", by="`python -m mbrl.plots`")  # before any work
        print(report(args.task, pairs, args.out), end="")
    except (OSError, ValueError, KeyError, TypeError, UnknownTaskError, CheckpointError,
            OutputError, DatasetError) as exc:  # a folder that is not what `mbrl evaluate` wrote
        why = f"missing {exc}" if isinstance(exc, KeyError) else str(exc)
        print(f"mbrl.plots: error: {why}", file=sys.stderr)
        return 2
    except ImportError as exc:
        missing = missing_extra(exc, by="`python -m mbrl.plots`")
        if missing is None:
            raise
        print(f"mbrl.plots: error: {missing}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
