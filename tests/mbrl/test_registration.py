"""Gymnasium's convention: importing `mbrl` registers its ids, and `make` loads the env.

Each check runs in a fresh interpreter, as a user's script would, so no test's imports help.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("highway_env")


def _fresh(code: str) -> str:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_make_with_module_prefix_in_a_fresh_interpreter() -> None:
    out = _fresh(
        "import gymnasium\n"
        "env = gymnasium.make('mbrl:stlc/ACC-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "obs, *_ = env.step(env.action_space.sample())\n"
        "print(env.spec.id, env.spec.max_episode_steps, obs.shape)\n")
    assert out.split() == ["stlc/ACC-v0", "200", str(tuple(obs_shape()))]


def obs_shape() -> tuple[int, ...]:
    import gymnasium

    import mbrl  # noqa: F401

    env = gymnasium.make("stlc/ACC-v0")
    try:
        return tuple(env.observation_space.shape or ())
    finally:
        env.close()


def test_register_envs_then_make_parking() -> None:
    out = _fresh(
        "import gymnasium as gym, mbrl\n"
        "gym.register_envs(mbrl)\n"
        "env = gym.make('stlc/Parking-v0')\n"
        "env.reset(seed=0)\n"
        "print(env.spec.max_episode_steps, env.unwrapped.config['duration'],"
        " env.unwrapped.config['add_walls'])\n")
    assert out.split() == ["100", "20", "False"]


def test_import_registers_without_importing_heavy_modules() -> None:
    out = _fresh(
        "import sys, gymnasium, mbrl\n"
        "print(sorted(i for i in gymnasium.registry if i.startswith('stlc/')))\n"
        "print([m for m in ('torch', 'highway_env', 'numba', 'mbrl.envs.acc',"
        " 'mbrl.envs.parking', 'mbrl.envs.autotrans')"
        " if m in sys.modules])\n")
    registered, heavy = out.strip().splitlines()
    assert registered == ("['stlc/ACC-v0', 'stlc/AutoTrans-v0', 'stlc/OneHot-v0', "
                          "'stlc/Parking-v0']")
    assert heavy == "[]"


def test_each_make_gets_its_own_config() -> None:
    """The registered kwargs are copied: one env changing its config leaves the next alone."""
    import gymnasium

    import mbrl  # noqa: F401

    first = gymnasium.make("stlc/Parking-v0")
    first.unwrapped.config["duration"] = 1
    second = gymnasium.make("stlc/Parking-v0")
    try:
        assert second.unwrapped.config["duration"] == 20
    finally:
        first.close()
        second.close()
