"""A user's env that fails, and names `mbrl init` is given: a clear error and exit 1 or 2, never
101 or a traceback (issue 30, items 6, 10 and 11).

Each env lives in a module written into the test's temporary folder under a fresh name (so no
two tests share an import or a registry entry), imported by Gymnasium through `module:Id`.
"""

from __future__ import annotations

import itertools
import textwrap
from collections.abc import Iterator
from pathlib import Path

import gymnasium as gym
import pytest

from tests.mbrl.mbrl_cli import run_mbrl

_COUNT = itertools.count()

ENVS = """
import gymnasium as gym
import numpy as np
from gymnasium import spaces


class Good(gym.Env):
    def __init__(self):
        self.observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2, np.float32), {}

    def step(self, action):
        return np.zeros(2, np.float32), 0.0, False, True, {}


class Raises(Good):
    def __init__(self):
        raise RuntimeError("constructor boom")


class NanBox(Good):
    def __init__(self):
        # Box itself refuses NaN bounds: the constructor raises ValueError
        self.observation_space = spaces.Box(np.array([np.nan, 0.0]), np.array([1.0, 1.0]))


class NanBounds(Good):
    def __init__(self):
        super().__init__()
        self.observation_space.low[0] = np.nan  # set after Box's own check


class NanAction(Good):
    def __init__(self):
        super().__init__()
        self.action_space.high[0] = np.nan


class ResetRaises(Good):
    def reset(self, seed=None, options=None):
        raise ValueError("reset boom")


class StepRaises(Good):
    def step(self, action):
        raise ZeroDivisionError("step boom")


class WrongObs(Good):
    def step(self, action):
        return np.zeros(3, np.float32), 0.0, False, True, {}


class CloseRaises(Good):
    def close(self):
        raise OSError("close boom")


class MultiDisc(Good):
    def __init__(self):
        super().__init__()
        self.action_space = spaces.MultiDiscrete([3, 2])


for _cls in (Good, Raises, NanBox, NanBounds, NanAction, ResetRaises, StepRaises, MultiDisc,
             WrongObs, CloseRaises):
    gym.register(f"{__name__}/{_cls.__name__}-v0", entry_point=_cls, max_episode_steps=5)
gym.register(f"{__name__}/Always-v0", entry_point=Good)  # its default name is a reserved word
"""


@pytest.fixture
def envs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    """A fresh module of hostile envs on the path; yields its name."""
    module = f"hostile_envs_{next(_COUNT)}"
    folder = tmp_path / "site"
    folder.mkdir()
    (folder / f"{module}.py").write_text(ENVS, encoding="utf-8")
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.chdir(tmp_path)
    yield module
    for env_id in [k for k in gym.registry if k.startswith(f"{module}/")]:
        del gym.registry[env_id]


def one_line_error(code: int, err: str, expected_code: int = 2) -> str:
    assert code == expected_code, err
    assert "Traceback" not in err and "internal error" not in err, err
    if expected_code == 2:
        assert err.startswith("mbrl: error: ") and err.count("\n") == 1, err
    return err


def schema_for(module: str, cls: str, folder: Path) -> Path:
    """A schema and spec for `module:module/cls-v0`, written by hand (no `mbrl init`)."""
    folder.mkdir(exist_ok=True)
    (folder / "t.schema.toml").write_text(textwrap.dedent(f"""\
        name = "t"
        env = "{module}:{module}/{cls}-v0"

        [[signals]]
        name = "x"
        source = "obs[0]"
    """), encoding="utf-8")
    spec = folder / "t.stl"
    spec.write_text("schema t\n\nspec s = always (x < 2)\n", encoding="utf-8")
    return spec


# -- the env fails while it is made: `init` exit 2, the other commands E0401 (exit 1) ---------
@pytest.mark.parametrize(("cls", "why"), [
    ("Raises", "its code raised RuntimeError at hostile_envs_"),
    ("NanBox", "its code raised ValueError at "),
])
def test_a_constructor_that_raises(cls: str, why: str, envs: str, tmp_path: Path) -> None:
    env_id = f"{envs}:{envs}/{cls}-v0"
    err = one_line_error(*run_mbrl("init", env_id, "--out", "out")[::2])
    assert f"cannot make `{env_id}`: {why}" in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
    spec = schema_for(envs, cls, tmp_path / "task")
    code, _, err = run_mbrl("collect", str(spec), "--n-traj", "2", "--quiet")
    one_line_error(code, err, expected_code=1)
    assert err.startswith("error[E0401]: invalid schema: cannot make ")
    assert "t.schema.toml:2:1" in err


def test_a_module_that_raises_on_import(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    folder = tmp_path / "site"
    folder.mkdir()
    module = f"hostile_import_{next(_COUNT)}"
    (folder / f"{module}.py").write_text("raise RuntimeError('import boom')\n")
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.chdir(tmp_path)
    err = one_line_error(*run_mbrl("init", f"{module}:X-v0", "--out", "out")[::2])
    assert f"its code raised RuntimeError at {module}.py:1: import boom" in err
    spec = schema_for(module, "X", tmp_path / "task")
    code, _, err = run_mbrl("collect", str(spec), "--n-traj", "2", "--quiet")
    one_line_error(code, err, expected_code=1)
    assert err.startswith("error[E0401]: invalid schema: cannot make ") and "import boom" in err


@pytest.mark.parametrize("entry", ["no_such_module_anywhere:X-v0", "imported/Missing-v0"])
def test_a_schema_whose_module_cannot_be_imported(entry: str, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    if entry.startswith("imported/"):  # registered, but its entry point's module is missing
        gym.register(entry, entry_point="no_such_module_anywhere_either:Env")
    try:
        folder = tmp_path / "task"
        folder.mkdir()
        (folder / "t.schema.toml").write_text(
            f'name = "t"\nenv = "{entry}"\n\n[[signals]]\nname = "x"\nsource = "obs[0]"\n')
        (folder / "t.stl").write_text("schema t\n\nspec s = always (x < 2)\n")
        code, _, err = run_mbrl("collect", str(folder / "t.stl"), "--n-traj", "2", "--quiet")
    finally:
        gym.registry.pop(entry, None)
    one_line_error(code, err, expected_code=1)
    assert err.startswith("error[E0401]: invalid schema: cannot make ")
    assert "no_such_module_anywhere" in err and "ModuleNotFoundError" not in err


# -- the env fails while it runs: exit 2, the env and the call named -------------------------
@pytest.mark.parametrize(("cls", "call", "kind", "message"), [
    ("ResetRaises", "reset", "ValueError", "reset boom"),
    ("StepRaises", "step", "ZeroDivisionError", "step boom"),
])
def test_an_env_that_raises_in_collect(cls: str, call: str, kind: str, message: str,
                                       envs: str, tmp_path: Path) -> None:
    spec = schema_for(envs, cls, tmp_path / "task")
    code, _, err = run_mbrl("collect", str(spec), "--n-traj", "2", "--quiet",
                            "--out", str(tmp_path / "d.npz"))
    one_line_error(code, err)
    assert err.startswith(f"mbrl: error: the env `{envs}:{envs}/{cls}-v0` raised {kind} in "
                          f"`{call}` at {envs}.py:")
    assert err.rstrip().endswith(message)
    assert not (tmp_path / "d.npz").exists()


@pytest.mark.parametrize(("cls", "message"), [
    ("WrongObs", "returned an observation of 3 entries; its observation space has 2 (obs[0..1])"),
    ("CloseRaises", "raised OSError in `close` at "),
])
def test_an_env_that_breaks_its_own_contract_in_collect(cls: str, message: str, envs: str,
                                                        tmp_path: Path) -> None:
    spec = schema_for(envs, cls, tmp_path / "task")
    code, _, err = run_mbrl("collect", str(spec), "--n-traj", "2", "--quiet",
                            "--out", str(tmp_path / "d.npz"))
    one_line_error(code, err)
    assert err.startswith(f"mbrl: error: the env `{envs}:{envs}/{cls}-v0` {message}"), err
    assert not (tmp_path / "d.npz").exists()
    if cls == "CloseRaises":  # `mbrl init` closes the env it made too
        code, _, err = run_mbrl("init", f"{envs}:{envs}/{cls}-v0", "--out", "out")
        assert one_line_error(code, err).startswith(f"mbrl: error: the env `{envs}:{envs}/"
                                                    f"{cls}-v0` {message}")


# -- spaces `init` must not accept when `collect` refuses them ---------------------------------
@pytest.mark.parametrize(("cls", "why"), [
    ("MultiDisc", "the action space is a MultiDiscrete space; supported: "),
    ("NanAction", "has infinite bounds"),
])
def test_init_refuses_an_action_space_collect_refuses(cls: str, why: str, envs: str,
                                                      tmp_path: Path) -> None:
    err = one_line_error(*run_mbrl("init", f"{envs}:{envs}/{cls}-v0", "--out", "out")[::2])
    assert why in err
    assert not (tmp_path / "out").exists()


def test_nan_observation_bounds_are_left_out(envs: str, tmp_path: Path) -> None:
    code, _, err = run_mbrl("init", f"{envs}:{envs}/NanBounds-v0", "--out", "out")
    assert code == 0, err
    schema = (tmp_path / "out" / "nan_bounds.schema.toml").read_text()
    assert [line for line in schema.splitlines() if line.startswith("bounds")] \
        == ["bounds = [-1.0, 1.0]"]  # obs[0] (low NaN) has none; obs[1] keeps its own
    fill_in_dt(tmp_path / "out" / "nan_bounds.schema.toml")
    code, _, err = run_mbrl("collect", str(tmp_path / "out" / "nan_bounds.stl"), "--n-traj",
                            "2", "--quiet")
    assert code == 0, err


def fill_in_dt(schema: Path) -> None:
    """What the user does after `mbrl init` on an env that does not say its step: write it."""
    lines = schema.read_text().splitlines(keepends=True)
    schema.write_text("".join("dt = 0.05\n" if line.startswith("dt = \"fill in") else line
                              for line in lines))


# -- `mbrl init --name` ---------------------------------------------------------------------------
@pytest.mark.parametrize(("name", "shown"), [
    ("../escaped", "../escaped"),   # a path out of --out
    ('a"b', 'a"b'),                 # a quote that broke the TOML
    ("123", "123"),                 # a spec that failed E0011
    ("a\nb", "a\\nb"),             # file names with a newline; shown escaped
    ("always", "always"),           # a reserved word
    ("x\x1b[2J", "x\\x1b[2J"),      # a terminal escape is never printed raw
    ("a b", "a b"),
])
def test_init_refuses_a_name_a_spec_cannot_use(name: str, shown: str, envs: str,
                                               tmp_path: Path) -> None:
    code, _, err = run_mbrl("init", f"{envs}:{envs}/Good-v0", "--out", "out", "--name", name)
    one_line_error(code, err)
    assert err.startswith(f"mbrl: error: --name `{shown}` is not a name a spec can use after "
                          "`schema`")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["site"]  # nothing written anywhere


def test_a_default_name_that_is_a_reserved_word_gets_a_suffix(envs: str, tmp_path: Path) -> None:
    code, _, err = run_mbrl("init", f"{envs}:{envs}/Always-v0", "--out", "out")
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "always_task.schema.toml", "always_task.stl"]
    fill_in_dt(tmp_path / "out" / "always_task.schema.toml")
    code, _, err = run_mbrl("collect", "out/always_task.stl", "--n-traj", "2", "--quiet")
    assert code == 0, err


def test_a_valid_name_is_used_for_both_files_and_the_schema_line(envs: str,
                                                                  tmp_path: Path) -> None:
    code, _, err = run_mbrl("init", f"{envs}:{envs}/Good-v0", "--out", "out", "--name", "_Mine2")
    assert code == 0, err
    assert (tmp_path / "out" / "_Mine2.stl").read_text().count("\nschema _Mine2\n") == 1
    assert 'name = "_Mine2"' in (tmp_path / "out" / "_Mine2.schema.toml").read_text()


# -- warnings of mbrl's own code paths never reach standard error ----------------------------------
def test_a_unit_with_maths_and_glyphs_the_font_lacks_plots_quietly(envs: str,
                                                                   tmp_path: Path) -> None:
    import warnings

    import numpy as np

    import stlc
    from mbrl.envs import TaskAdapter
    from mbrl.plots import draw_episodes, write_png

    spec = schema_for(envs, "Good", tmp_path / "task")
    schema = spec.with_name("t.schema.toml")
    schema.write_text(schema.read_text() + 'unit = "$\\\\frac$ \\u8c61 \\U0001f600"\n')
    adapter = TaskAdapter.from_schema(schema, spec)
    kernel = stlc.compile(stlc.load(spec).spec(None))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        write_png(draw_episodes(adapter, kernel, [np.zeros((5, 2))]), tmp_path / "e.png")
    assert [str(w.message) for w in caught] == []
    assert (tmp_path / "e.png").read_bytes().startswith(b"\x89PNG")


def test_an_env_that_raises_in_evaluate(envs: str, tmp_path: Path) -> None:
    spec = schema_for(envs, "Good", tmp_path / "task")
    assert run_mbrl("collect", str(spec), "--n-traj", "3", "--quiet", "--out", "d.npz")[0] == 0
    code, _, err = run_mbrl("train", str(spec), "--data", "d.npz", "--out", "m.pt",
                            "--hidden", "4", "--max-epochs", "1", "--quiet")
    assert code == 0, err
    schema = spec.with_name("t.schema.toml")  # the same task, now on an env whose step raises
    schema.write_text(schema.read_text().replace("/Good-v0", "/StepRaises-v0"))
    code, _, err = run_mbrl("evaluate", str(spec), "--model", "m.pt", "--out", "eval",
                            "--episodes", "1", "--horizon", "2", "--samples", "4",
                            "--iterations", "1", "--quiet")
    one_line_error(code, err)
    assert err.startswith(f"mbrl: error: the env `{envs}:{envs}/StepRaises-v0` raised "
                          f"ZeroDivisionError in `step` at {envs}.py:"), err
    assert not (tmp_path / "eval" / "results.json").exists()
