"""`mbrl reproduce` through the real entry point, with tiny budgets (two cheap tasks)."""

from __future__ import annotations

import io
import json
import math
import shutil
import sys
from pathlib import Path

import pytest

from mbrl.cli import main
from mbrl.reproduce import BEGIN, CHEAP, END, RAY_MISSING, TASKS

TINY = ["--n-traj", "8", "--hidden", "16", "16", "--max-epochs", "2", "--horizon", "3",
        "--iterations", "2", "--samples", "8", "--episodes", "2", "--episode-steps", "6",
        "--quiet"]
RESULTS_MD = Path(__file__).resolve().parents[2] / "docs" / "results.md"


def run(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = main(["reproduce", *argv], out, err)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    """One reproduce of cartpole and acc at two data scales, written into a copy of the docs."""
    root = tmp_path_factory.mktemp("reproduce")
    docs = root / "results.md"
    shutil.copy(RESULTS_MD, docs)
    out = root / "out"
    code, stdout, err = run("--tasks", "cartpole,acc", "--traj-scale", "1,0.5", "--out", str(out),
                            "--write-docs", "--docs", str(docs), *TINY)
    assert code == 0, err
    return out, docs, stdout


def test_summary_structure_and_values(tiny: tuple[Path, Path, str]) -> None:
    out, _, _ = tiny
    summary = json.loads((out / "summary.json").read_text())
    rows = summary["rows"]
    assert [(r["task"], r["setting"], r["traj_scale"]) for r in rows] == [
        ("cartpole", "paper", 1.0), ("cartpole", "paper", 0.5),
        ("acc", "paper", 1.0), ("acc", "paper", 0.5)]
    assert [r["n_traj"] for r in rows] == [8, 4, 8, 4]  # --traj-scale scales the N_traj given
    for r in rows:
        results = json.loads((Path(r["run_dir"]) / "eval" / "results.json").read_text())
        s = results["summary"]
        assert r["episodes"] == s["episodes"] == 2
        assert r["robustness_mean"] == s["robustness_mean"] and math.isfinite(s["robustness_mean"])
        assert r["robustness_std"] >= 0 and 0 <= r["satisfied"] <= 2
        assert r["satisfied"] == sum(e["robustness"] > 0 for e in results["episodes"])
        assert (r["horizon"], r["iterations"], r["samples"]) == (3, 2, 8)
        assert set(r["seconds"]) == {"collect", "train", "evaluate", "total"}
        assert all(v >= 0 for v in r["seconds"].values())
        assert math.isclose(r["seconds"]["total"], sum(r["seconds"][k] for k in
                                                       ("collect", "train", "evaluate")),
                            abs_tol=0.02)
    acc = rows[2]
    assert acc["crash_rate"] == 1 - acc["success"] / 2  # ACC: success = no crash
    assert rows[0]["crash_rate"] is None
    assert summary["paper"]["acc"]["horizon"] == 2  # Table I beside our rows
    assert "--tasks cartpole,acc" in summary["command"]
    assert "--traj-scale 1,0.5" in summary["command"]
    table = (out / "summary.md").read_text()
    assert table.count("| paper (Table I, 30 runs) |") == 2
    assert "| acc | paper, N_traj × 0.5 | 4 | 2 | 8 | 3 |" in table


def test_cartpole_rows_carry_rho_over_the_proven_bound(tiny: tuple[Path, Path, str]) -> None:
    from mbrl.bounds import cartpole_bound

    out, _, _ = tiny  # read before the tests below run other commands into the same folder
    summary = json.loads((out / "summary.json").read_text())
    cartpole, acc = summary["rows"][0], summary["rows"][2]
    assert "bound" not in acc
    b = cartpole["bound"]
    results = json.loads((Path(cartpole["run_dir"]) / "eval" / "results.json").read_text())
    assert [(e["seed"], e["rho"]) for e in b["per_seed"]] == [
        (e["seed"], e["robustness"]) for e in results["episodes"]]
    assert b["steps"] == 6  # judged over the episode's own length (--episode-steps 6)
    for e in b["per_seed"]:
        assert e["bound"] == cartpole_bound(e["seed"], 6)
        assert e["rho"] <= e["bound"] + 1e-6  # no controller beats a proven bound
        assert e["ratio"] == (e["rho"] / e["bound"] if e["bound"] > 0 else None)
    ratios = [e["ratio"] for e in b["per_seed"] if e["ratio"] is not None]
    assert b["satisfiable"] == len(ratios) and b["ratio_mean"] == pytest.approx(
        sum(ratios) / len(ratios))
    table = (out / "summary.md").read_text()
    assert "| ρ / bound |" in table.splitlines()[4]
    assert f"| {b['ratio_mean']:.2f} ({b['satisfied_of_satisfiable']}/{b['satisfiable']}" \
        in table
    assert "ρ against the proven bound per start" in table
    assert f"| {b['per_seed'][0]['seed']} | {b['per_seed'][0]['bound']:.4f} |" in table


def test_write_docs_replaces_only_the_block(tiny: tuple[Path, Path, str]) -> None:
    out, docs, _ = tiny
    before, after = RESULTS_MD.read_text(), docs.read_text()
    head, tail = before.split(BEGIN)[0], before.split(END)[1]
    assert after.startswith(head + BEGIN) and after.endswith(END + tail)
    block = after.split(BEGIN)[1].split(END)[0]
    assert (out / "summary.md").read_text() in block
    assert "Made by `mbrl reproduce --tasks cartpole,acc" in block


def test_used_out_dir_is_refused_then_resumed(tiny: tuple[Path, Path, str]) -> None:
    out, _, _ = tiny
    model = out / "cartpole" / "paper" / "model.pt"
    stamp = model.stat().st_mtime_ns
    args = ["--tasks", "cartpole,acc", "--traj-scale", "1,0.5", "--out", str(out), *TINY]
    code, _, err = run(*args)
    assert code == 2 and "not empty" in err and "--resume" in err
    code, stdout, err = run(*args, "--resume")
    assert code == 0, err
    assert stdout.count("done before, skipped") == 12  # 4 runs x 3 stages
    assert model.stat().st_mtime_ns == stamp
    code, _, err = run(*args, "--resume", "--horizon", "4")  # other settings: refused, untouched
    assert code == 2 and "other settings" in err and "--force" in err
    assert model.stat().st_mtime_ns == stamp
    assert "horizon = 3" in (out / "cartpole/paper/config.toml").read_text()
    # new evaluate settings: --redo evaluate keeps the data and the model, replaces the eval
    results = out / "cartpole/paper/eval/results.json"
    code, _, err = run(*args, "--resume", "--episodes", "1")
    assert code == 2 and "--redo evaluate" in err
    code, stdout, err = run(*args, "--redo", "evaluate", "--episodes", "1", "--tasks", "cartpole",
                            "--traj-scale", "1")
    assert code == 0, err
    assert model.stat().st_mtime_ns == stamp
    assert json.loads(results.read_text())["summary"]["episodes"] == 1
    assert stdout.count("done before, skipped") == 2  # collect and train
    code, _, err = run(*args, "--redo", "evaluate", "--hidden", "8", "8")  # train: refused
    assert code == 2 and "other settings" in err
    code, _, err = run(*args, "--force", "--tasks", "cartpole", "--traj-scale", "1")
    assert code == 0, err
    assert model.stat().st_mtime_ns != stamp  # --force redoes every stage


def episodes(out: Path) -> list[tuple[int, float, float]]:
    report = json.loads((out / "cartpole/paper/eval/results.json").read_text())
    return [(e["seed"], e["robustness"], e["reward"]) for e in report["episodes"]]


def test_workers_do_not_change_results(tiny: tuple[Path, Path, str], tmp_path: Path) -> None:
    # the fixture ran one worker; the same tiny run in a pool of two gives the same episodes
    code, _, err = run("--tasks", "cartpole", "--out", str(tmp_path), *TINY, "--workers", "2")
    assert code == 0, err
    assert episodes(tmp_path) == episodes(tiny[0]) and len(episodes(tmp_path)) == 2


def test_missing_ray_names_the_install_line(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    code, _, err = run("--tasks", "cartpole", "--out", str(tmp_path / "r"), "--ray-address",
                       "local", *TINY)
    assert code == 2 and "pip install 'stlc[ray]'" in err and RAY_MISSING in err
    assert not (tmp_path / "r").exists()  # refused before any work


def test_bad_input_is_a_usage_error(tmp_path: Path) -> None:
    code, _, err = run("--tasks", "cartpol", "--out", str(tmp_path / "a"), *TINY)
    assert code == 2 and "cartpole" in err  # a suggestion, not a traceback
    code, _, err = run("--tasks", "cartpole", "--traj-scale", "0", "--out", str(tmp_path / "b"))
    assert code == 2 and "positive" in err
    docs = tmp_path / "no-markers.md"
    docs.write_text("# nothing to replace\n")
    code, _, err = run("--tasks", "cartpole", "--out", str(tmp_path / "c"), "--write-docs",
                       "--docs", str(docs), *TINY)
    assert code == 2 and BEGIN in err and not (tmp_path / "c").exists()


def test_cheap_settings_are_valid_configs() -> None:
    from mbrl.config import from_data, load_config, validate

    assert set(CHEAP) == set(TASKS)
    for task, overrides in CHEAP.items():
        config = validate(from_data(overrides, task, load_config(task)))
        assert config.to_dict() != load_config(task).to_dict()  # each one changes something


class StandInRay:
    """The slice of Ray's API `mbrl.reproduce.ray_mapper` uses, run in this process."""

    def __init__(self) -> None:
        self.address: object = "not called"
        self.submitted = 0

    def init(self, address: str | None = None, ignore_reinit_error: bool = False) -> None:
        self.address = address

    def remote(self, num_cpus: int) -> object:
        assert num_cpus == 1

        def decorate(fn: object) -> object:
            def submit(job: object) -> tuple[str, object]:
                self.submitted += 1
                return ("ref", fn(job))  # type: ignore[operator]
            return type("RemoteFunction", (), {"remote": staticmethod(submit)})

        return decorate

    def get(self, ref: tuple[str, object]) -> object:
        return ref[1]


def test_ray_path_gives_the_local_results(tiny: tuple[Path, Path, str], tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    ray = StandInRay()
    monkeypatch.setitem(sys.modules, "ray", ray)
    code, _, err = run("--tasks", "cartpole", "--out", str(tmp_path), *TINY,
                       "--ray-address", "local")
    assert code == 0, err
    assert ray.address is None and ray.submitted == 2  # `local` = a private instance
    assert episodes(tmp_path) == episodes(tiny[0])


def test_ray_that_does_not_start_is_a_clear_error(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    ray = StandInRay()

    def init(address: str | None = None, ignore_reinit_error: bool = False) -> None:
        raise ConnectionError("no cluster at ray://nowhere:10001")

    ray.init = init  # type: ignore[method-assign]
    monkeypatch.setitem(sys.modules, "ray", ray)
    code, _, err = run("--tasks", "cartpole", "--out", str(tmp_path / "r"), *TINY,
                       "--ray-address", "ray://nowhere:10001")
    assert code == 2 and "internal error" not in err
    assert "could not start or reach the Ray cluster at ray://nowhere:10001" in err
    assert ray.submitted == 0


def test_figures_per_task_are_made_and_linked(tiny: tuple[Path, Path, str]) -> None:
    _, docs, _ = tiny
    figures = docs.parent / "figures" / "reproduce"
    text = docs.read_text()
    block = text[text.index(BEGIN):text.index(END)]
    for task in ("cartpole", "acc"):
        files = sorted(p.name for p in (figures / task).glob("*.png"))
        assert "losses.png" in files and any(f.startswith("episodes_") for f in files)
        for name in files:  # each figure is linked from the block, relative to the docs file
            assert f"(figures/reproduce/{task}/{name})" in block
            assert (figures / task / name).stat().st_size > 1000


def test_bound_without_scipy_names_the_install_line(monkeypatch: pytest.MonkeyPatch) -> None:
    from mbrl.bounds import against_bound
    from mbrl.config import RunConfig
    from mbrl.extras import MissingExtraError
    from mbrl.reproduce import Run, bound_summary

    monkeypatch.setitem(sys.modules, "scipy.optimize", None)  # `import` raises ImportError
    with pytest.raises(MissingExtraError, match=r"pip install 'stlc\[bench\]'"):
        against_bound([(4242, 0.01)], steps=5)
    said = io.StringIO()
    run_ = Run("cartpole", "paper", 1.0, RunConfig("cartpole"))
    assert bound_summary(run_, {"episodes": [{"seed": 4243, "robustness": 0.0}]}, said) is None
    assert "pip install 'stlc[bench]'" in said.getvalue()


def test_rows_carry_the_step_time_against_the_flop_floor(tiny: tuple[Path, Path, str]) -> None:
    from mbrl.floor import model_flops
    from mbrl.model import load_checkpoint

    out, _, _ = tiny
    summary = json.loads((out / "summary.json").read_text())
    table = (out / "summary.md").read_text()
    assert "| ms / step | / floor |" in table.splitlines()[4]
    for r in summary["rows"]:
        episodes = json.loads((Path(r["run_dir"]) / "eval" / "results.json").read_text())
        rows = episodes["episodes"]
        assert all(e["cpu_seconds"] > 0 for e in rows)  # each episode's own CPU time
        assert all(e["cpu_seconds_per_step"] == pytest.approx(
            e["cpu_seconds"] / e["steps"], abs=1e-3) for e in rows)  # both rounded
        f = r["floor"]
        cpu = sum(e["cpu_seconds"] for e in rows) / sum(e["steps"] for e in rows)
        assert f["ms_per_step"] == pytest.approx(1e3 * cpu)  # the mean over all steps
        model, _ = load_checkpoint(Path(r["run_dir"]) / "model.pt")
        assert f["flops"] == model_flops(model, 8, 3, 2)  # samples, H, iterations of TINY
        assert f["gflops_per_s"] > 0
        assert f["floor_ms"] == pytest.approx(f["flops"] / (f["gflops_per_s"] * 1e9) * 1e3)
        assert f["ratio"] == pytest.approx(f["ms_per_step"] / f["floor_ms"])
        assert f"| {f['ms_per_step']:.0f} | {f['ratio']:.2f} |" in table


def test_no_floor_without_cpu_time_or_linear_layers(tmp_path: Path) -> None:
    from mbrl.config import RunConfig
    from mbrl.report import summarise_rows
    from mbrl.reproduce import Run, step_floor

    old = {"seed": 1, "steps": 5, "reward": 5.0, "robustness": 0.1, "success": None,
           "seconds": 1.0}  # an episode recorded before the CPU time was
    new = {**old, "cpu_seconds": 0.5}
    assert summarise_rows([old, new])["cpu_seconds_per_step"] is None
    assert summarise_rows([new, new])["cpu_seconds_per_step"] == pytest.approx(0.1)
    run_ = Run("cartpole", "paper", 1.0, RunConfig("cartpole"))
    report = {"summary": summarise_rows([old])}
    assert step_floor(run_, tmp_path / "never-read.pt", report) is None
