"""Missing optional dependencies: exit 2 with the exact `pip install` line, never a traceback.

Each case runs in a fresh interpreter where the extra's module is blocked
(`sys.modules[name] = None`, which makes `import name` fail as if it were not installed).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from mbrl_cli import mbrl_blocked, run_blocked

from mbrl.extras import EXTRAS, MissingExtraError, missing_extra, require

MBRL_PIP = "pip install 'stlc[mbrl]'"
ENVS_PIP = "pip install 'stlc[envs]'"


def test_help_imports_no_torch(tmp_path: Path) -> None:
    proc = run_blocked([], """
        import contextlib, io, sys
        from mbrl.cli import main
        for argv in (["--help"], ["run", "--help"], ["reproduce", "--help"]):
            with contextlib.redirect_stdout(io.StringIO()) as out:
                assert main(argv) == 0, argv
            assert "usage: mbrl" in out.getvalue()
        print("torch" in sys.modules, "cma" in sys.modules)
    """, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["False", "False"]


def test_help_works_with_torch_blocked(tmp_path: Path) -> None:
    proc = mbrl_blocked(["torch"], ["run", "--help"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "planning horizon H in steps" in proc.stdout and proc.stderr == ""


@pytest.mark.parametrize(("blocked", "argv"), [
    ("torch", ["collect", "cartpole", "--n-traj", "1"]),
    ("cma", ["train", "cartpole"]),
    ("gymnasium", ["evaluate", "cartpole"]),
    ("tqdm", ["run", "cartpole"]),
    ("matplotlib", ["reproduce", "--tasks", "cartpole"]),
])
def test_commands_without_the_mbrl_extra(blocked: str, argv: list[str], tmp_path: Path) -> None:
    proc = mbrl_blocked([blocked], argv, tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == (f"mbrl: error: `mbrl {argv[0]}` needs `{blocked}`, which is not "
                           f"installed: {MBRL_PIP}\n")
    assert list(tmp_path.iterdir()) == []  # refused before any work


@pytest.mark.parametrize(("task", "blocked"), [
    ("acc", "highway_env"), ("parking", "highway_env"),
    ("fetchreach", "gymnasium_robotics"), ("fetchreach", "mujoco"),
])
def test_tasks_without_the_envs_extra(task: str, blocked: str, tmp_path: Path) -> None:
    proc = mbrl_blocked([blocked], ["collect", task, "--n-traj", "1", "--quiet"], tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == (f"mbrl: error: the `{task}` task needs `{blocked}`, which is not "
                           f"installed: {ENVS_PIP}\n")


def test_demo_without_torch(tmp_path: Path) -> None:
    proc = run_blocked(["torch"], """
        from mbrl.demo import main
        raise SystemExit(main(["--run-dir", "r"]))
    """, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().endswith(MBRL_PIP) and "Traceback" not in proc.stderr


def test_require_and_missing_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    import math

    assert require("math", extra="mbrl") is math
    monkeypatch.setitem(__import__("sys").modules, "highway_env", None)
    with pytest.raises(MissingExtraError) as caught:
        require("highway_env", extra="envs", by="the `acc` task")
    assert isinstance(caught.value, ImportError) and caught.value.pip == ENVS_PIP
    assert str(caught.value) == ("the `acc` task needs `highway_env`, which is not installed: "
                                 f"{ENVS_PIP}")
    deep = ModuleNotFoundError("No module named 'mujoco'", name="mujoco")
    assert str(missing_extra(deep, by="x")) == \
        f"x needs `mujoco`, which is not installed: {ENVS_PIP}"
    assert missing_extra(ModuleNotFoundError("no", name="not_an_extra")) is None
    assert missing_extra(ValueError("x")) is None


def test_every_extra_named_exists_in_pyproject() -> None:
    import tomllib

    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    extras = tomllib.loads(pyproject.read_text())["project"]["optional-dependencies"]
    assert set(EXTRAS.values()) <= set(extras)


def test_plots_without_matplotlib(tmp_path: Path) -> None:
    proc = run_blocked(["matplotlib"], """
        from mbrl.plots import main
        raise SystemExit(main(["cartpole", "x=.", "--out", "fig"]))
    """, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr == ("mbrl.plots: error: `python -m mbrl.plots` needs `matplotlib`, which "
                           f"is not installed: {MBRL_PIP}\n")
    assert list(tmp_path.iterdir()) == []
