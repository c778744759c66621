"""Smoke tests of the scripts that reproduce the docs' trained models and before/after rows:
benchmarks/cartpole_model.py trains a (tiny) CartPole model that `bench_planner.py --model`
takes, and benchmarks/optim_revisions.py times a committed revision's `mbrl/optim.py` beside
the checkout's."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
import torch
from shared_helpers import ROOT, load_benchmark

from mbrl.model import load_checkpoint


def test_cartpole_model_writes_the_2x64_checkpoint(tmp_path: Path) -> None:
    script = load_benchmark("cartpole_model")
    assert script.main([str(tmp_path), "--quick"]) == 0
    model, _ = load_checkpoint(tmp_path / "model64.pt")
    widths = [m.out_features for m in model.net if isinstance(m, torch.nn.Linear)]
    assert widths == [64, 64, 4]
    assert script.main([str(tmp_path), "--quick"]) != 0  # refuses to replace it


def test_optim_revisions_times_a_revision_beside_the_checkout(
        capsys: pytest.CaptureFixture[str]) -> None:
    found = subprocess.run(["git", "-C", str(ROOT), "cat-file", "-e", "7d88a08"],
                           capture_output=True)
    if found.returncode != 0:
        pytest.skip("not a git checkout holding 7d88a08")
    script = load_benchmark("optim_revisions")
    assert script.main(["7d88a08", "--quick", "--samplers", "numpy"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ")]
    assert [row.split(" | ")[0] for row in rows[1:]] == [
        "| 7d88a08, sampler=numpy", "| checkout, sampler=numpy"]
