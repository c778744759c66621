"""`mbrl falsify` end to end on a toy env: a point x driven by its velocity u in [-1, 1].

x[k+1] = x[k] + 0.1 u[k], x[0] a free parameter in [-0.5, 0.5], 20 steps of 0.1 s, so x stays
within [-2.5, 2.5] whatever the inputs: `always x < 2.6` holds, `always x < 1.5` does not. The
observation is (x, u of the step before), so the input is a schema signal too. The same env
with and without `simulate_batch` exercises the batched path and the Gymnasium step loop.
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pytest
from mbrl_cli import ROOT, run_mbrl

from stlc.cli import main as stlc_main
from stlc.commands.common import IOStreams

DT, STEPS = 0.1, 20
BATCHED, STEPPED = "test/FalsifyToy-v0", "test/FalsifyToyStep-v0"


class PointEnv(gym.Env[np.ndarray, np.ndarray]):
    """The toy: `falsify_parameters` and `simulate_batch` (docs/falsification.md)."""

    observation_space = gym.spaces.Box(-10.0, 10.0, (2,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    falsify_parameters: ClassVar[dict[str, tuple[float, float]]] = {"x0": (-0.5, 0.5)}

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        chosen = (options or {}).get("falsify", {})
        self.state = np.array([float(chosen.get("x0", 0.0)), 0.0])
        return self.state.copy(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        u = float(np.clip(action, -1.0, 1.0)[0])
        self.state = np.array([self.state[0] + DT * u, u])
        return self.state.copy(), 0.0, False, False, {}

    def simulate_batch(self, actions: np.ndarray,
                       parameters: dict[str, np.ndarray]) -> np.ndarray:
        u = np.clip(actions[:, :, 0], -1.0, 1.0).astype(np.float32).astype(np.float64)
        states = np.zeros((len(u), u.shape[1] + 1, 2))
        states[:, 0, 0] = parameters["x0"]
        for k in range(u.shape[1]):  # the step loop's arithmetic, in the same order
            states[:, k + 1, 0] = states[:, k, 0] + DT * u[:, k]
            states[:, k + 1, 1] = u[:, k]
        return states


class SteppedPointEnv(PointEnv):
    simulate_batch = None  # type: ignore[assignment]


def hold_still(state: np.ndarray) -> np.ndarray:
    """A `module:function` controller: always u = 0 (so x stays at x0)."""
    del state
    return np.zeros(1)


@pytest.fixture(autouse=True)
def toy_envs() -> Iterator[None]:
    gym.register(BATCHED, entry_point=PointEnv, max_episode_steps=STEPS)
    gym.register(STEPPED, entry_point=SteppedPointEnv, max_episode_steps=STEPS)
    yield
    del gym.registry[BATCHED], gym.registry[STEPPED]


SPECS = """schema point
spec escape = always x < 1.5
spec far = always x < 2.2
spec holds = always x < 2.6
spec bounded = always (u <= 1 and u >= -1)
"""


def make_task(folder: Path, env: str = BATCHED, specs: str = SPECS) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "point.schema.toml").write_text(f"""name = "point"
env = "{env}"
dt = {DT}

[[signals]]
name = "x"
source = "obs[0]"

[[signals]]
name = "u"
source = "obs[1]"
""")
    spec = folder / "point.stl"
    spec.write_text(specs)
    return spec


def falsify(spec: Path, out: Path, *flags: str) -> tuple[int, str, str]:
    return run_mbrl("falsify", str(spec), "--out", str(out), *flags)


def results(out: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((out / "results.json").read_text())
    return data


@pytest.mark.parametrize("env", [BATCHED, STEPPED])
@pytest.mark.parametrize("optimizer", ["cmaes", "random"])
def test_a_falsifiable_spec_is_falsified_within_budget(tmp_path: Path, env: str,
                                                       optimizer: str) -> None:
    spec = make_task(tmp_path / "task", env)
    out = tmp_path / "out"
    code, stdout, err = falsify(spec, out, "--spec", "escape", "--runs", "3", "--budget",
                                "400", "--optimizer", optimizer, "--quiet")
    assert code == 0, err
    data = results(out)
    assert data["falsification_rate"] == 1.0
    assert [r["seed"] for r in data["runs"]] == [0, 1, 2]
    for run in data["runs"]:
        assert run["falsified"] and run["robustness"] < 0
        assert 1 <= run["simulations"] <= 400
        assert (out / run["counterexample"]).is_file() and (out / run["plot"]).is_file()
    counts = [r["simulations"] for r in data["runs"]]
    assert data["simulations_mean"] == pytest.approx(np.mean(counts))
    assert data["simulations_median"] == np.median(counts)
    assert data["settings"]["batched"] == (env == BATCHED)
    assert "3/3 falsified" in stdout


def test_cmaes_goes_beyond_the_corners(tmp_path: Path) -> None:
    # x reaches 2.2 only with x0 > 0.2 and u = 1 almost all the way; the corner candidates
    # hold u = +1 from x0 = 0 (x = 2.0), so CMA-ES has to move x0
    spec = make_task(tmp_path / "task")
    out = tmp_path / "out"
    code, _, err = falsify(spec, out, "--spec", "far", "--runs", "3", "--budget", "600",
                           "--quiet")
    assert code == 0, err
    for run in results(out)["runs"]:
        assert run["falsified"] and run["simulations"] > 2  # not one of the two corners
        assert run["candidate"]["parameters"]["x0"] > 0.2


@pytest.mark.parametrize("name", ["holds", "bounded"])
def test_a_spec_that_holds_is_never_falsified(tmp_path: Path, name: str) -> None:
    spec = make_task(tmp_path / "task")
    out = tmp_path / "out"
    code, _, err = falsify(spec, out, "--spec", name, "--runs", "2", "--budget", "150",
                           "--quiet")
    assert code == 0, err
    data = results(out)
    assert data["falsification_rate"] == 0.0
    assert data["simulations_mean"] is None and data["simulations_median"] is None
    for run in data["runs"]:
        assert not run["falsified"] and run["counterexample"] is None
        assert run["simulations"] == 150 and run["robustness"] >= 0
        assert (out / run["trace"]).is_file()  # the least robust trace is kept anyway


def test_the_batch_and_the_step_loop_simulate_the_same_traces(tmp_path: Path) -> None:
    batched = make_task(tmp_path / "b", BATCHED)
    stepped = make_task(tmp_path / "s", STEPPED)
    for spec, out in ((batched, tmp_path / "ob"), (stepped, tmp_path / "os")):
        code, _, err = falsify(spec, out, "--spec", "escape", "--runs", "2", "--budget",
                               "300", "--quiet")
        assert code == 0, err
    b, s = results(tmp_path / "ob")["runs"], results(tmp_path / "os")["runs"]
    assert [r["simulations"] for r in b] == [r["simulations"] for r in s]
    # the step loop's states are the adapter's float32 observations; a batch's are float64
    assert [r["robustness"] for r in b] == pytest.approx([r["robustness"] for r in s],
                                                         abs=1e-6)
    np.testing.assert_allclose(
        np.loadtxt(tmp_path / "ob" / "run_000.csv", delimiter=",", skiprows=1),
        np.loadtxt(tmp_path / "os" / "run_000.csv", delimiter=",", skiprows=1), atol=1e-6)


def stlc_eval(spec: Path, trace: Path, name: str) -> float:
    """The robustness `stlc eval` prints, through the real command line."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NO_COLOR": "1"}
    done = subprocess.run([sys.executable, "-m", "stlc", "eval", str(spec), "--trace",
                           str(trace), "--format", "json"], env=env, capture_output=True,
                          text=True, timeout=120, check=True)
    return float(json.loads(done.stdout)["specs"][name]["robustness"])


@pytest.mark.parametrize("inputs", ["piecewise:3", "per-step"])
def test_every_counterexample_rescores_through_stlc_eval(tmp_path: Path, inputs: str) -> None:
    spec = make_task(tmp_path / "task")
    out = tmp_path / "out"
    code, _, err = falsify(spec, out, "--spec", "escape", "--runs", "2", "--budget", "500",
                           "--inputs", inputs, "--quiet")
    assert code == 0, err
    for run in results(out)["runs"]:
        csv = out / run["counterexample"]
        header = csv.read_text().splitlines()[0]
        assert header == "time,x,u"  # every schema signal, the input included
        assert stlc_eval(spec, csv, "escape") == run["robustness"]


def test_the_counterexample_holds_the_inputs_it_reports(tmp_path: Path) -> None:
    spec = make_task(tmp_path / "task")
    out = tmp_path / "out"
    code, _, err = falsify(spec, out, "--spec", "escape", "--budget", "500", "--inputs",
                           "piecewise:4", "--quiet")
    assert code == 0, err
    run = results(out)["runs"][0]
    rows = np.loadtxt(out / run["counterexample"], delimiter=",", skiprows=1)
    assert rows.shape == (STEPS + 1, 3)
    assert rows[0, 1] == pytest.approx(run["candidate"]["parameters"]["x0"])
    points = np.array(run["candidate"]["inputs"])[:, 0]  # 4 control points, 5 steps each
    np.testing.assert_allclose(rows[1:, 2], np.repeat(points, 5), rtol=1e-6)
    np.testing.assert_allclose(rows[:, 0], np.arange(STEPS + 1) * DT)
    # the stlc command line in this process (the fresh-process run is the slow test above)
    out_stream, err_stream = io.StringIO(), io.StringIO()
    code = stlc_main(["eval", str(spec), "--trace", str(out / run["counterexample"]),
                      "--format", "json"], IOStreams(out=out_stream, err=err_stream))
    assert code == 0, err_stream.getvalue()
    scored = json.loads(out_stream.getvalue())["specs"]["escape"]["robustness"]
    assert scored == run["robustness"] < 0


def test_a_killed_command_resumes_where_it_stopped(tmp_path: Path) -> None:
    spec = make_task(tmp_path / "task")
    out = tmp_path / "out"
    flags = ("--spec", "escape", "--runs", "3", "--budget", "300", "--quiet")
    code, _, err = falsify(spec, out, *flags)
    assert code == 0, err
    whole = results(out)
    # a command killed during its third run: two run markers, no results.json
    (out / "results.json").unlink()
    (out / "run_002.json").unlink()
    first = (out / "run_000.json").stat().st_mtime_ns
    code, stdout, err = run_mbrl("falsify", str(spec), "--out", str(out), *flags[:-1])
    assert code == 0, err
    assert "resuming: 2 of 3 runs done before" in stdout
    assert (out / "run_000.json").stat().st_mtime_ns == first  # kept, not redone
    again = results(out)
    for key in ("seed", "falsified", "simulations", "robustness", "counterexample"):
        assert [r[key] for r in again["runs"]] == [r[key] for r in whole["runs"]]


def test_a_finished_or_foreign_folder_is_refused(tmp_path: Path) -> None:
    spec = make_task(tmp_path / "task")
    out = tmp_path / "out"
    flags = ("--spec", "escape", "--budget", "100", "--quiet")
    assert falsify(spec, out, *flags)[0] == 0
    code, _, err = falsify(spec, out, *flags)
    assert code == 2 and "already holds these finished results" in err
    code, _, err = falsify(spec, out, "--spec", "escape", "--budget", "200", "--quiet")
    assert code == 2 and "other settings" in err
    assert falsify(spec, out, "--spec", "escape", "--budget", "200", "--quiet",
                   "--overwrite")[0] == 0
    assert results(out)["settings"]["budget"] == 200
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    code, _, err = falsify(spec, foreign, *flags)
    assert code == 2 and "holds no `mbrl falsify` results" in err
    assert (foreign / "notes.txt").read_text() == "keep me"
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]


def test_a_fixed_controller_searches_the_parameters_only(tmp_path: Path) -> None:
    spec = make_task(tmp_path / "task", specs="schema point\nspec s = always x < 0.4\n"
                     "spec t = always x < 0.6\n")
    out = tmp_path / "out"
    code, _, err = falsify(spec, out, "--spec", "s", "--budget", "200", "--controller",
                           "test_falsify:hold_still", "--quiet")
    assert code == 0, err
    run = results(out)["runs"][0]
    assert run["falsified"] and run["candidate"]["parameters"]["x0"] > 0.4
    assert "inputs" not in run["candidate"]
    code, _, err = falsify(spec, tmp_path / "o2", "--spec", "t", "--budget", "60",
                           "--controller", "test_falsify:hold_still", "--quiet")
    assert code == 0 and not results(tmp_path / "o2")["runs"][0]["falsified"]


def crash(state: np.ndarray) -> np.ndarray:
    """A `module:function` controller with a bug of its own."""
    raise ZeroDivisionError("controller boom")


@pytest.mark.parametrize(("where", "message"), [
    ("call", "--controller `test_falsify:crash` raised ZeroDivisionError at test_falsify.py:"),
    ("import", "--controller `falsify_import_boom:f`: importing `falsify_import_boom` raised "
               "RuntimeError at falsify_import_boom.py:1: import boom"),
])
def test_a_controller_that_raises_is_one_line_and_exit_2(where: str, message: str,
                                                         tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    spec = make_task(tmp_path / "task", specs="schema point\nspec s = always x < 0.4\n")
    controller = "test_falsify:crash"
    if where == "import":
        (tmp_path / "falsify_import_boom.py").write_text("raise RuntimeError('import boom')\n")
        monkeypatch.syspath_prepend(str(tmp_path))
        controller = "falsify_import_boom:f"
    code, _, err = falsify(spec, tmp_path / "out", "--budget", "20", "--controller", controller,
                           "--quiet")
    assert code == 2 and err.startswith(f"mbrl: error: {message}"), err
    assert err.count("\n") == 1 and "Traceback" not in err


BAD = [
    (("--budget", "0"), "--budget must be at least 1, got 0"),
    (("--runs", "0"), "--runs must be at least 1"),
    (("--optimizer", "cmaa"), "unknown --optimizer `cmaa` (known: cmaes, random); did you "
                              "mean `cmaes`?"),
    (("--inputs", "piecewise:0"), "--inputs `piecewise:0`: expected `piecewise:K`"),
    (("--inputs", "steps"), "--inputs `steps`: expected"),
    (("--horizon", "5"), "beyond the env's episode length of 20 steps"),
    (("--horizon", "0.01"), "shorter than one step"),
    (("--horizon", "-1"), "--horizon must be a positive number"),
    (("--batch", "1"), "--batch must be at least 2"),
    (("--spec", "nosuch"), "nosuch"),
    (("--controller", "nomodule_xyz:f"), "--controller `nomodule_xyz:f`"),
    (("--controller", "plain"), "not a folder, and not `module:function`"),
]


@pytest.mark.parametrize(("flags", "message"), BAD, ids=[f[0][0] + f[0][1] for f in BAD])
def test_bad_input_exits_2_with_a_message(tmp_path: Path, flags: tuple[str, ...],
                                          message: str) -> None:
    spec = make_task(tmp_path / "task", STEPPED)
    out = tmp_path / "out"
    code, _, err = falsify(spec, out, "--quiet", "--spec", "escape", *flags)
    assert code == 2, err
    assert message in err and "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())  # nothing written


def test_a_batch_simulator_may_go_beyond_the_episode_length(tmp_path: Path) -> None:
    spec = make_task(tmp_path / "task")
    code, _, err = falsify(spec, tmp_path / "out", "--spec", "holds", "--horizon", "3",
                           "--budget", "300", "--quiet")
    assert code == 0, err
    run = results(tmp_path / "out")["runs"][0]
    assert len((tmp_path / "out" / run["trace"]).read_text().splitlines()) == 1 + 31
    assert run["falsified"]  # 30 steps reach x = 3.5 > 2.6


def test_nothing_free_to_search_exits_2(tmp_path: Path) -> None:
    class Fixed(SteppedPointEnv):
        falsify_parameters: ClassVar[dict[str, tuple[float, float]]] = {}

    gym.register("test/FalsifyFixed-v0", entry_point=Fixed, max_episode_steps=STEPS)
    try:
        spec = make_task(tmp_path / "task", "test/FalsifyFixed-v0")
        code, _, err = falsify(spec, tmp_path / "out", "--spec", "escape", "--controller",
                               "test_falsify:hold_still")
    finally:
        del gym.registry["test/FalsifyFixed-v0"]
    assert code == 2 and "nothing to search" in err


def test_unknown_envs_missing_files_and_bad_specs(tmp_path: Path) -> None:
    code, _, err = falsify(tmp_path / "nothere.stl", tmp_path / "out")
    assert code == 2 and "no spec file" in err
    code, _, err = falsify(make_task(tmp_path / "a", "test/NoSuchEnv-v0"), tmp_path / "out")
    assert code == 1 and "cannot make `test/NoSuchEnv-v0`" in err
    code, _, err = falsify(make_task(tmp_path / "b", specs="schema point\nspec s = always y\n"),
                           tmp_path / "out")
    assert code == 1 and "unknown name `y`" in err
    assert not (tmp_path / "out").exists()


def test_progress_is_reported_unless_quiet(tmp_path: Path) -> None:
    spec = make_task(tmp_path / "task")
    code, stdout, _ = falsify(spec, tmp_path / "out", "--spec", "escape", "--budget", "300")
    assert code == 0
    assert "falsifying `escape`" in stdout and "run 1/1 (seed 0): falsified after" in stdout
    code, stdout, _ = falsify(spec, tmp_path / "o2", "--spec", "escape", "--budget", "300",
                              "--quiet")
    assert code == 0 and stdout.startswith("1/1 falsified")


def test_the_learned_mpc_of_a_run_folder_as_the_fixed_controller(tmp_path: Path) -> None:
    spec = make_task(tmp_path / "task", STEPPED, "schema point\nspec stay = always x < 0.3\n")
    run_dir = tmp_path / "run"
    code, _, err = run_mbrl("run", str(spec), "--run-dir", str(run_dir), "--n-traj", "3",
                            "--max-epochs", "2", "--episodes", "1", "--episode-steps", "4",
                            "--samples", "16", "--horizon", "3", "--iterations", "2",
                            "--quiet")
    assert code == 0, err
    out = tmp_path / "out"
    code, _, err = falsify(spec, out, "--controller", str(run_dir), "--budget", "12",
                           "--horizon", "0.5", "--quiet")
    assert code == 0, err
    data = results(out)
    assert data["settings"]["inputs"] is None and not data["settings"]["batched"]
    run = data["runs"][0]
    assert "inputs" not in run["candidate"] and "x0" in run["candidate"]["parameters"]
    rows = np.loadtxt(out / run["trace"], delimiter=",", skiprows=1)
    assert rows.shape == (6, 3)  # 0.5 s: 5 steps of the MPC from the chosen x0
    code, _, err = falsify(spec, tmp_path / "o2", "--controller", str(tmp_path / "task"))
    assert code == 2 and "is not a `mbrl run` folder" in err
