"""Dataset collection: seeded, documented, round-trips, never overwrites silently."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mbrl.data import DatasetError, collect, load_dataset, save_dataset
from mbrl.envs import get_adapter


@pytest.fixture(scope="module")
def cartpole():  # type: ignore[no-untyped-def]
    return get_adapter("cartpole")


def test_collect_is_seeded_and_consistent(cartpole) -> None:  # type: ignore[no-untyped-def]
    a = collect(cartpole, 5, seed=1, progress=False)
    b = collect(cartpole, 5, seed=1, progress=False)
    c = collect(cartpole, 5, seed=2, progress=False)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.actions, b.actions)
    assert not np.array_equal(a.actions[:5], c.actions[:5])
    assert a.n_episodes == 5
    # within an episode each next state is the following state
    same = a.episode[1:] == a.episode[:-1]
    np.testing.assert_array_equal(a.next_states[:-1][same], a.states[1:][same])
    assert np.all(np.abs(a.actions) <= 1)
    assert a.metadata["env_id"] == "CartPole-v0" and a.metadata["seed"] == 1
    assert "gymnasium" in a.metadata["versions"]


def test_action_repeat_holds_each_draw(cartpole) -> None:  # type: ignore[no-untyped-def]
    d = collect(cartpole, 3, seed=0, action_repeat=4, progress=False)
    for ep in range(3):
        acts = d.actions[d.episode == ep, 0]
        for start in range(0, len(acts), 4):
            assert np.all(acts[start:start + 4] == acts[start])
        assert len(np.unique(acts)) > 1 or len(acts) <= 4


def test_round_trip_and_no_overwrite(cartpole, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    d = collect(cartpole, 3, seed=0, progress=False)
    path = tmp_path / "data.npz"
    save_dataset(d, path)
    back = load_dataset(path)
    for name in ("states", "actions", "next_states", "episode"):
        np.testing.assert_array_equal(getattr(back, name), getattr(d, name))
    assert back.metadata == json.loads(json.dumps(d.metadata))
    with pytest.raises(DatasetError, match="already exists"):
        save_dataset(d, path)
    other = collect(cartpole, 2, seed=5, progress=False)
    save_dataset(other, path, overwrite=True)
    assert len(load_dataset(path)) == len(other)
    assert [p.name for p in tmp_path.iterdir()] == ["data.npz"]  # no temp file left behind


def test_interrupted_write_leaves_nothing(cartpole, tmp_path: Path,  # type: ignore[no-untyped-def]
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    d = collect(cartpole, 2, seed=0, progress=False)

    def boom(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(KeyboardInterrupt):
        save_dataset(d, tmp_path / "data.npz")
    assert list(tmp_path.iterdir()) == []


def test_load_rejects_other_files(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="no dataset"):
        load_dataset(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(DatasetError, match="missing"):
        load_dataset(tmp_path / "other.npz")
