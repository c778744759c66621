"""Bring your own env and spec: a schema and a `.stl` file are all a user writes.

End to end (tiny budgets) on envs no shipped task uses, through the real CLI, with the files of
`examples/own_tasks/` (written as docs/own-task.md tells a user to write them); `mbrl init`;
the Python API; and every bad input the issue names, each a located error before any work.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from mbrl.envs import TaskAdapter, get_adapter
from tests.mbrl.mbrl_cli import run_mbrl

ROOT = Path(__file__).resolve().parents[2]
OWN = ROOT / "examples" / "own_tasks"
COLLECT = ("--n-traj", "3", "--quiet")
TRAIN = ("--max-epochs", "2", "--quiet")
PLAN = ("--episodes", "1", "--episode-steps", "6", "--samples", "16", "--horizon", "4",
        "--iterations", "2", "--quiet")
TINY = (*COLLECT, *TRAIN, *PLAN[:-1])


def copy_task(name: str, tmp_path: Path) -> Path:
    """The example task's two files in a fresh folder (the test may change them)."""
    folder = tmp_path / name
    shutil.copytree(OWN / name, folder)
    return folder / f"{name}.stl"


# -- end to end ----------------------------------------------------------------------------------
@pytest.mark.parametrize(("task", "extra"), [
    ("acrobot", ()),                       # Discrete(3) actions
    ("reacher", ("--spec", "reach")),      # a MuJoCo env; the file holds two specs
    ("pendulum", ()),                      # Box actions, a spec in seconds
])
def test_mbrl_run_on_a_users_own_files(task: str, extra: tuple[str, ...], tmp_path: Path,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    if task == "reacher":
        pytest.importorskip("mujoco")
        monkeypatch.setenv("MUJOCO_GL", "egl")
    spec = copy_task(task, tmp_path)
    monkeypatch.chdir(tmp_path)
    code, out, err = run_mbrl("run", str(spec), *extra, *TINY)
    assert code == 0, err
    assert out.startswith("settings: mbrl/configs/default.toml (the defaults of a task without "
                          "its own), then --n-traj --max-epochs")
    report = json.loads((tmp_path / "runs" / task / "eval" / "results.json").read_text())
    assert report["summary"]["episodes"] == 1
    (episode,) = report["episodes"]
    assert episode["steps"] == 6 and np.isfinite(episode["robustness"])
    # the episode's robustness is the spec's on the executed states, recomputed here
    import stlc

    states = np.load(tmp_path / "runs" / task / "eval" / "trajectories.npz")["ep0_states"]
    adapter = get_adapter(str(spec))
    spec_name = extra[1] if extra else None
    kernel = stlc.compile(stlc.load(spec).spec(spec_name))
    assert float(kernel(adapter.signals(states.astype(np.float64)))) == pytest.approx(
        episode["robustness"], abs=1e-9)


def test_stages_one_by_one_and_a_shipped_name_still_works(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    spec = copy_task("acrobot", tmp_path)
    monkeypatch.chdir(tmp_path)
    assert run_mbrl("collect", str(spec), *COLLECT)[0] == 0
    assert (tmp_path / "runs" / "acrobot" / "dataset.npz").is_file()
    assert run_mbrl("train", str(spec), *TRAIN)[0] == 0
    code, _, err = run_mbrl("evaluate", str(spec), *PLAN)
    assert code == 0, err
    # a model of one task is refused for another
    code, _, err = run_mbrl("evaluate", "cartpole", "--model",
                            str(tmp_path / "runs" / "acrobot" / "model.pt"), *PLAN)
    assert code == 2 and "model of task `acrobot`" in err


def test_the_python_api(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import mbrl

    spec = copy_task("acrobot", tmp_path)
    task = mbrl.Task.from_spec(spec, n_traj=2, max_epochs=1, horizon=3, samples=8,
                               iterations=1, episode_steps=4)
    assert task.config.plan.horizon == 3 and task.config.collect.n_traj == 2
    data = task.collect()
    model = task.train(data)
    (episode,) = task.evaluate(model, episodes=1)
    assert episode.steps == 4 and np.isfinite(episode.robustness)
    assert "| ours | 2 | 1 | 8 | 3 |" in task.table([episode])
    action = task.planner(model).act(data.states[0])
    assert task.adapter.env_action(action) in (0, 1, 2)
    with pytest.raises(TypeError, match="unknown settings horizn"):
        mbrl.Task.from_spec(spec, horizn=3)


def test_discrete_actions_feed_the_model_what_the_env_applied(tmp_path: Path) -> None:
    adapter = get_adapter(str(copy_task("acrobot", tmp_path)))
    assert type(adapter) is TaskAdapter
    assert (adapter.action_low.tolist(), adapter.action_high.tolist()) == ([-1.0], [1.0])
    a = np.array([[-0.9], [-0.2], [0.1], [0.8]], dtype=np.float32)
    assert [adapter.env_action(x) for x in a] == [0, 1, 1, 2]
    np.testing.assert_array_equal(adapter.model_action(a), [[-1.0], [0.0], [0.0], [1.0]])


def test_dict_observation_with_observation_keys(tmp_path: Path) -> None:
    """A Dict observation: `source = "key[i]"`, and `observation_keys` orders the state."""
    pytest.importorskip("highway_env")
    folder = tmp_path / "park"
    folder.mkdir()
    (folder / "park.schema.toml").write_text(
        'name = "park"\nenv = "stlc/Parking-v0"\nmax_episode_steps = 20\n'
        'observation_keys = ["desired_goal", "observation"]\n'
        '[[signals]]\nname = "x"\nsource = "observation[0]"\n'
        '[[signals]]\nname = "gx"\nsource = "desired_goal[0]"\n')
    (folder / "park.stl").write_text("schema park\nspec near = eventually (abs(x - gx) < 0.02)\n")
    adapter = get_adapter(str(folder / "park.stl"))
    assert adapter.blocks == (("desired_goal", 6), ("observation", 6))
    assert adapter.signal_index.tolist() == [6, 0]
    assert adapter.time_limit == 20
    env = adapter.make_env(0)
    obs, _ = env.reset(seed=0)
    env.close()
    state = adapter.state_from_obs(obs)
    assert state[6] == np.float32(obs["observation"][0])


# -- mbrl init -----------------------------------------------------------------------------------
def test_init_writes_files_that_check_and_run(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    from stlc.cli import main as stlc_main

    monkeypatch.chdir(tmp_path)
    code, _, err = run_mbrl("init", "Acrobot-v1", "--out", "mine")
    assert code == 0, err
    schema = (tmp_path / "mine" / "acrobot.schema.toml").read_text()
    assert 'env = "Acrobot-v1"' in schema and "dt = 0.2" in schema
    assert "max_episode_steps = 500" in schema and 'source = "obs[5]"' in schema
    assert "bounds = [-12.566371, 12.566371]" in schema  # float32's 4 pi, without its noise
    assert "dt = 0.2     # seconds per step, from the env's `dt`" in schema
    assert stlc_main(["check", "mine/acrobot.stl"]) == 0
    assert run_mbrl("run", "mine/acrobot.stl", *TINY)[0] == 0
    # never over a file that exists
    before = (tmp_path / "mine" / "acrobot.stl").read_text()
    code, _, err = run_mbrl("init", "Acrobot-v1", "--out", "mine")
    assert code == 2 and "already exists" in err
    assert (tmp_path / "mine" / "acrobot.stl").read_text() == before


def test_init_bad_input(tmp_path: Path) -> None:
    code, _, err = run_mbrl("init", "Acrobt-v1", "--out", str(tmp_path / "x"))
    assert code == 2 and "Did you mean: `Acrobot`?" in err
    code, _, err = run_mbrl("init", "Pendulum-v1", "--out", str(tmp_path / "x"),
                            "--env-kwargs", "{ g = ")
    assert code == 2 and "--env-kwargs must be a TOML inline table" in err
    code, _, err = run_mbrl("init", "Pendulum-v1", "--out", str(tmp_path / "x"),
                            "--env-kwargs", "{ gravity = 9.8 }")
    assert code == 2 and "keyword arguments" in err
    assert not (tmp_path / "x").exists()
    code, _, err = run_mbrl("init", "Pendulum-v1", "--out", str(tmp_path / "x"),
                            "--env-kwargs", "{ g = 3.7 }", "--name", "mars")
    assert code == 0, err
    assert "env_kwargs = { g = 3.7 }" in (tmp_path / "x" / "mars.schema.toml").read_text()
    assert get_adapter(str(tmp_path / "x" / "mars.stl")).make_env().unwrapped.g == 3.7


# -- bad input: located, exit 1 or 2, before anything is collected -------------------------------
def _run_bad(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, schema_edit: tuple[str, str],
             spec_text: str | None = None) -> tuple[int, str]:
    spec = copy_task("pendulum", tmp_path)
    schema = spec.with_name("pendulum.schema.toml")
    old, new = schema_edit
    text = schema.read_text()
    assert old in text
    schema.write_text(text.replace(old, new))
    if spec_text is not None:
        spec.write_text(spec_text)
    monkeypatch.chdir(tmp_path)
    code, _, err = run_mbrl("run", str(spec), *TINY)
    assert not (tmp_path / "runs").exists()  # nothing collected, nothing written
    return code, err


def test_a_source_outside_the_observation(tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    code, err = _run_bad(tmp_path, monkeypatch, ('source = "obs[2]"', 'source = "obs[7]"'))
    assert code == 1
    assert "error[E0401]: invalid schema: signal `theta_dot` reads `obs[7]`, which is not in " \
           "the `Pendulum-v1` observation (obs[0..2])" in err
    assert "pendulum.schema.toml:" in err and '^^^^^^^^' in err  # located, with a caret


def test_an_unknown_env_id(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    code, err = _run_bad(tmp_path, monkeypatch, ('env = "Pendulum-v1"', 'env = "Pendulm-v1"'))
    assert code == 1
    assert "cannot make `Pendulm-v1`" in err and "Did you mean: `Pendulum`?" in err
    assert "pendulum.schema.toml:5:1" in err


def test_an_action_space_the_planner_cannot_search(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    from gymnasium.wrappers import TransformAction

    def multi_discrete() -> gym.Env:  # Pendulum, but with MultiDiscrete actions
        env = gym.make("Pendulum-v1")
        return TransformAction(env, lambda a: np.array([a[0] - 1.0], np.float32),
                               gym.spaces.MultiDiscrete([3, 3]))

    gym.register("test/MultiDiscretePendulum-v0", entry_point=multi_discrete)
    try:
        code, err = _run_bad(tmp_path, monkeypatch,
                             ('env = "Pendulum-v1"', 'env = "test/MultiDiscretePendulum-v0"'))
    finally:
        del gym.registry["test/MultiDiscretePendulum-v0"]
    assert code == 1
    assert "the action space is a MultiDiscrete space; supported:" in err
    assert "Discrete(n) with n >= 2" in err


def test_a_spec_reading_a_signal_the_schema_lacks(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    code, err = _run_bad(tmp_path, monkeypatch, ("", ""),
                         "schema pendulum\nspec s = always (theta > 0)\n")
    assert code == 1 and "error[E0101]: unknown name `theta`" in err
    assert "pendulum.stl:2:" in err


def test_a_spec_with_inline_signals_only(tmp_path: Path) -> None:
    spec = tmp_path / "inline.stl"
    spec.write_text("signal x: float\nspec s = always (x > 0)\n")
    code, _, err = run_mbrl("collect", str(spec), *COLLECT)
    assert code == 1 and "needs a schema file that names the env" in err


def test_a_task_that_is_neither(tmp_path: Path) -> None:
    code, _, err = run_mbrl("collect", str(tmp_path / "nothere.stl"), *COLLECT)
    assert code == 2 and "no spec file" in err
    code, _, err = run_mbrl("collect", "cartpol", *COLLECT)
    assert code == 2 and "did you mean `cartpole`" in err


# -- your own spec for a shipped task --------------------------------------------------------------
def test_own_spec_file_for_a_shipped_task(tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    mine = tmp_path / "mine.stl"
    mine.write_text("schema cartpole\nspec near_center = always (abs(x) < 0.5)\n"
                    "spec upright = always (abs(theta) < 6 deg)\n")
    monkeypatch.chdir(tmp_path)
    code, out, err = run_mbrl("run", "cartpole", "--spec", f"{mine}:upright", *TINY)
    assert code == 0, err
    assert f"spec={mine}:upright" in out
    report = json.loads((tmp_path / "runs" / "cartpole" / "eval" / "results.json").read_text())
    assert report["config"]["plan"]["spec"] == f"{mine}:upright"
    other = tmp_path / "other.stl"
    other.write_text("schema mountaincar\nspec s = eventually (x > 0.4)\n")
    code, _, err = run_mbrl("evaluate", "cartpole", "--spec", str(other), *PLAN)
    assert code == 1 and "error[E0406]" in err and "schema cartpole" in err
    code, _, err = run_mbrl("evaluate", "cartpole", "--spec", f"{mine}:nope", *PLAN)
    assert code == 2 and "nope" in err


def test_the_shipped_spec_file_is_the_shipped_task(tmp_path: Path) -> None:
    adapter = get_adapter(str(ROOT / "specs" / "cartpole.stl"))
    assert type(adapter).__name__ == "CartPoleAdapter" and adapter.spec_name is None
    mine = tmp_path / "cartpole.schema.toml"  # a user's own schema of that name: generic
    shutil.copyfile(ROOT / "specs" / "cartpole.schema.toml", mine)
    (tmp_path / "c.stl").write_text("schema cartpole\nspec s = always (abs(x) < 1)\n")
    assert type(get_adapter(str(tmp_path / "c.stl"))) is TaskAdapter
