"""The dynamics model learns a known system, is seeded, and round-trips through a checkpoint."""

from __future__ import annotations

import io
import json
import math
import pickle
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from mbrl_cli import run_mbrl
from shared_helpers import predict_in_threads

from mbrl.data import Dataset
from mbrl.model import (
    CheckpointError,
    DynamicsModel,
    TrainConfig,
    TrainingError,
    load_checkpoint,
    save_checkpoint,
    train_model,
)
from stlc.files import OutputError


def toy_dataset(n: int = 2000, seed: int = 0) -> Dataset:
    """A damped oscillator with a large, ever-growing third entry that carries no information."""
    rng = np.random.default_rng(seed)
    s = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    s[:, 2] = rng.uniform(0, 1000, n)
    a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
    nxt = np.stack([s[:, 0] + 0.1 * s[:, 1],
                    0.95 * s[:, 1] - 0.1 * s[:, 0] + 0.2 * a[:, 0],
                    s[:, 2] + 0.5], axis=1).astype(np.float32)
    return Dataset(s, a, nxt, np.arange(n) // 50, {})


CONFIG = TrainConfig(hidden=[64, 64], max_epochs=30, patience=5, batch_size=64, lr=3e-3)


def test_learns_a_toy_system() -> None:
    data = toy_dataset()
    result = train_model(data, CONFIG, model_inputs=[True, True, False], progress=False)
    assert result.val_loss[result.best_epoch] < 0.05 * result.val_loss[0] or \
        result.val_loss[result.best_epoch] < 1e-3
    test = toy_dataset(200, seed=9)
    with torch.no_grad():
        pred = result.model.predict(torch.as_tensor(test.states), torch.as_tensor(test.actions))
    err = np.abs(pred.numpy() - test.next_states)
    assert err[:, :2].max() < 0.05
    assert err[:, 2].max() < 1e-2  # the constant delta of the masked entry is still predicted
    # the masked entry is not an input: changing it changes only itself
    s = torch.as_tensor(test.states[:4]).clone()
    a = torch.as_tensor(test.actions[:4])
    base = result.model.predict(s, a)
    s[:, 2] += 500
    moved = result.model.predict(s, a)
    torch.testing.assert_close(moved[:, :2], base[:, :2])


def test_training_is_seeded() -> None:
    data = toy_dataset(600)
    cfg = TrainConfig(hidden=[16], max_epochs=3, batch_size=64)
    a = train_model(data, cfg, progress=False)
    b = train_model(data, cfg, progress=False)
    assert a.val_loss == b.val_loss
    for pa, pb in zip(a.model.parameters(), b.model.parameters(), strict=True):
        torch.testing.assert_close(pa, pb)


def test_early_stopping_keeps_the_best_epoch() -> None:
    data = toy_dataset(400)
    cfg = TrainConfig(hidden=[64, 64], max_epochs=200, patience=2, lr=3e-2, batch_size=16)
    result = train_model(data, cfg, progress=False)
    assert len(result.val_loss) < 200
    assert result.best_epoch == int(np.argmin(result.val_loss))
    assert len(result.val_loss) - 1 - result.best_epoch == cfg.patience


def test_checkpoint_round_trip(tmp_path: Path) -> None:
    model = DynamicsModel(3, 1, [8], "tanh", [True, False, True])
    with torch.no_grad():
        model.in_mean.fill_(0.3)
        model.out_std.fill_(2.0)
    path = save_checkpoint(model, tmp_path / "m.pt", metadata={"task": "toy", "n": 3})
    back, meta = load_checkpoint(path)  # load_checkpoint uses weights_only=True
    assert meta == {"task": "toy", "n": 3}
    s, a = torch.randn(5, 3), torch.randn(5, 1)
    torch.testing.assert_close(back.predict(s, a), model.predict(s, a))
    torch.load(path, weights_only=True)
    with pytest.raises(OutputError, match="exists"):
        save_checkpoint(model, path, metadata={})


# -- training that diverges, and hostile checkpoints ------------------------------------------
def test_training_without_a_finite_validation_loss_fails() -> None:
    data = toy_dataset(200)
    data.states[3, 0] = np.nan  # load_dataset refuses this; train_model must not save it either
    with pytest.raises(TrainingError, match="no epoch of 2 reached a finite validation loss"):
        train_model(data, TrainConfig(hidden=[8], max_epochs=2), progress=False)
    with pytest.raises(TrainingError, match=r"lower `train\.lr`"):
        train_model(toy_dataset(200), TrainConfig(hidden=[8], max_epochs=2, lr=1e30),
                    progress=False)


def test_diverging_training_is_exit_2_and_writes_nothing(tmp_path: Path) -> None:
    data = tmp_path / "d.npz"
    assert run_mbrl("collect", "cartpole", "--out", str(data), "--n-traj", "3", "--quiet")[0] == 0
    code, _, err = run_mbrl("train", "cartpole", "--data", str(data), "--out",
                            str(tmp_path / "m.pt"), "--hidden", "8", "--max-epochs", "2",
                            "--lr", "1e30", "--quiet")
    assert code == 2 and "diverged" in err and str(data) in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.npz"]


class _Code:
    """Unpickling this runs `open(path, "w")`: a stand-in for any code in a pickle."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return (open, (self.path, "w"))


def _payload(model: DynamicsModel, **changes: object) -> dict[str, object]:
    payload: dict[str, object] = {
        "version": 1, "state_dict": model.state_dict(),
        "architecture": {"state_dim": 4, "action_dim": 1, "hidden": [8], "activation": "relu"},
        "metadata": json.dumps({"task": "cartpole"})}
    payload.update(changes)
    return {k: v for k, v in payload.items() if v is not None}


def _save(payload: object) -> Callable[[Path], Path]:
    def make(path: Path) -> Path:
        torch.save(payload, path)
        return path
    return make


def _raw(data: bytes) -> Callable[[Path], Path]:
    def make(path: Path) -> Path:
        path.write_bytes(data)
        return path
    return make


MODEL = DynamicsModel(4, 1, [8])
GOOD = io.BytesIO()
torch.save(_payload(MODEL), GOOD)
NAN_STATE = {**MODEL.state_dict(), "net.0.bias": torch.full((8,), math.nan)}
WIDE = DynamicsModel(4, 1, [16]).state_dict()

HOSTILE: dict[str, tuple[Callable[[Path], Path], str]] = {
    "empty": (_raw(b""), "not a model checkpoint (empty, truncated or damaged)"),
    "truncated": (_raw(GOOD.getvalue()[: len(GOOD.getvalue()) // 2]), "truncated"),
    "random": (_raw(np.random.default_rng(0).bytes(4000)), "not a model checkpoint"),
    "not a table": (_save([1, 2, 3]), "it holds a list, not a table"),
    "missing keys": (_save(_payload(MODEL, architecture=None)), "missing `architecture`"),
    "version": (_save(_payload(MODEL, version=99)), "format version 99"),
    "shape mismatch": (_save(_payload(MODEL, state_dict=WIDE)),
                       "`net.0.weight` has shape (16, 5), the architecture needs (8, 5)"),
    "unknown activation": (_save(_payload(MODEL, architecture={
        "state_dim": 4, "action_dim": 1, "hidden": [8], "activation": "gelu"})),
        "unknown activation `gelu`"),
    "absurd width": (_save(_payload(MODEL, architecture={
        "state_dim": 4, "action_dim": 1, "hidden": [10**12], "activation": "relu"})),
        "has shape (8, 5), the architecture needs (1000000000000, 5)"),
    "missing tensor": (_save(_payload(MODEL, state_dict={
        k: v for k, v in MODEL.state_dict().items() if k != "out_std"})), "missing out_std"),
    "NaN weights": (_save(_payload(MODEL, state_dict=NAN_STATE)), "not finite numbers"),
    "metadata": (_save(_payload(MODEL, metadata="[1]")), "`metadata` is not a JSON object"),
    "state width": (_save(_payload(DynamicsModel(5, 1, [8]), architecture={
        "state_dim": 5, "action_dim": 1, "hidden": [8], "activation": "relu"})),
        "a model of 5 state and 1 action entries, but task `cartpole` has 4 and 1"),
    "other task": (_save(_payload(MODEL, metadata='{"task": "acc"}')),
                   "is a model of task `acc`, not `cartpole`"),
}


@pytest.mark.parametrize("case", HOSTILE)
def test_hostile_checkpoint_is_a_one_line_error(case: str, tmp_path: Path) -> None:
    make, message = HOSTILE[case]
    model = make(tmp_path / "m.pt")
    code, _, err = run_mbrl("evaluate", "cartpole", "--model", str(model), "--out",
                            str(tmp_path / "ev"), "--episodes", "1", "--horizon", "2",
                            "--samples", "4", "--iterations", "1", "--episode-steps", "2",
                            "--quiet")
    assert code == 2, err
    assert message in err and str(model) in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "ev").exists()


@pytest.mark.parametrize("form", ["torch.save", "pickle"])
def test_code_in_a_checkpoint_is_refused_plainly(form: str, tmp_path: Path) -> None:
    ran = tmp_path / "code-ran"
    model = tmp_path / "m.pt"
    payload = _payload(MODEL, metadata=_Code(ran))
    if form == "torch.save":
        torch.save(payload, model)
    else:
        model.write_bytes(pickle.dumps(payload, protocol=4))
    code, _, err = run_mbrl("evaluate", "cartpole", "--model", str(model), "--out",
                            str(tmp_path / "ev"), "--quiet")
    assert code == 2
    assert err == (f"mbrl: error: `{model}`: refused: the file contains code (a pickled "
                   "object), not just weights\n")
    assert "weights_only" not in err and not ran.exists()  # no advice to turn the check off
    with pytest.raises(CheckpointError, match="contains code"):
        load_checkpoint(model)


def test_checkpoints_never_clobber(tmp_path: Path) -> None:
    path = save_checkpoint(MODEL, tmp_path / "m.pt", metadata={})
    with pytest.raises(OutputError, match="already exists"):
        save_checkpoint(MODEL, path, metadata={"x": 1})
    assert load_checkpoint(path)[1] == {}
    save_checkpoint(MODEL, path, metadata={"x": 1}, overwrite=True)
    assert load_checkpoint(path)[1] == {"x": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.pt"]


# -- the folded network that inference runs ---------------------------------------------------
def scrambled_model(activation: str = "relu", hidden: tuple[int, ...] = (16, 8)) -> DynamicsModel:
    """Random weights and normalisers far from the identity, one state entry masked out."""
    torch.manual_seed(5)
    model = DynamicsModel(4, 2, hidden, activation, [True, False, True, True])
    with torch.no_grad():
        model.in_mean.normal_(0.0, 3.0)
        model.in_std.uniform_(0.1, 10.0)
        model.out_mean.normal_(0.0, 3.0)
        model.out_std.uniform_(0.1, 10.0)
    return model.eval()


@pytest.mark.parametrize("activation", ["relu", "tanh", "silu"])
@pytest.mark.parametrize("mode", ["inference_mode", "no_grad"])
def test_folded_predict_is_the_network_up_to_rounding(activation: str, mode: str) -> None:
    model = scrambled_model(activation)
    s, a = torch.randn(300, 4) * 5, torch.randn(300, 2)
    reference = model.unfolded_predict(s, a).detach()
    with torch.inference_mode() if mode == "inference_mode" else torch.no_grad():
        folded = model.predict(s, a)
        again = model.predict(s * 0, a)  # the next call reuses the buffers ...
    torch.testing.assert_close(folded, reference, rtol=1e-5, atol=1e-4)
    assert not torch.equal(folded, again)  # ... and leaves the first result alone
    # the masked-out entry is still not an input
    moved = s.clone()
    moved[:, 1] += 100.0
    with torch.no_grad():
        torch.testing.assert_close(model.predict(moved, a)[:, [0, 2, 3]], folded[:, [0, 2, 3]])


def test_folded_network_follows_every_change_of_the_weights() -> None:
    model = scrambled_model()
    s, a = torch.randn(50, 4), torch.randn(50, 2)
    with torch.no_grad():
        before = model.predict(s, a)
        model.net[2].weight.mul_(-1.0)  # an in-place edit, as an optimiser step makes
        model.out_mean.add_(1.0)
        edited = model.predict(s, a)
        torch.testing.assert_close(edited, model.unfolded_predict(s, a), rtol=1e-5, atol=1e-4)
        assert not torch.allclose(edited, before)
        other = scrambled_model()
        torch.manual_seed(11)
        other.net[0].weight.normal_()
        model.load_state_dict(other.state_dict())
        torch.testing.assert_close(model.predict(s, a), other.unfolded_predict(s, a),
                                   rtol=1e-5, atol=1e-4)


def test_with_autograd_on_predict_is_differentiable_in_weights_and_actions() -> None:
    model = scrambled_model()
    s, a = torch.randn(20, 4), torch.randn(20, 2, requires_grad=True)
    model.predict(s, a).sum().backward()
    assert a.grad is not None and bool(a.grad.abs().sum() > 0)
    assert model.net[0].weight.grad is not None


def test_predict_from_several_threads_at_once() -> None:
    model = scrambled_model(hidden=(64, 64))
    inputs = [(torch.randn(500, 4), torch.randn(500, 2)) for _ in range(4)]
    expected = [model.unfolded_predict(s, a).detach() for s, a in inputs]
    got = predict_in_threads(model, inputs, repeats=30)
    for i in range(4):
        for value in got[i]:
            torch.testing.assert_close(value, expected[i], rtol=1e-5, atol=1e-4)


def test_the_staleness_key_reads_every_parameter_and_buffer() -> None:
    model = scrambled_model()
    listed = {id(t) for t in (*model.parameters(), *model.buffers())}
    assert {id(t) for t in model._tensors()} == listed
    assert len(model._tensors()) == len(listed)
    s, a = torch.randn(30, 4), torch.randn(30, 2)
    with torch.no_grad():
        model.predict(s, a)
        model.net[0].bias = torch.nn.Parameter(model.net[0].bias + 1.0)  # replaced, not edited
        torch.testing.assert_close(model.predict(s, a), model.unfolded_predict(s, a),
                                   rtol=1e-5, atol=1e-4)


def test_scratch_arrays_serve_inference_mode_then_no_grad_and_other_shapes() -> None:
    # the scratch made under inference_mode must stay writable under no_grad (not inference
    # tensors), and a second batch size or model in the same thread gets its own arrays
    model, other = scrambled_model(), scrambled_model(hidden=(8,))
    s, a = torch.randn(40, 4), torch.randn(40, 2)
    with torch.inference_mode():
        first = model.predict(s, a)
    with torch.no_grad():
        again = model.predict(s, a)
        small = model.predict(s[:7], a[:7])
        mixed = other.predict(s, a)
    torch.testing.assert_close(again, first, rtol=0, atol=0)
    torch.testing.assert_close(small, first[:7], rtol=1e-6, atol=1e-5)
    torch.testing.assert_close(mixed, other.unfolded_predict(s, a), rtol=1e-5, atol=1e-4)
    with torch.inference_mode():  # the planner's first call: one state, expanded
        expanded = model.predict(s[:1].expand(40, -1), a)
        assert expanded.is_contiguous()
        torch.testing.assert_close(expanded, model.predict(s[:1].repeat(40, 1), a),
                                   rtol=0, atol=0)


def test_scratch_arrays_do_not_change_a_bit() -> None:
    # predict's arithmetic is that of fresh arrays, op for op (fixed-seed plans depend on it)
    model = scrambled_model(hidden=(32, 32))
    model.fused = False  # the eager path (the fused one rounds differently: test_fused.py)
    f = model.folded()
    s, a = torch.randn(257, 4), torch.randn(257, 2)
    with torch.inference_mode():
        h = torch.relu(torch.addmm(f.first_bias, s, f.first_state).addmm_(a, f.first_action))
        for weight, bias in f.hidden:
            h = torch.relu(torch.addmm(bias, h, weight.t()))
        expected = s + torch.addmm(f.last_bias[:, None], f.last, h.t()).t()
        for _ in range(2):
            assert torch.equal(model.predict(s, a), expected)
