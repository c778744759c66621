"""Smoke tests of benchmarks/bench_planner.py: each mode runs on a tiny setting and says what
its tables promise (the floor and every row's ratio, the op costs, the fixed-seed identity)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
import torch
from shared_helpers import load_benchmark

bench_planner = load_benchmark("bench_planner")

TINY = "4x2x40@8x8"


@pytest.fixture(autouse=True)
def _keep_torch_threads() -> Iterator[None]:
    threads = torch.get_num_threads()  # main() sets them; the rest of the suite must not care
    yield
    torch.set_num_threads(threads)


def test_levers_and_the_floor_on_the_cpu_clock(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r.json"
    assert bench_planner.main(["--configs", TINY, "--steps", "2", "--warmup", "1",
                               "--skip-methods", "--clock", "cpu", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "FLOP floor" in printed and "cpu clock" in printed
    entry = json.loads(out.read_text())["configs"][TINY]
    assert entry["floor_ms"] > 0
    assert any("= predict" in name for name in entry["levers"])
    assert all(ms > 0 for ms in entry["levers"].values())


def test_ops_and_fixed_seed_modes(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    assert bench_planner.main(["--configs", TINY, "--ops", "--clock", "cpu",
                               "--json", str(out)]) == 0
    costs = json.loads(out.read_text())["configs"][TINY]
    assert costs[bench_planner.FLOOR_OP] > 0 and "predict, all of it" in costs
    assert bench_planner.main(["--configs", TINY, "--fixed-seed", "2", "--json", str(out)]) == 0
    compared = json.loads(out.read_text())["configs"][TINY]
    assert compared["predict_max_abs_diff"] == 0.0  # predict is bit for bit what it was
    assert compared["runs"]["predict now"] == compared["runs"]["predict before"]


def test_cpu_clock_refuses_several_threads() -> None:
    with pytest.raises(SystemExit):
        bench_planner.main(["--configs", TINY, "--threads", "2", "--clock", "cpu"])
