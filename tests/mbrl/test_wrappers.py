"""The robustness wrapper: a valid gymnasium env whose info/reward follow the spec."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from mbrl.envs import available_tasks
from mbrl.wrappers import RobustnessWrapper


@pytest.mark.parametrize("task", available_tasks())
def test_wrapped_env_passes_check_env(task: str) -> None:
    from gymnasium.utils.env_checker import check_env

    try:
        env = RobustnessWrapper.for_task(task, reward="delta")
    except ImportError as exc:  # an optional env dependency is missing
        pytest.skip(str(exc))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("mode", ["env", "robustness", "delta"])
def test_rewards_follow_the_spec(mode: str) -> None:
    env = RobustnessWrapper.for_task("cartpole", reward=mode)
    obs, info = env.reset(seed=0)
    rows = [obs]
    rewards, env_rewards, rhos = [], [], [info["robustness"]]
    rng = np.random.default_rng(0)
    while True:
        obs, r, terminated, truncated, info = env.step(int(rng.integers(2)))
        rows.append(obs)
        rewards.append(float(r))
        env_rewards.append(info["env_reward"])
        rhos.append(info["robustness"])
        if terminated or truncated:
            break
    traj = np.stack(rows).astype(np.float64)
    # the spec is always(|x| < 0.1 and |theta| < 12 deg): its robustness so far is a running min
    margin = np.minimum(0.1 - np.abs(traj[:, 0]), np.deg2rad(12) - np.abs(traj[:, 2]))
    np.testing.assert_allclose(rhos, np.minimum.accumulate(margin), rtol=1e-6)
    if mode == "env":
        assert rewards == env_rewards
    elif mode == "robustness":
        np.testing.assert_allclose(rewards, rhos[1:])
    else:
        assert sum(rewards) == pytest.approx(rhos[-1] - rhos[0])
    env.close()


def test_bad_mode_is_rejected() -> None:
    with pytest.raises(ValueError, match="reward must be one of"):
        RobustnessWrapper.for_task("cartpole", reward="sum")


def test_the_wrapper_docstring_example_runs() -> None:
    import doctest

    import mbrl.wrappers.robustness as module

    result = doctest.testmod(module, verbose=False)
    assert result.attempted >= 4 and result.failed == 0


def test_wrappers_without_gymnasium_name_the_pip_line() -> None:
    import subprocess
    import sys

    code = ("import sys; sys.modules['gymnasium'] = None\n"
            "try:\n    import mbrl.wrappers\n"
            "except ImportError as exc:\n    print(type(exc).__name__, exc)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == ("MissingExtraError `mbrl.wrappers` needs `gymnasium`, which is not "
                           "installed: pip install 'stlc[mbrl]'")


def test_robustness_before_reset_is_a_clear_error() -> None:
    env = RobustnessWrapper.for_task("cartpole")
    with pytest.raises(RuntimeError, match="reset"):
        env.robustness()


def test_a_compiled_kernel_streams_and_gives_the_prefix_robustness() -> None:
    """With a compiled kernel the wrapper keeps a monitor (O(the spec's windows) a step, not
    the prefix); its robustness equals the kernel on the whole prefix, step by step, for a
    spec with bounded and unbounded, future and past operators."""
    import gymnasium as gym

    import stlc

    spec = stlc.check(stlc.parse(
        "signal c: float\nsignal s: float\nsignal w: float\n"
        "spec mixed = (eventually (always[0, 5] (c > 0.5)) or historically[0, 3] (w > -1))"
        " and (s < 0.9) until[0, 30] (abs(w) < 0.5)")).spec("mixed")
    kernel = stlc.compile(spec)
    streamed = RobustnessWrapper(gym.make("Pendulum-v1"), kernel, signals=lambda obs: obs,
                                 reward="delta")
    replayed = RobustnessWrapper(gym.make("Pendulum-v1"), lambda trace: kernel(trace),
                                 signals=lambda obs: obs, reward="delta")
    _, a = streamed.reset(seed=3)
    _, b = replayed.reset(seed=3)
    assert a["robustness"] == b["robustness"]
    held = []
    rng = np.random.default_rng(0)
    for _ in range(200):
        action = rng.uniform(-2, 2, size=1).astype(np.float32)
        _, ra, *_, a = streamed.step(action)
        _, rb, *_, b = replayed.step(action)
        assert a["robustness"] == b["robustness"] and ra == rb
        held.append(streamed._monitor.buffered)
    assert streamed._rows == [] and max(held) == held[-1] == held[50]
