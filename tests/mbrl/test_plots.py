"""`mbrl.plots`: the episode figure draws each predicate's threshold on its signal's panel
(`stlc.signal_thresholds`, as `stlc plot` does) and names each episode in a legend."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbrl.envs import get_adapter
from mbrl.plots import draw_episodes
from mbrl.spec import compile_kernel


def _levels(ax: object) -> list[float]:
    """The y of every horizontal line spanning the axis (axhline: x from 0 to 1)."""
    return sorted(float(line.get_ydata()[0]) for line in ax.get_lines()  # type: ignore[attr-defined]
                  if list(line.get_xdata()) == [0, 1])


def test_thresholds_on_their_signals_and_a_legend_per_episode() -> None:
    adapter = get_adapter("cartpole")  # always (abs(x) < 0.1 and abs(theta) < 12 deg)
    kernel = compile_kernel(adapter)
    rng = np.random.default_rng(0)
    episodes = [rng.normal(0, 0.05, (11, adapter.state_dim)) for _ in range(2)]
    fig = draw_episodes(adapter, kernel, episodes, labels=["seed 7", "seed 8"])
    panels = {ax.get_ylabel().split(" ")[0]: ax for ax in fig.axes}
    assert _levels(panels["x"]) == pytest.approx([-0.1, 0.1])
    assert _levels(panels["theta"]) == pytest.approx([-math.radians(12), math.radians(12)])
    assert _levels(panels["x_dot"]) == []  # the spec does not read it
    texts = [t.get_text() for t in panels["theta"].texts]
    assert texts == ["abs(theta) < 12 deg"]  # the predicate as written, once per band
    legend = fig.axes[0].get_legend()
    assert [t.get_text() for t in legend.get_texts()] == ["seed 7", "seed 8"]
    unnamed = draw_episodes(adapter, kernel, episodes[:1])
    assert [t.get_text() for t in unnamed.axes[0].get_legend().get_texts()] == ["episode 1"]
