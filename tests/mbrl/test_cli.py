"""The real `mbrl` entry point with tiny budgets (CleanRL's test_classic_control pattern)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from mbrl.cli import build_parser, main

TINY = ["--n-traj", "8", "--hidden", "16", "16", "--max-epochs", "2", "--horizon", "3",
        "--iterations", "2", "--samples", "8", "--episodes", "2", "--episode-steps", "6",
        "--quiet"]


def run(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), out, err)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run_dir = tmp_path_factory.mktemp("run") / "cartpole"
    code, out, err = run("run", "cartpole", "--run-dir", str(run_dir), *TINY)
    assert code == 0, err
    assert "| ours | 8 | 2 | 8 | 3 |" in out
    # a line per episode as it ends, before the table
    assert out.index("evaluating 2 episodes") < out.index("episode 1/2 (seed 1000): ρ = ") \
        < out.index("episode 2/2 (seed 1001): ρ = ") < out.index("| ours |")
    return run_dir


def test_run_writes_every_artefact(tiny_run: Path) -> None:
    for name in ("config.toml", "dataset.npz", "model.pt", "model_losses.json",
                 "model_losses.png", "eval/results.json", "eval/results.md",
                 "eval/trajectories.npz", "eval/episodes.png"):
        assert (tiny_run / name).is_file(), name
    report = json.loads((tiny_run / "eval/results.json").read_text())
    assert report["summary"]["episodes"] == 2
    assert [e["seed"] for e in report["episodes"]] == [1000, 1001]
    assert all(1 <= e["steps"] <= 6 for e in report["episodes"])
    assert report["config"]["plan"]["horizon"] == 3
    assert "horizon = 3" in (tiny_run / "config.toml").read_text()


def test_each_episode_is_a_trace_stlc_eval_plot_and_explain_read(
        tiny_run: Path, tmp_path: Path) -> None:
    from stlc.cli import main as stlc_main
    from stlc.commands.common import IOStreams

    def stlc(*argv: str) -> tuple[int, str, str]:
        out, err = io.StringIO(), io.StringIO()
        return stlc_main(list(argv), IOStreams(out, err)), out.getvalue(), err.getvalue()

    report = json.loads((tiny_run / "eval/results.json").read_text())
    for k, episode in enumerate(report["episodes"]):
        trace = tiny_run / "eval" / "traces" / f"episode_{k}.csv"
        comment = trace.read_text().splitlines()[1]
        assert comment.startswith("# stlc eval ") and comment.endswith(f"--trace {trace}")
        spec = comment.split(" ")[3]  # the task's own spec file, as the comment says
        code, out, err = stlc("eval", spec, "--trace", str(trace), "--format", "json")
        assert code == 0, err
        data = json.loads(out)
        assert data["steps"] == episode["steps"] + 1  # the initial state, then one per step
        assert data["specs"]["balance"]["robustness"] == episode["robustness"]  # exactly
    code, out, err = stlc("eval", spec, "--trace", str(trace), "--explain")
    assert code == 0 and "balance" in out, err
    code, _, err = stlc("plot", spec, "--trace", str(trace), "-o", str(tmp_path / "e.png"))
    assert code == 0 and (tmp_path / "e.png").is_file(), err


def test_run_refuses_a_used_directory(tiny_run: Path) -> None:
    before = (tiny_run / "dataset.npz").stat().st_mtime_ns
    code, _, err = run("run", "cartpole", "--run-dir", str(tiny_run), *TINY)
    assert code == 2 and "not empty" in err
    assert (tiny_run / "dataset.npz").stat().st_mtime_ns == before


def test_stages_one_by_one_and_no_overwrite(tiny_run: Path, tmp_path: Path) -> None:
    data = tmp_path / "d.npz"
    assert run("collect", "cartpole", "--out", str(data), "--n-traj", "3", "--quiet")[0] == 0
    code, _, err = run("collect", "cartpole", "--out", str(data), "--n-traj", "3", "--quiet")
    assert code == 2 and "already exists" in err
    model = tmp_path / "m.pt"
    assert run("train", "cartpole", "--data", str(data), "--out", str(model),
               "--hidden", "8", "--max-epochs", "1", "--quiet")[0] == 0
    code, out, _ = run("evaluate", "cartpole", "--model", str(model), "--out",
                       str(tmp_path / "ev"), "--horizon", "2", "--samples", "4",
                       "--iterations", "1", "--episodes", "1", "--episode-steps", "3",
                       "--quiet")
    assert code == 0 and "paper (Table I, 30 runs)" in out
    code, _, err = run("evaluate", "mountaincar", "--model", str(model), "--out",
                       str(tmp_path / "ev2"), "--quiet")
    assert code == 2 and "model of task `cartpole`" in err


def test_evaluation_is_seeded(tiny_run: Path, tmp_path: Path) -> None:
    args = ["evaluate", "cartpole", "--model", str(tiny_run / "model.pt"), *TINY[7:]]
    assert run(*args, "--out", str(tmp_path / "a"))[0] == 0
    assert run(*args, "--out", str(tmp_path / "b"), "--workers", "2")[0] == 0
    a = np.load(tmp_path / "a/trajectories.npz")
    b = np.load(tmp_path / "b/trajectories.npz")
    assert sorted(a.files) == sorted(b.files)
    for key in a.files:  # the process pool gives the same episodes as the sequential run
        np.testing.assert_array_equal(a[key], b[key])


@pytest.mark.parametrize(("argv", "message"), [
    (["run", "cartpol"], "did you mean `cartpole`"),
    (["run", "cartpole", "--horizon", "0"], "`plan.horizon` must be at least 1"),
    (["run", "cartpole", "--optimizer", "cmaa"], "did you mean `cma`"),
    (["run", "cartpole", "--history", "--no-score-current"], "`plan.history` needs"),
    (["train", "cartpole", "--data", "/nonexistent/d.npz", "--out", "/tmp/x.pt"],
     "no dataset"),
    (["evaluate", "cartpole", "--model", "/nonexistent.pt", "--spec", "nope"], "nope"),
])
def test_user_errors_are_messages_not_tracebacks(argv: list[str], message: str) -> None:
    code, _, err = run(*argv, "--quiet")
    assert code == 2, err
    assert message in err and "Traceback" not in err


def test_bad_config_file(tmp_path: Path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text('task = "cartpole"\n[plan]\nhorizn = 3\n')
    code, _, err = run("run", "cartpole", "--config", str(cfg))
    assert code == 2 and "did you mean `horizon`" in err


def test_help_documents_every_flag() -> None:
    parser = build_parser()
    sub = parser._subparsers._group_actions[0].choices["run"]  # type: ignore[union-attr]
    text = sub.format_help()
    assert "planning horizon H in steps" in text
    assert "--action-repeat" in text and "--no-history" in text


def test_report_table_and_figures(tiny_run: Path, tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    from mbrl.plots import main as plots_main

    assert plots_main(["cartpole", f"tiny run={tiny_run / 'eval'}", "--out", str(tmp_path)]) == 0
    table = capsys.readouterr().out
    assert "| tiny run | 8 | 2 | 8 | 3 |" in table and "paper (Table I" in table
    assert (tmp_path / "episodes_tiny_run.png").is_file()
    assert (tmp_path / "losses.png").is_file()


def test_report_reads_trajectories_by_their_headers(tiny_run: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    import shutil
    import zipfile

    from mbrl.plots import main as plots_main

    folder = tmp_path / "eval"
    shutil.copytree(tiny_run / "eval", folder)
    # ep0's states header promises 10^12 rows over a few bytes: refused before any read
    header = np.lib.format.header_data_from_array_1_0(np.zeros((1, 4), np.float32))
    header["shape"] = (10**12, 4)
    with zipfile.ZipFile(tiny_run / "eval" / "trajectories.npz") as original, \
            zipfile.ZipFile(folder / "trajectories.npz", "w") as archive:
        for name in original.namelist():
            if name != "ep0_states.npy":
                archive.writestr(name, original.read(name))
        with archive.open("ep0_states.npy", "w") as member:
            np.lib.format.write_array_header_1_0(member, header)
            member.write(b"\0" * 16)
    assert plots_main(["cartpole", f"x={folder}", "--out", str(tmp_path / "fig")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mbrl.plots: error: ") and "`ep0_states` is truncated" in err


def test_a_mistyped_flag_or_command_gets_a_close_match(
        capsys: pytest.CaptureFixture[str]) -> None:
    code, _, _ = run("run", "cartpole", "--horizn", "3")
    assert code == 2
    assert capsys.readouterr().err.endswith(
        "mbrl: error: unrecognized arguments: --horizn 3; did you mean `--horizon`?\n")
    code, _, _ = run("evalute", "cartpole")
    assert code == 2 and capsys.readouterr().err.endswith("did you mean `evaluate`?\n")


def test_help_shows_the_defaults_of_a_task_without_its_own_config() -> None:
    parser = build_parser()
    sub = parser._subparsers._group_actions[0].choices["run"]  # type: ignore[union-attr]
    text = " ".join(sub.format_help().split())
    assert "(default: X) is the value of a task without its own config" in text
    assert "--horizon INT planning horizon H in steps" in text
    assert "--n-traj INT" in text and "(default: 200)" in text
    assert "--history, --no-history" in text and "(default: on)" in text
    assert "(default: 200 200)" in text  # hidden widths, as the flag takes them


def test_stale_episode_traces_of_a_longer_evaluation_are_removed(tmp_path: Path) -> None:
    from mbrl.stages import _remove_stale_traces

    for name in ("episode_0.csv", "episode_1.csv", "episode_2.csv", "mine.csv"):
        (tmp_path / name).write_text("x\n1\n")
    _remove_stale_traces(tmp_path, 2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode_0.csv", "episode_1.csv",
                                                          "mine.csv"]


def test_evaluate_the_random_baseline_on_the_same_seeds(tiny_run: Path, tmp_path: Path) -> None:
    argv = ["evaluate", "cartpole", "--policy", "random", "--episodes", "2",
            "--episode-steps", "6", "--quiet"]
    code, out, err = run(*argv, "--out", str(tmp_path / "a"), "--model", str(tmp_path / "none"))
    assert code == 0, err  # no model is read
    assert "evaluating 2 episodes of the random policy" in out and "| random | – | – |" in out
    report = json.loads((tmp_path / "a/results.json").read_text())
    ours = json.loads((tiny_run / "eval/results.json").read_text())
    assert report["policy"] == "random" and report["model"] is None
    assert [e["seed"] for e in report["episodes"]] == [e["seed"] for e in ours["episodes"]]
    assert (tmp_path / "a/traces/episode_1.csv").is_file()
    code, _, err = run(*argv, "--out", str(tmp_path / "b"))
    assert code == 0, err
    again = json.loads((tmp_path / "b/results.json").read_text())
    assert [e["robustness"] for e in again["episodes"]] == \
        [e["robustness"] for e in report["episodes"]]  # an episode depends only on its seeds
    from mbrl.plots import report as plots_report  # the baseline's row beside ours

    table = plots_report("cartpole", [("ours", [tiny_run / "eval"]),
                                      ("random", [tmp_path / "a", tmp_path / "b"])],
                         tmp_path / "figures")
    assert "| ours | 8 | 2 | 8 | 3 |" in table and "| random | – | – | – | – | " in table
    assert (tmp_path / "figures" / "episodes_random.png").is_file()
