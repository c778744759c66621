"""Progress bars: drawn on a terminal only, and `evaluate` counts control steps."""

from __future__ import annotations

import io
import sys
from pathlib import Path

import pytest
from mbrl_cli import run_mbrl

from mbrl.config import PlanConfig
from mbrl.evaluate import evaluate
from mbrl.model import DynamicsModel, save_checkpoint


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_no_bar_when_stderr_is_not_a_terminal(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    code, _, _ = run_mbrl("collect", "cartpole", "--out", str(tmp_path / "d.npz"), "--n-traj", "3")
    assert code == 0
    assert capsys.readouterr().err == ""  # a log gets no carriage-return spam


def test_a_terminal_gets_a_bar_and_quiet_silences_it(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    code, _, _ = run_mbrl("collect", "cartpole", "--out", str(tmp_path / "a.npz"), "--n-traj", "3")
    assert code == 0
    assert "collect cartpole" in terminal.getvalue() and "3/3" in terminal.getvalue()
    terminal.seek(0)
    terminal.truncate()
    assert run_mbrl("collect", "cartpole", "--out", str(tmp_path / "b.npz"), "--n-traj", "3",
                    "--quiet")[0] == 0
    assert terminal.getvalue() == ""


def test_evaluate_ticks_per_control_step(tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    model = save_checkpoint(DynamicsModel(4, 1, [8]), tmp_path / "m.pt",
                            metadata={"task": "cartpole"})
    ticks: list[int] = []
    import mbrl.progress

    real = mbrl.progress.bar

    def counting_bar(*args: object, **kwargs: object) -> object:
        progress = real(*args, **kwargs)  # type: ignore[arg-type]
        update = progress.update

        def tick(n: int = 1) -> object:
            ticks.append(n)
            return update(n)

        progress.update = tick
        return progress

    monkeypatch.setattr(mbrl.progress, "bar", counting_bar)
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    results = evaluate("cartpole", model, PlanConfig(horizon=2, iterations=1, samples=4),
                       episodes=2, eval_seed=1000, max_steps=3)
    steps = sum(r.steps for r in results)
    assert ticks.count(1) == steps == 6  # one tick after every control step, not per episode
    assert f"{steps}/{steps}" in terminal.getvalue() and "step" in terminal.getvalue()
