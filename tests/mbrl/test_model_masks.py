"""What a schema keeps out of the dynamics model (`not_model_inputs`, `not_model_targets`),
robust normalisation and `train.min_epochs` (issue 27: an outlier entry such as
InvertedDoublePendulum's constraint force must not ruin the fit of the rest)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from mbrl.config import ConfigError, RunConfig, validate
from mbrl.data import Dataset
from mbrl.envs.base import TaskAdapter
from mbrl.model import DynamicsModel, TrainConfig, load_checkpoint, save_checkpoint, train_model
from stlc.diagnostics import StlError
from stlc.schema import Schema

CONFIG = TrainConfig(hidden=[32, 32], max_epochs=25, patience=5, batch_size=64, lr=3e-3)


def spiky_dataset(n: int = 1500, seed: int = 0) -> Dataset:
    """A damped oscillator plus a third entry whose next value is mostly 0 and sometimes a
    huge spike (a constraint force): noise no model can predict."""
    rng = np.random.default_rng(seed)
    s = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
    spike = np.where(rng.random(n) < 0.02, rng.normal(0, 1e4, n), 0.0)
    nxt = np.stack([s[:, 0] + 0.1 * s[:, 1],
                    0.95 * s[:, 1] - 0.1 * s[:, 0] + 0.2 * a[:, 0],
                    spike], axis=1).astype(np.float32)
    return Dataset(s, a, nxt, np.arange(n) // 50, {})


def test_a_held_target_is_predicted_unchanged_exactly() -> None:
    result = train_model(spiky_dataset(), CONFIG, model_inputs=[True, True, False],
                         model_targets=[True, True, False], progress=False)
    s, a = torch.randn(64, 3) * 100, torch.randn(64, 1)
    with torch.no_grad():
        for predict in (result.model.predict, result.model.unfolded_predict):
            assert torch.equal(predict(s, a)[:, 2], s[:, 2])


def test_holding_an_outlier_target_improves_the_rest() -> None:
    data, test = spiky_dataset(), spiky_dataset(300, seed=5)
    held = train_model(data, CONFIG, model_inputs=[True, True, False],
                       model_targets=[True, True, False], progress=False)
    full = train_model(data, CONFIG, model_inputs=[True, True, False], progress=False)

    def error(model: DynamicsModel) -> float:
        with torch.no_grad():
            pred = model.predict(torch.as_tensor(test.states), torch.as_tensor(test.actions))
        return float(np.abs(pred.numpy()[:, :2] - test.next_states[:, :2]).max())

    assert error(held.model) < 0.1
    assert error(held.model) < error(full.model)


def test_all_targets_train_exactly_as_without_the_option() -> None:
    data = spiky_dataset(400)
    cfg = TrainConfig(hidden=[16], max_epochs=3, batch_size=64)
    a = train_model(data, cfg, progress=False)
    b = train_model(data, cfg, model_targets=[True, True, True], progress=False)
    assert a.val_loss == b.val_loss


def test_model_targets_must_fit_the_state() -> None:
    with pytest.raises(ValueError, match="one entry per state"):
        train_model(spiky_dataset(100), CONFIG, model_targets=[True, False], progress=False)
    with pytest.raises(ValueError, match="no state entry"):
        train_model(spiky_dataset(100), CONFIG, model_targets=[False] * 3, progress=False)


def test_held_entries_survive_a_checkpoint(tmp_path: Path) -> None:
    result = train_model(spiky_dataset(300), TrainConfig(hidden=[8], max_epochs=2),
                         model_targets=[True, False, True], progress=False)
    back, _ = load_checkpoint(save_checkpoint(result.model, tmp_path / "m.pt", metadata={}))
    s, a = torch.randn(8, 3), torch.randn(8, 1)
    with torch.no_grad():
        assert torch.equal(back.predict(s, a)[:, 1], s[:, 1])


def test_robust_normalisers_ignore_outliers() -> None:
    rng = np.random.default_rng(1)
    inputs = torch.as_tensor(rng.normal(0, 1, (5000, 2)), dtype=torch.float32)
    deltas = inputs.clone()
    deltas[:50, 0] = 1e5  # 1 % outliers
    deltas[:, 1] = 0.0
    deltas[:3, 1] = 7.0  # almost constant: no MAD, falls back to the standard deviation
    model = DynamicsModel(2, 0, [4])
    model.set_normalisers(inputs, deltas, robust=True)
    assert 0.9 < float(model.out_std[0]) < 1.15 and abs(float(model.out_mean[0])) < 0.1
    assert float(model.out_std[1]) == pytest.approx(float(deltas[:, 1].std()))
    model.set_normalisers(inputs, deltas)
    assert float(model.out_std[0]) > 1000  # what the standard deviation does


def test_robust_training_learns_despite_outlier_transitions() -> None:
    data = spiky_dataset()
    cfg = TrainConfig(hidden=[32, 32], max_epochs=25, patience=5, batch_size=64, lr=3e-3,
                      normalise="robust")
    result = train_model(data, cfg, model_inputs=[True, True, False],
                         model_targets=[True, True, False], progress=False)
    assert np.isfinite(result.val_loss[result.best_epoch])


def test_min_epochs_outlasts_patience() -> None:
    data = spiky_dataset(300)
    quick = TrainConfig(hidden=[16], max_epochs=40, patience=0, lr=3e-2, batch_size=16)
    stopped = train_model(data, quick, progress=False)
    assert len(stopped.val_loss) < 12  # patience 0 stops at the first epoch that is no better
    kept = train_model(data, TrainConfig(**{**quick.__dict__, "min_epochs": 12}),
                       progress=False)
    assert len(kept.val_loss) >= 12


def test_unknown_normaliser_is_a_config_error() -> None:
    config = RunConfig(task="cartpole")
    config.train.normalise = "minmax"
    with pytest.raises(ConfigError, match=r"train\.normalise"):
        validate(config)


# -- the schema keys ---------------------------------------------------------------------------
PENDULUM = '''name = "pend"
env = "Pendulum-v1"
dt = 0.05
{extra}
[[signals]]
name = "cos_theta"
type = "float"
source = "obs[0]"
'''


def test_schema_keys_reach_the_adapter(tmp_path: Path) -> None:
    path = tmp_path / "pend.schema.toml"
    path.write_text(PENDULUM.format(extra='not_model_inputs = ["obs[2]"]\n'
                                          'not_model_targets = ["obs[1]"]'))
    adapter = TaskAdapter.from_schema(path)
    assert adapter.model_inputs.tolist() == [True, True, False]
    assert adapter.model_targets.tolist() == [True, False, True]


@pytest.mark.parametrize("extra, needle", [
    ('not_model_targets = ["obs[7]"]', "`not_model_targets` names `obs[7]`"),
    ('not_model_inputs = ["obs[9]"]', "`not_model_inputs` names `obs[9]`"),
])
def test_schema_entries_outside_the_state_are_located(tmp_path: Path, extra: str,
                                                      needle: str) -> None:
    path = tmp_path / "pend.schema.toml"
    path.write_text(PENDULUM.format(extra=extra))
    with pytest.raises(StlError) as caught:
        TaskAdapter.from_schema(path)
    (diagnostic,) = caught.value.diagnostics
    assert needle in diagnostic.message and diagnostic.code == "E0401"
    assert diagnostic.span.line == 4  # the line that names it


@pytest.mark.parametrize("value", ['"obs[1]"', '[1, 2]', '["obs[1]", "obs[1]"]', '[""]'])
def test_schema_entries_must_be_distinct_names(tmp_path: Path, value: str) -> None:
    path = tmp_path / "pend.schema.toml"
    path.write_text(PENDULUM.format(extra=f"not_model_targets = {value}"))
    with pytest.raises(StlError, match="`not_model_targets` must be a list of distinct"):
        Schema.load(path)
