"""Outputs: atomic, the stage marker last, no clobbering, kills and races leave no half file.

The markers: `dataset.npz` (collect), `model.pt` (train), `eval/results.json` (evaluate). A
kill is simulated by a write step that raises `KeyboardInterrupt` (what Ctrl-C raises) or by
a real SIGKILL of a subprocess in the middle of writing.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest
from mbrl_cli import run_blocked, run_mbrl

import mbrl.data
import mbrl.plots
from mbrl.outputs import claim, publish_stage
from stlc.files import OutputError

EVAL = ["--episodes", "1", "--horizon", "2", "--samples", "4", "--iterations", "1",
        "--episode-steps", "3", "--quiet"]
RUN = ["--n-traj", "3", "--hidden", "8", "--max-epochs", "1", *EVAL]


def litter(folder: Path) -> list[str]:
    """Hidden temporary files or claims left in `folder` (recursively)."""
    return sorted(p.name for p in folder.rglob(".*") if p.name.endswith((".part", ".lock")))


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("model")
    data, model = folder / "d.npz", folder / "m.pt"
    assert run_mbrl("collect", "cartpole", "--out", str(data), "--n-traj", "3", "--quiet")[0] == 0
    assert run_mbrl("train", "cartpole", "--data", str(data), "--out", str(model),
                    "--hidden", "8", "--max-epochs", "1", "--quiet")[0] == 0
    return model


class Killed(KeyboardInterrupt):
    pass


def kill_png(monkeypatch: pytest.MonkeyPatch) -> None:
    """The PNG writer half-writes its file, then the process is 'killed'."""
    def half(fig: object, path: Path) -> None:
        Path(path).write_bytes(b"\x89PNG half")
        raise Killed

    monkeypatch.setattr(mbrl.plots, "write_png", half)


# -- publish_stage ------------------------------------------------------------------------------
def write(text: str):  # type: ignore[no-untyped-def]
    return lambda tmp: Path(tmp).write_text(text)


def test_marker_is_written_last(tmp_path: Path) -> None:
    order: list[str] = []

    def step(name: str):  # type: ignore[no-untyped-def]
        def w(tmp: Path) -> None:
            assert not (tmp_path / "marker").exists()  # nothing vouches for a half stage
            order.append(name)
            tmp.write_text(name)
        return w

    publish_stage(tmp_path / "marker", step("marker"), [(tmp_path / "a", step("a")),
                                                        (tmp_path / "b", step("b"))])
    assert order == ["a", "b", "marker"]
    assert (tmp_path / "marker").read_text() == "marker" and litter(tmp_path) == []


def test_a_failed_sibling_leaves_no_marker_and_no_litter(tmp_path: Path) -> None:
    def boom(tmp: Path) -> None:
        tmp.write_text("half")
        raise Killed

    with pytest.raises(Killed):
        publish_stage(tmp_path / "marker", write("m"), [(tmp_path / "a", write("a")),
                                                        (tmp_path / "b", boom)])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]  # complete, and no marker
    publish_stage(tmp_path / "marker", write("m"), [(tmp_path / "a", write("A")),
                                                    (tmp_path / "b", write("B"))])
    assert (tmp_path / "a").read_text() == "A"  # a leftover sibling is replaced, not refused


def test_overwrite_retires_the_old_marker_first(tmp_path: Path) -> None:
    publish_stage(tmp_path / "marker", write("old"), [(tmp_path / "a", write("old"))])
    with pytest.raises(OutputError, match="already exists"):
        publish_stage(tmp_path / "marker", write("new"), [(tmp_path / "a", write("new"))])
    assert (tmp_path / "a").read_text() == "old"  # a refusal changes nothing

    def boom(tmp: Path) -> None:
        raise Killed

    with pytest.raises(Killed):
        publish_stage(tmp_path / "marker", write("new"), [(tmp_path / "a", boom)],
                      overwrite=True)
    assert not (tmp_path / "marker").exists()  # never an old marker over new siblings
    assert litter(tmp_path) == []


def test_a_live_claim_refuses_and_a_dead_one_is_taken_over(tmp_path: Path) -> None:
    marker = tmp_path / "marker"
    with claim(marker), pytest.raises(OutputError, match="being written by another process"):
        publish_stage(marker, write("m"))
    proc = subprocess.Popen(["true"])  # a pid that has ended
    proc.wait()
    (tmp_path / ".marker.lock").write_text(f"{proc.pid}\n")
    publish_stage(marker, write("m"))
    assert marker.read_text() == "m" and litter(tmp_path) == []


def test_racing_writers_one_wins(tmp_path: Path) -> None:
    barrier = threading.Barrier(4)
    outcomes: list[str] = []

    def writer(k: int) -> None:
        barrier.wait()
        try:
            publish_stage(tmp_path / "marker", write(f"w{k}"), [(tmp_path / "a", write(f"w{k}"))])
            outcomes.append(f"w{k}")
        except OutputError:
            outcomes.append("refused")

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    winners = [o for o in outcomes if o != "refused"]
    assert len(winners) == 1 and outcomes.count("refused") == 3
    assert (tmp_path / "marker").read_text() == (tmp_path / "a").read_text() == winners[0]


# -- the commands -------------------------------------------------------------------------------
def test_concurrent_collects_into_one_file_one_wins(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "d.npz"
    barrier = threading.Barrier(2)
    real = mbrl.data._write_npz

    def slow_disk(dataset: mbrl.data.Dataset, tmp: Path) -> None:
        barrier.wait()  # both have collected and passed every early check
        real(dataset, tmp)

    monkeypatch.setattr(mbrl.data, "_write_npz", slow_disk)
    results: dict[int, tuple[int, str, str]] = {}

    def collect(seed: int) -> None:
        results[seed] = run_mbrl("collect", "cartpole", "--out", str(out), "--n-traj", "2",
                                 "--collect-seed", str(seed), "--quiet")

    threads = [threading.Thread(target=collect, args=(s,)) for s in (1, 2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    codes = sorted(code for code, _, _ in results.values())
    assert codes == [0, 2], results
    (winner,) = (s for s, (code, _, _) in results.items() if code == 0)
    (loser,) = (r for r in results.values() if r[0] == 2)
    assert f"`{out}` already exists" in loser[2] and "Traceback" not in loser[2]
    assert mbrl.data.load_dataset(out).metadata["seed"] == winner  # the winner's data, whole
    assert litter(tmp_path) == []


def test_collect_killed_mid_write_leaves_no_file_and_the_rerun_cleans_up(
        tmp_path: Path) -> None:
    proc = run_blocked([], """
        import os, signal
        import mbrl.data
        from mbrl.cli import main

        def half_then_killed(dataset, tmp):
            with open(tmp, "wb") as fh:
                fh.write(b"PK\\x03\\x04 half a zip")
            os.kill(os.getpid(), signal.SIGKILL)

        mbrl.data._write_npz = half_then_killed
        main(["collect", "cartpole", "--out", "d.npz", "--n-traj", "2", "--quiet"])
    """, cwd=tmp_path)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert not (tmp_path / "d.npz").exists()
    assert len(litter(tmp_path)) == 1  # the dead writer's temporary file
    code, _, err = run_mbrl("collect", "cartpole", "--out", str(tmp_path / "d.npz"),
                            "--n-traj", "2", "--quiet")
    assert code == 0, err
    assert litter(tmp_path) == [] and len(mbrl.data.load_dataset(tmp_path / "d.npz")) > 1


def test_evaluate_killed_before_its_marker_reruns(model: Path, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "ev"
    with monkeypatch.context() as m:
        kill_png(m)
        code, _, err = run_mbrl("evaluate", "cartpole", "--model", str(model), "--out",
                                str(out), *EVAL)
    assert code == 130, err
    assert not (out / "results.json").exists() and not (out / "episodes.png").exists()
    assert litter(out) == []
    code, _, err = run_mbrl("evaluate", "cartpole", "--model", str(model), "--out", str(out),
                            *EVAL)  # no --overwrite needed: the leftovers have no marker
    assert code == 0, err
    for name in ("results.json", "results.md", "trajectories.npz", "episodes.png"):
        assert (out / name).is_file(), name
    assert (out / "episodes.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with np.load(out / "trajectories.npz") as tr:
        assert "ep0_states" in tr.files


def test_train_killed_before_its_marker_reruns(model: Path, tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    data, out = model.with_name("d.npz"), tmp_path / "m.pt"
    args = ["train", "cartpole", "--data", str(data), "--out", str(out), "--hidden", "8",
            "--max-epochs", "1", "--quiet"]
    with monkeypatch.context() as m:
        kill_png(m)
        assert run_mbrl(*args)[0] == 130
    assert not out.exists() and not out.with_name("m_losses.png").exists()
    assert litter(tmp_path) == []
    code, _, err = run_mbrl(*args)
    assert code == 0, err
    assert out.is_file() and out.with_name("m_losses.png").is_file()


def test_run_resumes_after_a_kill_and_refuses_other_settings(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run_dir = tmp_path / "r"
    args = ["run", "cartpole", "--run-dir", str(run_dir), *RUN]
    with monkeypatch.context() as m:
        real = mbrl.plots.write_png
        calls = []

        def kill_in_evaluate(fig: object, path: Path) -> None:
            calls.append(path)
            if len(calls) == 2:  # train's loss plot went through; evaluate's figure dies
                raise Killed
            real(fig, path)

        m.setattr(mbrl.plots, "write_png", kill_in_evaluate)
        assert run_mbrl(*args)[0] == 130
    data, model = run_dir / "dataset.npz", run_dir / "model.pt"
    assert data.is_file() and model.is_file() and not (run_dir / "eval/results.json").exists()
    stamps = data.stat().st_mtime_ns, model.stat().st_mtime_ns
    code, _, err = run_mbrl(*args, "--horizon", "3")
    assert code == 2 and "unfinished run with other settings" in err
    code, out, err = run_mbrl(*args)
    assert code == 0, err
    assert "collect: done before with these settings" in out and "train: done before" in out
    assert (data.stat().st_mtime_ns, model.stat().st_mtime_ns) == stamps
    assert (run_dir / "eval/results.json").is_file() and litter(run_dir) == []
    code, _, err = run_mbrl(*args)
    assert code == 2 and "holds a finished run" in err
    code, _, err = run_mbrl(*args, "--overwrite", "--collect-seed", "5")
    assert code == 0, err
    assert data.stat().st_mtime_ns != stamps[0]
    assert mbrl.data.load_dataset(data).metadata["seed"] == 5


def test_a_folder_that_is_no_run_is_refused(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    code, _, err = run_mbrl("run", "cartpole", "--run-dir", str(tmp_path), *RUN)
    assert code == 2 and "holds no mbrl run" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_special_targets_are_refused(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "fifo.npz")
    code, _, err = run_mbrl("collect", "cartpole", "--out", str(tmp_path / "fifo.npz"),
                            "--n-traj", "2", "--overwrite", "--quiet")
    assert code == 2 and "is a FIFO" in err
    (tmp_path / "link.npz").symlink_to(tmp_path / "nowhere")
    code, _, err = run_mbrl("collect", "cartpole", "--out", str(tmp_path / "link.npz"),
                            "--n-traj", "2", "--quiet")
    assert code == 2 and "symbolic link" in err and not (tmp_path / "nowhere").exists()


def test_reproduce_redoes_an_output_its_record_does_not_vouch_for(tmp_path: Path) -> None:
    import json

    from mbrl.config import load_config
    from mbrl.reproduce import Run, _stage_keys, stages_to_run
    from mbrl.stages import UsageError

    run = Run("cartpole", "paper", 1.0, load_config("cartpole"))
    keys = _stage_keys(run.config)
    (tmp_path / "dataset.npz").write_bytes(b"done")
    (tmp_path / "model.pt").write_bytes(b"killed before its record was written")
    record = {"collect": {"config": keys["collect"], "seconds": 1.0}}
    (tmp_path / "stages.json").write_text(json.dumps(record))
    assert stages_to_run(run, tmp_path, force=False) == ["train", "evaluate"]
    record["train"] = {"config": {"other": "settings"}, "seconds": 1.0}
    (tmp_path / "stages.json").write_text(json.dumps(record))
    with pytest.raises(UsageError, match="made with other settings"):
        stages_to_run(run, tmp_path, force=False)


def test_outputs_that_are_files_or_folders_in_the_way(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    code, _, err = run_mbrl("run", "cartpole", "--run-dir", str(tmp_path / "file"), *RUN)
    assert code == 2 and "is not a folder" in err
    code, _, err = run_mbrl("reproduce", "--tasks", "cartpole", "--out", str(tmp_path / "file"),
                            "--quiet")
    assert code == 2 and "is not a folder" in err


def test_plots_of_a_folder_that_is_no_evaluation(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    from mbrl.plots import main as plots_main

    assert plots_main(["cartpole", f"x={tmp_path}", "--out", str(tmp_path / "fig")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mbrl.plots: error:") and "results.json" in err


SIBLINGS = {"dataset.npz": (), "model.pt": ("model_losses.json", "model_losses.png"),
            "eval/results.json": ("eval/traces/episode_0.csv", "eval/results.md",
                                  "eval/trajectories.npz", "eval/episodes.png")}


def _publish_sites(monkeypatch: pytest.MonkeyPatch, wrap):  # type: ignore[no-untyped-def]
    import mbrl.model
    import mbrl.outputs
    import stlc.files

    real = stlc.files.publish
    wrapped = wrap(real)
    for module in (stlc.files, mbrl.data, mbrl.model, mbrl.outputs, mbrl.plots):
        monkeypatch.setattr(module, "publish", wrapped)


def test_a_run_publishes_ten_files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    published: list[str] = []

    def wrap(real):  # type: ignore[no-untyped-def]
        def counting(path, write, **kwargs):  # type: ignore[no-untyped-def]
            published.append(Path(path).name)
            return real(path, write, **kwargs)
        return counting

    _publish_sites(monkeypatch, wrap)
    assert run_mbrl("run", "cartpole", "--run-dir", str(tmp_path / "r"), *RUN)[0] == 0
    assert published == ["config.toml", "dataset.npz", "model_losses.json", "model_losses.png",
                         "model.pt", "episode_0.csv", "results.md", "trajectories.npz",
                         "episodes.png", "results.json"]


@pytest.mark.parametrize("k", range(10))
def test_a_kill_at_every_write_of_a_run(k: int, tmp_path: Path,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """Killed after the k-th file's content is written but before it is published: no
    marker without its complete siblings, no litter, and the same command then finishes."""
    run_dir = tmp_path / "r"
    args = ["run", "cartpole", "--run-dir", str(run_dir), *RUN]
    count = [0]

    def wrap(real):  # type: ignore[no-untyped-def]
        def killing(path, write, **kwargs):  # type: ignore[no-untyped-def]
            count[0] += 1
            if count[0] != k + 1:
                return real(path, write, **kwargs)

            def then_killed(tmp: Path) -> None:
                write(tmp)
                raise Killed
            return real(path, then_killed, **kwargs)
        return killing

    with monkeypatch.context() as m:
        _publish_sites(m, wrap)
        assert run_mbrl(*args)[0] == 130
    for marker, siblings in SIBLINGS.items():
        if (run_dir / marker).exists():
            assert all((run_dir / s).is_file() for s in siblings), marker
    assert not (run_dir / "eval/results.json").exists() and litter(tmp_path) == []
    code, _, err = run_mbrl(*args)
    assert code == 0, err
    for marker, siblings in SIBLINGS.items():
        for name in (marker, *siblings):
            assert (run_dir / name).is_file(), name
    assert (run_dir / "eval/episodes.png").read_bytes()[:4] == b"\x89PNG"
    assert litter(tmp_path) == []


def test_run_refuses_a_marker_whose_predecessor_is_gone(tmp_path: Path) -> None:
    run_dir = tmp_path / "r"
    args = ["run", "cartpole", "--run-dir", str(run_dir), *RUN]
    assert run_mbrl(*args)[0] == 0
    (run_dir / "eval/results.json").unlink()
    (run_dir / "dataset.npz").unlink()  # by hand: model.pt now vouches for nothing we have
    code, _, err = run_mbrl(*args)
    assert code == 2 and "model.pt` exists but" in err and "dataset.npz` does not" in err
    (run_dir / "eval/results.json").symlink_to(tmp_path / "elsewhere")
    code, _, err = run_mbrl(*args, "--overwrite")
    assert code == 2 and "symbolic link" in err and (run_dir / "model.pt").is_file()


@pytest.mark.parametrize("record", ["[1, 2]", '{"collect": 3}', "\xff not text"])
def test_reproduce_with_a_damaged_stages_record(record: str, tmp_path: Path) -> None:
    run_dir = tmp_path / "out" / "cartpole" / "paper"
    run_dir.mkdir(parents=True)
    (run_dir / "stages.json").write_bytes(record.encode("latin-1"))
    code, _, err = run_mbrl("reproduce", "--tasks", "cartpole", "--out", str(tmp_path / "out"),
                            "--resume", "--quiet")
    assert code == 2 and "stages.json" in err and "--force" in err and "Traceback" not in err


def test_reproduce_docs_that_are_a_fifo(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "docs.md")
    code, _, err = run_mbrl("reproduce", "--tasks", "cartpole", "--out", str(tmp_path / "o"),
                            "--write-docs", "--docs", str(tmp_path / "docs.md"), "--quiet")
    assert code == 2 and "not a regular file" in err and not (tmp_path / "o").exists()
