"""Episodes the env ends early: the schema's `success` key, reported per episode, and an
`always` spec not counted as satisfied when the env ended the episode as a failure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from mbrl.envs import TaskAdapter
from mbrl.episode import EpisodeResult, claims_every_step, run_episode
from mbrl.planning import RandomPlanner
from mbrl.report import summarise
from mbrl.spec import compile_kernel
from stlc import check, parse


class Crashing(gym.Env[np.ndarray, np.ndarray]):
    """x grows by 0.1 a step; the env crashes (terminates, `info["crashed"]`) at step 3,
    although x stays far below any threshold a spec here names."""

    observation_space = gym.spaces.Box(-10.0, 10.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {"crashed": False}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.t += 1
        crashed = self.t == 3
        return (np.array([0.1 * self.t], np.float32), 1.0, crashed, False,
                {"crashed": crashed})


gym.register("test/Crashing-v0", entry_point=Crashing, max_episode_steps=10)


def _adapter(tmp_path: Path, spec: str, success: str | None) -> TaskAdapter:
    schema = tmp_path / "crash.schema.toml"
    schema.write_text('name = "crash"\nenv = "test/Crashing-v0"\n'
                      + (f'success = "{success}"\n' if success else "")
                      + '\n[[signals]]\nname = "x"\nsource = "obs[0]"\n', encoding="utf-8")
    (tmp_path / "crash.stl").write_text(f"schema crash\nspec s = {spec}\n", encoding="utf-8")
    return TaskAdapter.from_schema(schema, tmp_path / "crash.stl")


@pytest.mark.parametrize(("spec", "success", "satisfied"), [
    ("always (x < 5)", "not info.crashed", False),     # the steps `always` demands never ran
    ("always (x < 5)", None, True),                    # no success key: no failure known
    ("eventually (x > 0.25)", "not info.crashed", True),  # reached before the crash
    ("always (x < 5) and eventually (x > 0.25)", "not info.crashed", False),
])
def test_an_episode_the_env_ends_as_a_failure(tmp_path: Path, spec: str, success: str | None,
                                              satisfied: bool) -> None:
    adapter = _adapter(tmp_path, spec, success)
    result = run_episode(adapter, RandomPlanner(adapter, 0), compile_kernel(adapter), seed=0)
    assert result.steps == 3 and result.terminated
    assert result.robustness > 0  # on the steps that ran, the terminal state included
    assert result.success is (None if success is None else False)
    assert result.satisfied is satisfied
    row = result.row()
    assert row["terminated"] is True and row["satisfied"] is satisfied
    summary = summarise([result])
    assert (summary["satisfied"], summary["terminated"]) == (int(satisfied), 1)


def test_success_key_reads_the_last_info(tmp_path: Path) -> None:
    adapter = _adapter(tmp_path, "always (x < 5)", "info.crashed")
    assert adapter.episode_success({"crashed": True}, np.zeros((2, 1))) is True
    assert adapter.episode_success({}, np.zeros((2, 1))) is None  # not reported: unknown


def test_which_specs_claim_every_step() -> None:
    def spec(text: str) -> object:
        return check(parse(f"signal x: float\nspec s = {text}")).spec("s")

    assert claims_every_step(spec("always (x < 1)"))
    assert claims_every_step(spec("G[0, inf] (x < 1) and F (x > 0)"))
    assert not claims_every_step(spec("always[0, 5] (x < 1)"))
    assert not claims_every_step(spec("eventually (x > 0) or always (x < 1)"))
    assert not EpisodeResult(0, 1, 0.0, 1.0, False, 0.0, np.zeros((2, 1)),
                             np.zeros((1, 1))).failed_early  # not terminated
