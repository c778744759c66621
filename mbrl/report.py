"""The report of an evaluation: episode rows -> summary, JSON, markdown, trajectory files.

What goes in: `EpisodeResult`s (`mbrl.episode`) or their rows (`EpisodeResult.row()`, also
`results.json`'s `episodes`). What comes out: the summary (mean ± std of robustness, reward and
wall time; satisfaction and success counts), `results.json`'s record, the markdown table with
the paper's Table I row beside ours, `trajectories.npz`, and each episode as a trace file
`stlc eval` reads (`trace_csv`: the signals, not the raw states).

One number formatter (`number`) and one way to write a Table I row (`result_cells`,
`paper_cells`) serve both tables: `mbrl evaluate`'s `results.md` (`markdown_table`) and
`mbrl reproduce`'s `summary.md` (`mbrl.reproduce.markdown`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mbrl.episode import EpisodeResult
from mbrl.registration import TASKS


def paper_row(task: str) -> dict[str, Any] | None:
    """The paper's Table I row of `task` (its record's, `mbrl.registration`), as `results.json`
    records it; None for a task the paper does not have."""
    record = TASKS.get(task)
    return None if record is None or record.paper is None else record.paper.as_dict()


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    arr = np.asarray(values, dtype=np.float64)
    return float(arr.mean()), float(arr.std()) if len(arr) > 1 else 0.0


def summarise(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    return summarise_rows([r.row() for r in results])


def summarise_rows(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The summary of episode rows (`EpisodeResult.row()`, or `results.json`'s `episodes`)."""
    rho = _mean_std([r["robustness"] for r in rows])
    reward = _mean_std([r["reward"] for r in rows])
    seconds = _mean_std([r["seconds"] for r in rows])
    successes = [r["success"] for r in rows if r["success"] is not None]
    steps = sum(r["steps"] for r in rows)
    return {
        "episodes": len(rows),
        "robustness_mean": rho[0], "robustness_std": rho[1],
        "robustness_min": float(min(r["robustness"] for r in rows)),
        "satisfied": sum(bool(r.get("satisfied", r["robustness"] > 0)) for r in rows),
        "terminated": sum(bool(r.get("terminated")) for r in rows),
        "reward_mean": reward[0], "reward_std": reward[1],
        "reward_min": float(min(r["reward"] for r in rows)),
        "success": sum(bool(s) for s in successes) if successes else None,
        "seconds_per_episode_mean": seconds[0], "seconds_per_episode_std": seconds[1],
        "seconds_per_step": sum(r["seconds"] for r in rows) / max(steps, 1),
        # None where an episode has no CPU time (a results.json written before it was recorded)
        "cpu_seconds_per_step": None if any("cpu_seconds" not in r for r in rows)
        else sum(r["cpu_seconds"] for r in rows) / max(steps, 1),
    }


def number(x: float) -> str:
    """A result in a table: three significant digits, or powers of ten far from 1."""
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    return f"{x:.3g}" if 1e-3 <= abs(x) < 1e4 else f"{x:.2e}"


PAPER_LABEL = "paper (Table I, 30 runs)"
RESULT_HEADINGS = ("N_traj", "N_iter", "N_samples", "H", "robustness ρ", "ρ > 0",
                   "vanilla reward", "success")
"""the columns every results table shares, in this order (`result_cells`, `paper_cells`)"""


def result_cells(cfg: dict[str, Any], s: dict[str, Any]) -> list[str]:
    """Our row's `RESULT_HEADINGS` cells: `cfg` has n_traj/iterations/samples/horizon, `s` is a
    summary (`summarise`; a `mbrl reproduce` row has both)."""
    n = s["episodes"]
    return [f"{cfg['n_traj']}", f"{cfg['iterations']}", f"{cfg['samples']}", f"{cfg['horizon']}",
            f"{number(s['robustness_mean'])} ± {number(s['robustness_std'])}",
            f"{s['satisfied']}/{n}", f"{number(s['reward_mean'])} ± {number(s['reward_std'])}",
            "–" if s["success"] is None else f"{s['success']}/{n}"]


def paper_cells(task: str) -> list[str] | None:
    """The paper's Table I row for `task` as `RESULT_HEADINGS` cells; None for a task the paper
    does not have."""
    p = paper_row(task)
    if p is None:
        return None
    return [f"{p['n_traj']}", f"{p['iterations']}", f"{p['samples']}", f"{p['horizon']}",
            p["robustness"], "–", p["reward"], "–"]


def table_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def markdown_table(rows: Sequence[tuple[str, dict[str, Any], dict[str, Any]]],
                   task: str | None = None) -> str:
    """`rows` = (label, config-ish dict with n_traj/iterations/samples/horizon, summary)."""
    headings = ("run", *RESULT_HEADINGS, "s / episode")
    lines = [table_row(headings), "|" + "---|" * len(headings)]
    for label, cfg, s in rows:
        lines.append(table_row([label, *result_cells(cfg, s),
                                f"{s['seconds_per_episode_mean']:.1f}"]))
    paper = paper_cells(task) if task is not None else None
    if paper is not None:
        lines.append(table_row([PAPER_LABEL, *paper, "–"]))
    return "\n".join(lines) + "\n"


def results_json(task: str, config: dict[str, Any],
                 results: Sequence[EpisodeResult]) -> dict[str, Any]:
    return {"task": task, "config": config, "summary": summarise(results),
            "episodes": [r.row() for r in results], "paper": paper_row(task)}


def write_trajectories(results: Sequence[EpisodeResult], path: Path) -> None:
    """The executed states and actions of every episode (`ep<k>_states`...) into exactly
    `path` (for `mbrl.outputs.publish_stage`)."""
    arrays: dict[str, np.ndarray] = {}
    for k, r in enumerate(results):
        arrays[f"ep{k}_states"] = r.states
        arrays[f"ep{k}_actions"] = r.actions
    with open(path, "wb") as fh:  # a file object stops numpy from appending `.npz`
        np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]


TRACES = "traces"
"""the folder of `mbrl evaluate`'s output holding one trace file per episode"""


def trace_name(k: int) -> str:
    """Episode `k`'s trace file in `TRACES`: `episode_<k>.csv`."""
    return f"episode_{k}.csv"


def trace_csv(adapter: Any, result: EpisodeResult, k: int, path: Path, spec: Any = None) -> str:
    """Episode `k` as a trace `stlc eval`, `stlc plot` and `--explain` read (docs/traces.md):
    a comment saying where it came from, a header of the schema's signals, a row per executed
    state (the initial one first) with every value written to round-trip (`repr`), so
    `stlc eval` on it gives exactly the episode's robustness. `path` is where it is written,
    for the `stlc eval` line of its comment."""
    signals = adapter.signals(np.asarray(result.states, dtype=np.float64))
    where = getattr(getattr(spec, "source", None), "path", "") or str(adapter.spec_path)
    name = getattr(spec, "name", "")
    lines = [f"# {adapter.name}: episode {k} of `mbrl evaluate` (seed {result.seed}, "
             f"{result.steps} steps, robustness {result.robustness!r})",
             f"# stlc eval {where}" + (f" --spec {name}" if name else "")
             + f" --trace {path}",
             ",".join(adapter.schema.names)]
    lines += [",".join(repr(float(v)) for v in row) for row in signals]
    return "\n".join(lines) + "\n"


def save_trajectories(results: Sequence[EpisodeResult], path: Path, *,
                      overwrite: bool = True) -> Path:
    """`write_trajectories` published atomically at `path` (for plots)."""
    from stlc import publish

    return publish(path, lambda tmp: write_trajectories(results, tmp), overwrite=overwrite)


__all__ = ["TRACES", "markdown_table", "number", "paper_cells", "paper_row", "result_cells",
           "results_json", "summarise", "summarise_rows", "trace_csv", "trace_name",
           "write_trajectories"]
