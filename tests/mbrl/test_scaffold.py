"""`mbrl init` (`mbrl.scaffold`): the time step read off the env or a placeholder `stlc check`
flags, bounds at the space's precision, a multi-dimensional Box explained, a Discrete
observation offered one-hot, and an id that needs its module."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pytest

import mbrl  # noqa: F401  (registers stlc/OneHot-v0)
from mbrl.envs import get_adapter
from mbrl.scaffold import DT_PLACEHOLDER, describe, env_step
from mbrl.wrappers.one_hot import OneHotObservation
from stlc.cli import main as stlc_main
from tests.mbrl.mbrl_cli import run_mbrl


class Plain(gym.Env[np.ndarray, np.ndarray]):
    """An env that says nothing about its time step; a float32 2 x 3 observation."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}
    observation_space = gym.spaces.Box(np.float32(-0.07), np.float32(0.07), (2, 3), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        return np.zeros((2, 3), np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        return np.zeros((2, 3), np.float32), 0.0, False, False, {}


class Steps(Plain):
    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "render_fps": 25}


class Highway(Plain):
    config: ClassVar[dict[str, Any]] = {"policy_frequency": 5}

    class observation_type:  # highway-env's attribute: its Kinematics observation
        features: ClassVar[list[str]] = ["presence", "x", "y"]


gym.register("test/Plain-v0", entry_point=Plain, max_episode_steps=20)


def test_the_time_step_and_where_it_was_read() -> None:
    assert env_step(gym.make("Pendulum-v1")) == (0.05, "the env's `dt`")
    assert env_step(gym.make("CartPole-v1")) == (0.02, "the env's `tau`")
    assert env_step(Highway()) == (0.2, "1 / the env's `policy_frequency`")
    assert env_step(Steps())[0] == 0.04  # type: ignore[index]
    assert env_step(Plain()) is None


def test_an_env_without_a_step_gets_a_placeholder_check_flags(tmp_path: Path,
                                                               capsys: Any) -> None:
    code, _, err = run_mbrl("init", "test/Plain-v0", "--out", str(tmp_path))
    assert code == 0, err
    schema = (tmp_path / "plain.schema.toml").read_text()
    assert f'dt = "{DT_PLACEHOLDER}"' in schema
    assert stlc_main(["check", str(tmp_path / "plain.stl")]) == 1
    out = capsys.readouterr()
    assert "`dt` is not set" in out.err and "a placeholder to fill in" in out.err
    (tmp_path / "plain.schema.toml").write_text(schema.replace(f'"{DT_PLACEHOLDER}"', "0.1"))
    assert stlc_main(["check", str(tmp_path / "plain.stl")]) == 0


def test_bounds_without_float32_noise_and_a_flattened_box_explained() -> None:
    text = describe("test/Plain-v0", Plain(), "plain", {}).schema_text
    assert "bounds = [-0.07, 0.07]" in text and "0.0700000" not in text
    comments = " ".join(text.replace("\n#", " ").split())
    assert "flattened row-major" in comments
    assert "obs[k] is row k // 3, column k % 3" in comments
    assert 'description = "obs entry 4: [1, 1] of the (2, 3) array"' in text
    named = describe("test/Highway-v0", Highway(), "highway", {}).schema_text
    assert 'name = "y_1"\nsource = "obs[5]"' in named  # feature y of row 1
    assert "named FEATURE_ROW" in " ".join(named.replace("\n#", " ").split())


def test_a_discrete_observation_is_offered_one_hot(tmp_path: Path) -> None:
    code, _, err = run_mbrl("init", "FrozenLake-v1", "--out", str(tmp_path / "x"))
    assert code == 2 and not (tmp_path / "x").exists()
    command = "mbrl init stlc/OneHot-v0 --env-kwargs '{ env_id = \"FrozenLake-v1\" }' " \
              "--name frozen_lake"
    assert command in err
    code, _, err = run_mbrl("init", "stlc/OneHot-v0", "--env-kwargs",
                            '{ env_id = "FrozenLake-v1" }', "--name", "frozen_lake", "--out",
                            str(tmp_path / "x"))
    assert code == 0, err
    adapter = get_adapter(str(tmp_path / "x" / "frozen_lake.stl"))
    env = adapter.make_env(0)
    state = adapter.state_from_obs(env.reset(seed=0)[0])
    assert state.tolist() == [1.0] + [0.0] * 15 and adapter.time_limit == 100
    with pytest.raises(ValueError, match="needs a Discrete observation"):
        OneHotObservation(gym.make("CartPole-v1"))


def test_an_id_that_needs_its_module_says_how_to_write_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def unknown(env_id: str, **kwargs: Any) -> None:  # as before highway_env is imported
        raise gym.error.NameNotFound("Environment `highway` doesn't exist.")

    monkeypatch.setattr(gym, "make", unknown)
    code, _, err = run_mbrl("init", "highway-v0", "--out", str(tmp_path / "x"))
    assert code == 2
    assert err == ("mbrl: error: cannot make `highway-v0`: Environment `highway` doesn't "
                   "exist; `highway-v0` is registered by `highway_env` when it is imported: "
                   "write `highway_env:highway-v0`\n")
    code, _, err = run_mbrl("init", "Acrobt-v1", "--out", str(tmp_path / "x"))
    assert err == ("mbrl: error: cannot make `Acrobt-v1`: Environment `highway` doesn't "
                   "exist.\n")  # no module to name: Gymnasium's own message, unchanged
