"""The probabilistic ensemble (PETS, `mbrl.ensemble`) and the planner's particles (issue 27)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from mbrl.cli import main
from mbrl.config import PlanConfig
from mbrl.data import Dataset
from mbrl.ensemble import EnsembleModel
from mbrl.errors import CheckpointError
from mbrl.model import TrainConfig, checkpoint_writer, load_checkpoint, save_checkpoint, train_model
from mbrl.planner import MPCPlanner

CONFIG = TrainConfig(hidden=[32, 32], max_epochs=30, patience=5, batch_size=64, lr=3e-3,
                     ensemble=3)


def toy(n: int = 1500, seed: int = 0, spikes: bool = False) -> Dataset:
    """A damped oscillator; with `spikes` a third entry whose next value is mostly 0 and
    sometimes a huge outlier."""
    rng = np.random.default_rng(seed)
    s = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
    third = np.where(rng.random(n) < 0.02, rng.normal(0, 1e4, n), 0.0) if spikes \
        else s[:, 2] + 0.1
    nxt = np.stack([s[:, 0] + 0.1 * s[:, 1], 0.95 * s[:, 1] - 0.1 * s[:, 0] + 0.2 * a[:, 0],
                    third], axis=1).astype(np.float32)
    return Dataset(s, a, nxt, np.arange(n) // 50, {})


def error(model: object, data: Dataset, columns: slice = slice(None)) -> float:
    with torch.no_grad():
        pred = model.predict(torch.as_tensor(data.states),  # type: ignore[attr-defined]
                             torch.as_tensor(data.actions))
    return float(np.abs(pred.numpy()[:, columns] - data.next_states[:, columns]).max())


@pytest.fixture(scope="module")
def trained() -> EnsembleModel:
    result = train_model(toy(), CONFIG, progress=False)
    assert isinstance(result.model, EnsembleModel) and result.model.members == 3
    return result.model


def test_every_member_learns_the_system(trained: EnsembleModel) -> None:
    test = toy(300, seed=7)
    assert error(trained, test) < 0.1
    with torch.no_grad():
        avg = trained.average_predict(torch.as_tensor(test.states), torch.as_tensor(test.actions))
    assert float(np.abs(avg.numpy() - test.next_states).max()) < 0.1


def test_rows_go_to_members_in_contiguous_blocks(trained: EnsembleModel) -> None:
    s, a = torch.randn(7, 3), torch.randn(7, 1)  # 7 rows, 3 members: blocks of 3, 3, 1
    with torch.no_grad():
        out = trained.predict(s, a)
        x = (trained.inputs(s, a) - trained.in_mean) / trained.in_std
        mean, _ = trained.heads(x.expand(3, -1, -1))
        each = s + mean * trained.out_std + trained.out_mean  # (B, 7, S): every member on all
    for row, member in enumerate([0, 0, 0, 1, 1, 1, 2]):
        torch.testing.assert_close(out[row], each[member, row])
    assert not torch.allclose(each[0], each[1])  # the members differ (own bootstraps, inits)


def test_an_unpredictable_entry_gets_a_large_variance() -> None:
    data, test = toy(spikes=True), toy(300, seed=5, spikes=True)
    ensemble = train_model(data, CONFIG, progress=False).model
    assert isinstance(ensemble, EnsembleModel)
    assert error(ensemble, test, slice(0, 2)) < 0.1  # the outliers do not spoil the rest
    with torch.no_grad():
        x = (ensemble.inputs(torch.as_tensor(test.states), torch.as_tensor(test.actions))
             - ensemble.in_mean) / ensemble.in_std
        _, logvar = ensemble.heads(x.expand(3, -1, -1))
    spread = logvar.mean(dim=(0, 1))  # per entry, normalised units
    assert float(spread[2]) > float(spread[:2].max()) + 2  # e^2: over 7 times the variance


def test_held_targets_and_masked_inputs(tmp_path: Path) -> None:
    result = train_model(toy(400), TrainConfig(hidden=[8], max_epochs=2, ensemble=2),
                         model_inputs=[True, True, False], model_targets=[True, False, True],
                         progress=False)
    s, a = torch.randn(6, 3), torch.randn(6, 1)
    with torch.no_grad():
        assert torch.equal(result.model.predict(s, a)[:, 1], s[:, 1])
        moved = s.clone()
        moved[:, 2] += 100  # not an input: only its own entry changes
        torch.testing.assert_close(result.model.predict(moved, a)[:, :2],
                                   result.model.predict(s, a)[:, :2])


def test_checkpoint_round_trip(trained: EnsembleModel, tmp_path: Path) -> None:
    path = save_checkpoint(trained, tmp_path / "e.pt", metadata={"task": "toy"})
    back, meta = load_checkpoint(path)
    assert meta == {"task": "toy"} and isinstance(back, EnsembleModel) and back.members == 3
    s, a = torch.randn(9, 3), torch.randn(9, 1)
    with torch.no_grad():
        torch.testing.assert_close(back.predict(s, a), trained.predict(s, a))
    torch.load(path, weights_only=True)


@pytest.mark.parametrize(("change", "why"), [
    (lambda p: p["architecture"].update(members=1), "at least 2"),
    (lambda p: p["architecture"].update(members=True), "at least 2"),
    (lambda p: p["state_dict"].pop("held"), "`held` must be a boolean"),
    (lambda p: p["state_dict"].update(held=torch.ones(3, dtype=torch.bool)), "no state entry"),
    (lambda p: p["state_dict"].update({"net.0.weight": torch.zeros(3, 4, 99)}), "has shape"),
    (lambda p: p["state_dict"].update(max_logvar=torch.full((3,), float("nan"))), "not finite"),
    (lambda p: p["state_dict"].update(extra=torch.zeros(1)), "unexpected extra"),
])
def test_hostile_ensemble_checkpoints_are_one_line_errors(trained: EnsembleModel, tmp_path: Path,
                                                          change: object, why: str) -> None:
    path = tmp_path / "bad.pt"
    checkpoint_writer(trained, {"task": "toy"})(path)
    payload = torch.load(path, weights_only=True)
    change(payload)  # type: ignore[operator]
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match="not a dynamics model checkpoint") as caught:
        load_checkpoint(path)
    assert why in str(caught.value)


# -- the planner's particles ---------------------------------------------------------------------
def test_identical_particles_plan_as_one() -> None:
    def plan(particles: int) -> np.ndarray:
        planner = MPCPlanner(lambda s, a: s + 0.1 * a, lambda trace: trace[:, -1, 0], -1.0, 1.0,
                             PlanConfig(horizon=4, iterations=2, samples=16, optimizer="cem",
                                        particles=particles))
        return planner.act(np.zeros(1))

    np.testing.assert_array_equal(plan(1), plan(3))


def test_a_candidate_scores_its_particles_mean() -> None:
    seen: list[int] = []

    def objective(trace: torch.Tensor) -> torch.Tensor:
        seen.append(trace.shape[0])
        return trace[:, -1, 0] * torch.arange(1, trace.shape[0] + 1, dtype=trace.dtype)

    planner = MPCPlanner(lambda s, a: s + 0.1 * a, objective, -1.0, 1.0,
                         PlanConfig(horizon=2, iterations=1, samples=4, optimizer="cem",
                                    particles=2))
    planner.act(np.zeros(1))
    assert seen == [8]  # 4 candidates x 2 particles, particle-major
    info = planner.last_plan
    assert info is not None
    x = float(info.trajectory[-1, 0])  # every particle of a candidate ends where its plan leads
    weights = [(i + 1 + i + 5) / 2 for i in range(4)]  # rows n and n + 4
    assert any(info.robustness == pytest.approx(x * w) for w in weights)


def test_mbrl_run_with_an_ensemble(tmp_path: Path) -> None:
    out, err = io.StringIO(), io.StringIO()
    run_dir = tmp_path / "cartpole"
    code = main(["run", "cartpole", "--run-dir", str(run_dir), "--n-traj", "6", "--hidden", "8",
                 "--max-epochs", "2", "--ensemble", "2", "--horizon", "2", "--iterations", "1",
                 "--samples", "6", "--episodes", "1", "--episode-steps", "4", "--quiet"],
                out, err)
    assert code == 0, err.getvalue()
    model, _ = load_checkpoint(run_dir / "model.pt")
    assert isinstance(model, EnsembleModel) and model.members == 2
    report = json.loads((run_dir / "eval/results.json").read_text())
    assert report["config"]["train"]["ensemble"] == 2
    assert report["config"]["plan"]["particles"] == 0  # resolved per model: 2 here
