"""benchmarks/onpolicy_dataset.py: a collected dataset extended by closed-loop episodes keeps
every random transition, appends each episode's transitions (state, action, next state) as
new episodes `--repeat` times, and refuses to overwrite its output."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from shared_helpers import load_benchmark

from mbrl.data import Dataset, load_dataset, save_dataset


def script() -> Any:
    return load_benchmark("onpolicy_dataset")


def test_closed_loop_episodes_are_appended(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    rng = np.random.default_rng(0)
    n = 12
    base = Dataset(rng.normal(size=(n, 4)).astype(np.float32),
                   rng.uniform(-1, 1, size=(n, 1)).astype(np.float32),
                   rng.normal(size=(n, 4)).astype(np.float32),
                   np.repeat(np.arange(3), 4), {"task": "cartpole", "transitions": n})
    save_dataset(base, tmp_path / "base.npz")
    run = tmp_path / "eval"
    run.mkdir()
    states = rng.normal(size=(6, 4))
    actions = rng.uniform(-1, 1, size=(5, 1))
    np.savez(run / "trajectories.npz", ep0_states=states, ep0_actions=actions)
    out = tmp_path / "out.npz"
    assert script().main([str(tmp_path / "base.npz"), str(out), str(run), "--repeat", "2"]) == 0
    merged = load_dataset(out)
    assert len(merged) == n + 2 * 5
    np.testing.assert_array_equal(merged.states[:n], base.states)
    np.testing.assert_array_equal(merged.states[n:n + 5], states[:-1].astype(np.float32))
    np.testing.assert_array_equal(merged.next_states[n:n + 5], states[1:].astype(np.float32))
    np.testing.assert_array_equal(merged.actions[n + 5:], actions.astype(np.float32))
    assert list(np.unique(merged.episode[n:])) == [3, 4]
    assert merged.metadata["on_policy_transitions"] == 10
    before = out.read_bytes()
    assert script().main([str(tmp_path / "base.npz"), str(out), str(run)]) == 1
    assert "exists" in capsys.readouterr().err
    assert out.read_bytes() == before
