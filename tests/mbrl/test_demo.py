"""`make demo` (`mbrl.demo`): shows a sign of life per episode, on tiny budgets here."""

from __future__ import annotations

from pathlib import Path

import pytest

import mbrl.demo

TINY = ("--n-traj", "6", "--hidden", "8", "--max-epochs", "2", "--horizon", "3",
        "--iterations", "1", "--samples", "8", "--episode-steps", "4", "--quiet")


def test_the_demo_prints_a_line_per_episode_as_it_ends(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(mbrl.demo, "DEMO_FLAGS", TINY)
    assert mbrl.demo.main(["--run-dir", str(tmp_path / "demo"), "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("episode 1/2 (seed "))
    assert lines[first + 1].startswith("episode 2/2 (seed ")
    assert " steps, " in lines[first] and lines[first].endswith(" s")
    assert "trained" in out[:out.index("episode 1/2")]  # after training, before the table
    assert out.index("episode 2/2") < out.index("| ours |") < out.index("plots: ")
