"""A spec over one recorded trace, drawn: what `stlc plot` writes.

What goes in: a checked `Spec` and one trace (`name -> (T,)` arrays, as `stlc.traces` reads
them). Needs matplotlib (`pip install 'stlc[plot]'`), imported here at the top: import this
module only where a plot is wanted (`stlc.commands.plot` does so lazily).
What comes out: a matplotlib `Figure` on the Agg canvas (no display, no pyplot state), with

* one axis per signal the spec reads (grouped by unit when it reads more than
  `MAX_SIGNAL_AXES`), each predicate's threshold drawn as a dotted line on the axis of the
  signal it compares (`stlc.levels`: `x < c`, `abs(x) < c`, `-x < c`, either side;
  thresholds on arithmetic of several signals are not drawn, as no axis shows that
  arithmetic);
* below them the spec's robustness over time (`Kernel.signal`) and each top-level
  sub-formula's (`top_level_parts`), with 0 marked; infinite values are left out of the line
  (and finite ones beyond +-`LARGEST_DRAWN` drawn at it, so an axis never spans more than a
  float holds);
* the steps where the spec's robustness is negative shaded on every axis;
* the critical step, the step `Kernel.explain` names for the robustness at t = 0, marked on
  every axis, with the predicate and its value written beside it.

`save(figure, path, overwrite=...)` publishes it through `stlc.files.publish` as PNG, SVG or
PDF, by `path`'s suffix.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from stlc import ast
from stlc.diagnostics import printable
from stlc.explain import Explanation, formula_text, signal_names
from stlc.files import publish
from stlc.kernel import Kernel
from stlc.levels import signal_thresholds, thresholds
from stlc.program import Spec

__all__ = ["FORMATS", "MAX_SIGNAL_AXES", "figure", "save", "thresholds", "top_level_parts"]

MAX_SIGNAL_AXES = 4
"""More signals than this share axes, one per unit."""

FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}
"""Output suffix -> the format matplotlib writes."""

_VIOLATED = "#d62728"
_CRITICAL = "#9467bd"


def top_level_parts(formula: ast.Node) -> tuple[ast.Node, ...]:
    """The sub-formulas a spec is made of, as the plot shows them: below the leading unary
    operators (temporal ones and `not`), the operands of the first binary one, a
    chain of `and`s (`or`s) flattened; or the formula those operators apply to. Nothing for
    a bare predicate."""
    node = formula
    while isinstance(node, ast.Temporal | ast.Not):
        node = node.operand
    if isinstance(node, (ast.And, ast.Or)):
        kind = type(node)

        def flat(n: ast.Node) -> tuple[ast.Node, ...]:
            return flat(n.left) + flat(n.right) if isinstance(n, kind) else (n,)

        return flat(node)
    if isinstance(node, ast.Implies | ast.Iff | ast.BinaryTemporal):
        return (node.left, node.right)
    return () if node is formula else (node,)


def _signal_axes(spec: Spec) -> list[list[str]]:
    """The signals the spec reads, in schema order, one list per axis."""
    read = set(signal_names(spec.formula))
    names = [n for n in spec.schema.names if n in read]
    if len(names) <= MAX_SIGNAL_AXES:
        return [[n] for n in names]
    by_unit: dict[str, list[str]] = {}
    for n in names:
        by_unit.setdefault(spec.schema[n].unit, []).append(n)
    return list(by_unit.values())


LARGEST_DRAWN = 1e307
"""Finite values beyond +-this are drawn at it: an axis spanning -1.7e308 to 1.7e308 has a
range that overflows a float, and matplotlib's transforms cannot invert it."""


def _finite(values: np.ndarray) -> np.ndarray:
    """The values with +-inf left out of the line (NaN breaks it), and finite ones kept
    within +-`LARGEST_DRAWN`."""
    out = np.asarray(values, dtype=np.float64).copy()
    out[np.isinf(out)] = np.nan
    return np.clip(out, -LARGEST_DRAWN, LARGEST_DRAWN)


def _drawn(value: float) -> float:
    """A finite value where `_finite` draws it."""
    return min(max(value, -LARGEST_DRAWN), LARGEST_DRAWN)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The first and last step of each run of true values."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(),
                    (np.flatnonzero(edges == -1) - 1).tolist(), strict=True))


def _number(value: float) -> str:
    if math.isinf(value):
        return "+inf" if value > 0 else "-inf"
    return "NaN" if math.isnan(value) else f"{value:.4g}"


def figure(spec: Spec, columns: Mapping[str, np.ndarray]) -> Figure:
    """The plot of `spec` over the trace `columns` (see the module docstring)."""
    kernel = Kernel(spec, "numpy")
    with np.errstate(all="ignore"):  # 0 / 0 in a spec is NaN, as documented
        robustness = np.asarray(kernel.signal(columns), dtype=np.float64)
        parts = [(part, np.asarray(Kernel(Spec(spec.name, part, spec.schema)).signal(columns),
                                   dtype=np.float64)) for part in top_level_parts(spec.formula)]
    explanation = kernel.explain(columns)
    steps = robustness.shape[-1]
    t = np.arange(steps)
    groups = _signal_axes(spec)
    levels = signal_thresholds(spec)

    fig = Figure(figsize=(9.0, 1.9 * len(groups) + 3.0), layout="constrained")
    FigureCanvasAgg(fig)
    heights = [1.0] * len(groups) + [1.6]
    axes = fig.subplots(len(groups) + 1, 1, sharex=True, squeeze=False,
                        gridspec_kw={"height_ratios": heights})[:, 0]
    colours = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    violated = _runs(robustness < 0)

    for ax, names in zip(axes, groups, strict=False):
        for i, name in enumerate(names):
            colour = colours[i % len(colours)]
            unit = spec.schema[name].unit
            ax.plot(t, _finite(columns[name]), color=colour, lw=1.4,
                    label=name + (f" [{printable(unit)}]" if unit else ""))
            mine = levels.get(name, [])
            for written, predicate in mine:
                level = _drawn(written)
                ax.axhline(level, color=colour, ls=":", lw=1.1)
                # the label inside the band the levels bound: below the top line, above
                # the bottom one, so neither leaves the axis
                lowest = len(mine) > 1 and written == min(v for v, _ in mine)
                ax.annotate(predicate, (1.0, level),
                            xycoords=("axes fraction", "data"),
                            xytext=(-4, 2 if lowest else -2), textcoords="offset points",
                            ha="right", va="bottom" if lowest else "top", fontsize=7,
                            color=colour)
        units = {spec.schema[n].unit for n in names}
        ax.set_ylabel(printable(units.pop()) if len(units) == 1 else "", fontsize=8)
        ax.legend(loc="best", fontsize=8, framealpha=0.8)

    ax_rho = axes[-1]
    ax_rho.axhline(0.0, color="0.4", lw=0.8)
    ax_rho.plot(t, _finite(robustness), color="black", lw=2.0, label=f"ρ({spec.name})")
    for i, (part, values) in enumerate(parts):
        ax_rho.plot(t, _finite(values), color=colours[(i + 1) % len(colours)], lw=1.0,
                    alpha=0.9, label=f"ρ({formula_text(spec, part, 40)})")
    ax_rho.set_ylabel("robustness", fontsize=8)
    ax_rho.legend(loc="best", fontsize=8, framealpha=0.8)
    ax_rho.set_xlabel("step")
    if spec.schema.dt:
        dt = float(spec.schema.dt)
        top = axes[0].secondary_xaxis("top", functions=(lambda s: s * dt, lambda s: s / dt))
        top.set_xlabel("time [s]", fontsize=8)

    for ax in axes:
        for first, last in violated:
            ax.axvspan(first - 0.5, last + 0.5, color=_VIOLATED, alpha=0.12, lw=0)
        ax.axvline(explanation.leaf.step, color=_CRITICAL, ls="--", lw=1.0)
        ax.tick_params(labelsize=8)
    _mark_critical(explanation, axes, groups, columns)
    ax_rho.set_xlim(-0.5, steps - 0.5)
    shaded = f"; shaded: ρ({spec.name}) < 0" if violated else ""
    fig.suptitle(f"{spec.name}: ρ = {_number(explanation.robustness)} at step 0{shaded}",
                 fontsize=10)
    return fig


def _mark_critical(e: Explanation, axes: np.ndarray, groups: list[list[str]],
                   columns: Mapping[str, np.ndarray]) -> None:
    """The critical step: a point on each signal the last link reads, and its predicate."""
    step = e.leaf.step
    for ax, names in zip(axes, groups, strict=False):
        for name in names:
            if any(r.name == name for r in e.readings):
                ax.plot([step], _finite(columns[name][step: step + 1]), "o", color=_CRITICAL,
                        ms=5)
    value = e.robustness
    ax_rho = axes[-1]
    if math.isfinite(value):
        ax_rho.plot([0], [_drawn(value)], "o", color="black", ms=4)
    text = f"step {step}: {formula_text(e.spec, e.leaf.node, 40)}" + (
        f" = {_number(e.leaf.value)}" if e.complete else f" ({e.reason})")
    right_half = step > e.steps / 2  # the text on the side with room, inside the axis
    ax_rho.annotate(text, (step, 1.0), xycoords=("data", "axes fraction"),
                    xytext=(-4 if right_half else 4, -4), textcoords="offset points",
                    ha="right" if right_half else "left", va="top", fontsize=8,
                    color=_CRITICAL)


def save(fig: Figure, path: str | Path, *, overwrite: bool = False,
         hint: str = "pass --force to overwrite it") -> Path:
    """Publish `fig` at `path` (`stlc.files.publish`: atomic, never over an existing file
    without `overwrite`), in the format its suffix names (`FORMATS`); `ValueError` for
    another suffix."""
    fmt = FORMATS.get(Path(path).suffix.lower())
    if fmt is None:
        raise ValueError(f"`{path}`: a plot is written as " + ", ".join(
            s.lstrip(".").upper() for s in FORMATS) + ", chosen by the suffix")
    def write(tmp: Path) -> None:
        with warnings.catch_warnings():  # a character the font lacks is drawn as a box
            warnings.filterwarnings("ignore", r"Glyph \d+ .*missing from", UserWarning)
            fig.savefig(tmp, format=fmt, dpi=120)

    return publish(path, write, overwrite=overwrite, hint=hint)
