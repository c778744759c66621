"""Dataset collection: seeded, documented, round-trips, never overwrites silently."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mbrl_cli import run_mbrl

from mbrl.data import DatasetError, collect, load_dataset, save_dataset
from mbrl.envs import get_adapter
from stlc.files import OutputError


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
    with pytest.raises(OutputError, match="already exists"):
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


# -- hostile dataset files: each is one line naming the file and the fault, exit 2 ------------
def _valid(n: int = 6) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    return {"states": rng.normal(size=(n, 4)).astype(np.float32),
            "actions": rng.uniform(-1, 1, (n, 1)).astype(np.float32),
            "next_states": rng.normal(size=(n, 4)).astype(np.float32),
            "episode": np.zeros(n, dtype=np.int64),
            "metadata": np.array(json.dumps({"task": "cartpole", "n_traj": 1}))}


def _npz(path: Path, **changes: object) -> Path:
    arrays = {**_valid(), **changes}
    with open(path, "wb") as fh:
        np.savez(fh, **{k: v for k, v in arrays.items() if v is not None})  # type: ignore[arg-type]
    return path


def _encrypted(path: Path) -> Path:
    """A valid dataset whose members carry zip's "encrypted" flag (zipfile cannot write one)."""
    raw = bytearray(_npz(path).read_bytes())
    for signature, flag_at in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        start = 0
        while (i := raw.find(signature, start)) >= 0:
            raw[i + flag_at] |= 0x1
            start = i + 4
    path.write_bytes(bytes(raw))
    return path


def _huge_header(path: Path) -> Path:
    """`states.npy` whose header claims 10^12 rows over 96 bytes of data."""
    import io
    import zipfile

    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f4", "fortran_order": False, "shape": (10**12, 4)})
    _npz(path)
    with zipfile.ZipFile(path, "a") as z:
        z.writestr("states_huge.npy", b"")
    data = dict(np.load(path))
    del data["states_huge"]
    with zipfile.ZipFile(path, "w") as z:
        for name, value in data.items():
            buf = io.BytesIO()
            np.save(buf, value)
            if name == "states":
                buf = io.BytesIO(header.getvalue() + np.zeros(24, np.float32).tobytes())
            z.writestr(f"{name}.npy", buf.getvalue())
    return path


def _bomb(path: Path) -> Path:
    """`states.npy` deflated from 128 MiB of zeros to about 128 KiB."""
    import io
    import zipfile

    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f4", "fortran_order": False, "shape": (1 << 23, 4)})
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        with z.open("states.npy", "w", force_zip64=True) as fh:
            fh.write(header.getvalue())
            zeros = bytes(1 << 20)
            for _ in range(128):
                fh.write(zeros)
        for name, value in _valid().items():
            if name != "states":
                buf = io.BytesIO()
                np.save(buf, value)
                z.writestr(f"{name}.npy", buf.getvalue())
    return path


HOSTILE = {
    "empty": (lambda p: (p.write_bytes(b""), p)[1], "not an `.npz` dataset"),
    "random bytes": (lambda p: (p.write_bytes(np.random.default_rng(1).bytes(3000)), p)[1],
                     "not an `.npz` dataset"),
    "truncated": (lambda p: (p.write_bytes(_npz(p).read_bytes()[:700]), p)[1],
                  "not an `.npz` dataset"),
    "encrypted member": (_encrypted, "is encrypted"),
    "huge header": (_huge_header, "truncated"),
    "zip bomb": (_bomb, "more than 1000:1"),
    "1-D states": (lambda p: _npz(p, states=np.zeros(6, np.float32)), "must be 2-D"),
    "0-D states": (lambda p: _npz(p, states=np.array(1.0)), "must be 2-D"),
    "state width": (lambda p: _npz(p, states=np.zeros((6, 3), np.float32),
                                   next_states=np.zeros((6, 3), np.float32)),
                    "`states` has 3 columns, but the task has 4 state entries"),
    "action width": (lambda p: _npz(p, actions=np.zeros((6, 2), np.float32)),
                     "`actions` has 2 columns, but the task has 1 action entries"),
    "next_states width": (lambda p: _npz(p, next_states=np.zeros((6, 5), np.float32)),
                          "`next_states` has 5 columns"),
    "zero rows": (lambda p: _npz(p, **{k: v[:0] for k, v in _valid().items()
                                       if k != "metadata"}), "holds 0 transitions"),
    "one row": (lambda p: _npz(p, **{k: v[:1] for k, v in _valid().items()
                                     if k != "metadata"}), "holds 1 transition;"),
    "lengths": (lambda p: _npz(p, actions=np.zeros((5, 1), np.float32)), "disagree in length"),
    "metadata a list": (lambda p: _npz(p, metadata=np.array("[1, 2]")), "not a JSON object"),
    "metadata not JSON": (lambda p: _npz(p, metadata=np.array("{oops")), "not a JSON object"),
    "metadata numbers": (lambda p: _npz(p, metadata=np.zeros(3)), "one JSON string"),
    "other task": (lambda p: _npz(p, metadata=np.array('{"task": "acc"}')),
                   "holds data for task `acc`, not `cartpole`"),
    "no task": (lambda p: _npz(p, metadata=np.array("{}")), "metadata names no task"),
    "NaN state": (lambda p: _npz(p, states=np.where(np.eye(6, 4) > 0, np.nan, 0.0)),
                  "`states` holds nan at row 0, column 0"),
    "inf next state": (lambda p: _npz(p, next_states=np.full((6, 4), np.inf)),
                       "`next_states` holds inf"),
    "NaN action": (lambda p: _npz(p, actions=np.full((6, 1), np.nan)), "`actions` holds nan"),
    "strings": (lambda p: _npz(p, states=np.full((6, 4), "x")), "must hold real numbers"),
    "missing member": (lambda p: _npz(p, episode=None), "missing `episode`"),
    "float episode": (lambda p: _npz(p, episode=np.zeros(6)), "`episode` must be"),
    "a folder": (lambda p: (p.mkdir(), p)[1], "not a regular file"),
}


@pytest.mark.parametrize("case", HOSTILE)
def test_hostile_dataset_is_a_one_line_error(case: str, tmp_path: Path) -> None:
    make, message = HOSTILE[case]
    data = make(tmp_path / "d.npz")
    code, _, err = run_mbrl("train", "cartpole", "--data", str(data), "--out",
                       str(tmp_path / "m.pt"), "--max-epochs", "1", "--quiet")
    assert code == 2, err
    assert message in err and str(data) in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "m.pt").exists()


def test_object_arrays_are_refused_without_unpickling(tmp_path: Path) -> None:
    path = tmp_path / "d.npz"
    with open(path, "wb") as fh:
        np.savez(fh, **{**_valid(), "states": np.array([object()] * 6)})
    with pytest.raises(DatasetError, match="holds Python objects"):
        load_dataset(path, get_adapter("cartpole"))


def test_a_valid_hand_made_dataset_loads(tmp_path: Path) -> None:
    back = load_dataset(_npz(tmp_path / "d.npz"), get_adapter("cartpole"))
    np.testing.assert_array_equal(back.states, _valid()["states"])
    assert back.metadata == {"task": "cartpole", "n_traj": 1} and len(back) == 6
