"""docs/own-task.md, followed as a new user would, with tiny budgets where it runs things."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from mbrl.config import flag_fields
from stlc import check, parse
from stlc.cli import main as stlc_main
from tests.mbrl.mbrl_cli import run_mbrl

ROOT = Path(__file__).resolve().parents[2]
PAGE = (ROOT / "docs" / "own-task.md").read_text(encoding="utf-8")
EXAMPLE = ROOT / "examples" / "own_tasks" / "pendulum"
FIELDS = {name for _, name, _, _ in flag_fields()}


def blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", PAGE, flags=re.S)


def test_the_tutorial_from_an_empty_folder(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    # 1. mbrl init, as the page shows it
    code, out, err = run_mbrl("init", "Pendulum-v1", "--out", "my_task")
    assert code == 0, err
    assert out.startswith("wrote my_task/pendulum.schema.toml\nwrote my_task/pendulum.stl\n")
    schema = Path("my_task/pendulum.schema.toml").read_text()
    shown = blocks("toml")[0]
    assert shown.split("[[signals]]")[0].strip() in schema  # the page shows what init writes
    # 2. rename the signals as step 2 says
    for old, new in (("obs_0", "cos_theta"), ("obs_1", "sin_theta"), ("obs_2", "theta_dot")):
        schema = schema.replace(f'name = "{old}"', f'name = "{new}"')
    Path("my_task/pendulum.schema.toml").write_text(schema)
    # 3. the spec of the page
    (spec,) = blocks("stl")[:1]
    Path("my_task/pendulum.stl").write_text(spec)
    assert stlc_main(["check", "my_task/pendulum.stl"]) == 0
    assert spec.strip() in (EXAMPLE / "pendulum.stl").read_text()  # the example is the page's
    # 4. run it (tiny budgets)
    code, out, err = run_mbrl("run", "my_task/pendulum.stl", "--n-traj", "2", "--max-epochs",
                              "1", "--episodes", "1", "--episode-steps", "4", "--samples", "8",
                              "--horizon", "3", "--iterations", "1", "--quiet")
    assert code == 0, err
    assert out.startswith("settings: mbrl/configs/default.toml (the defaults of a task without "
                          "its own)")
    assert "results in runs/pendulum/" in out
    for name in ("results.md", "results.json", "trajectories.npz", "episodes.png"):
        assert (tmp_path / "runs" / "pendulum" / "eval" / name).is_file()
    # the Python block, with tiny settings in place of the page's
    python = next(b for b in blocks("python") if "mbrl.Task.from_spec" in b)
    python = python.replace("horizon=30, n_traj=400",
                            "horizon=3, n_traj=2, max_epochs=1, samples=8, iterations=1, "
                            "episodes=1, episode_steps=3")
    assert "episode_steps=3" in python
    exec(compile(python, "docs/own-task.md", "exec"), {})


def test_the_error_the_page_shows(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import shutil

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("NO_COLOR", "1")
    shutil.copytree(EXAMPLE, "my_task")
    schema = Path("my_task/pendulum.schema.toml")
    schema.write_text(schema.read_text().replace('source = "obs[2]"', 'source = "obs[7]"'))
    code, _, err = run_mbrl("run", "my_task/pendulum.stl")
    assert code == 1
    shown = re.search(r"```text\n(error\[E0401\].*?)```", PAGE, flags=re.S)
    assert shown is not None
    assert err.startswith(shown.group(1))


def test_the_guide_for_a_short_horizon_planner_checks() -> None:
    section = PAGE.split("## Writing specs for a short-horizon planner")[1].split("\n## ")[0]
    specs = re.findall(r"```stl\n(.*?)```", section, flags=re.S)
    assert specs, "the guide shows a spec"
    for spec in specs:
        program = check(parse("\n".join(line.strip() for line in spec.splitlines())))
        assert program.specs
    for flag in re.findall(r"`(--[a-z-]+)", section):  # every flag it names exists
        assert flag.removeprefix("--").replace("-", "_") in FIELDS, flag
