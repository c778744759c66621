"""The dynamics model learns a known system, is seeded, and round-trips through a checkpoint."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from mbrl.data import Dataset
from mbrl.model import DynamicsModel, TrainConfig, load_checkpoint, save_checkpoint, train_model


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
    with pytest.raises(Exception, match="exists"):
        save_checkpoint(model, path, metadata={})
