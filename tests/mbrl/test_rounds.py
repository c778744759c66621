"""`mbrl run --rounds K`: on-policy rounds (collect with the current MPC, retrain, repeat),
resumable stage by stage like a one-round run (issue 27)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from mbrl.cli import build_parser, main
from mbrl.config import RunConfig
from mbrl.data import Dataset, DatasetError, add_episodes, load_dataset
from mbrl.stages import ONPOLICY_SEED_OFFSET, run_plan

TINY = ["--n-traj", "6", "--hidden", "8", "--max-epochs", "2", "--horizon", "2",
        "--iterations", "1", "--samples", "6", "--episodes", "1", "--episode-steps", "4",
        "--quiet"]
ROUNDS = ["--rounds", "3", "--onpolicy-episodes", "2", "--onpolicy-repeat", "2"]


def run(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), out, err)
    return code, out.getvalue(), err.getvalue()


def test_one_round_is_the_paper_layout() -> None:
    assert run_plan(RunConfig(task="cartpole")) == [
        ("collect", "dataset.npz"), ("train", "model.pt"), ("evaluate", "eval/results.json")]


def test_rounds_lay_out_every_stage_in_order() -> None:
    config = RunConfig(task="cartpole")
    config.collect.rounds = 3
    assert run_plan(config) == [
        ("collect", "dataset.npz"), ("train 1", "round_1/model.pt"),
        ("rollout 2", "round_2/episodes/results.json"), ("extend 2", "round_2/dataset.npz"),
        ("train 2", "round_2/model.pt"),
        ("rollout 3", "round_3/episodes/results.json"), ("extend 3", "round_3/dataset.npz"),
        ("train 3", "model.pt"), ("evaluate", "eval/results.json")]


@pytest.fixture(scope="module")
def rounds_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    run_dir = tmp_path_factory.mktemp("rounds") / "cartpole"
    code, out, err = run("run", "cartpole", "--run-dir", str(run_dir), *TINY, *ROUNDS)
    assert code == 0, err
    return run_dir, out


def test_each_round_adds_its_on_policy_episodes(rounds_run: tuple[Path, str]) -> None:
    run_dir, out = rounds_run
    random = load_dataset(run_dir / "dataset.npz")
    sizes = [len(random)]
    for r in (2, 3):
        episodes = json.loads((run_dir / f"round_{r}/episodes/results.json").read_text())
        seeds = [e["seed"] for e in episodes["episodes"]]
        assert seeds == [1000 + ONPOLICY_SEED_OFFSET * (r - 1) + k for k in range(2)]
        steps = sum(e["steps"] for e in episodes["episodes"])
        grown = load_dataset(run_dir / f"round_{r}/dataset.npz")
        assert len(grown) == sizes[-1] + 2 * steps  # each episode twice (--onpolicy-repeat)
        assert grown.metadata["on_policy_transitions"] == len(grown) - len(random)
        sizes.append(len(grown))
        assert f"round {r}: 2 on-policy episodes" in out
    assert (run_dir / "round_1/model.pt").is_file() and (run_dir / "round_2/model.pt").is_file()
    final = json.loads((run_dir / "eval/results.json").read_text())
    assert [e["seed"] for e in final["episodes"]] == [1000]  # the evaluation's own seeds
    assert final["config"]["collect"]["rounds"] == 3
    assert "rounds = 3" in (run_dir / "config.toml").read_text()


def test_a_killed_rounds_run_resumes_where_it_stopped(rounds_run: tuple[Path, str],
                                                      tmp_path: Path) -> None:
    import shutil

    run_dir = tmp_path / "cartpole"
    shutil.copytree(rounds_run[0], run_dir)
    kept = (run_dir / "round_2/dataset.npz").read_bytes()
    for marker in ("eval/results.json", "model.pt", "round_3/dataset.npz"):
        (run_dir / marker).unlink()  # as if killed while extending round 3's data
    code, out, err = run("run", "cartpole", "--run-dir", str(run_dir), *TINY, *ROUNDS)
    assert code == 0, err
    assert "rollout 3: done before with these settings" in out
    assert "round 3: " in out and "on-policy transitions" in out
    assert (run_dir / "round_2/dataset.npz").read_bytes() == kept
    assert (run_dir / "eval/results.json").is_file()


def test_a_missing_earlier_round_is_refused(rounds_run: tuple[Path, str],
                                            tmp_path: Path) -> None:
    import shutil

    run_dir = tmp_path / "cartpole"
    shutil.copytree(rounds_run[0], run_dir)
    (run_dir / "eval/results.json").unlink()
    (run_dir / "round_2/dataset.npz").unlink()
    code, _, err = run("run", "cartpole", "--run-dir", str(run_dir), *TINY, *ROUNDS)
    assert code == 2 and "cannot be trusted" in err and "round_2/dataset.npz" in err


def test_rounds_flags_belong_to_run_only() -> None:
    parser = build_parser()
    with pytest.raises(SystemExit):
        parser.parse_args(["collect", "cartpole", "--rounds", "2"])
    args = parser.parse_args(["run", "cartpole", "--rounds", "2"])
    assert args.rounds == 2


def test_rounds_below_one_are_refused() -> None:
    code, _, err = run("run", "cartpole", "--rounds", "0", "--quiet")
    assert code == 2 and "collect.rounds" in err


def test_add_episodes_appends_new_episode_numbers(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    base = Dataset(rng.normal(size=(6, 3)).astype(np.float32),
                   rng.normal(size=(6, 1)).astype(np.float32),
                   rng.normal(size=(6, 3)).astype(np.float32), np.repeat([0, 4], 3), {})
    states = rng.normal(size=(5, 3)).astype(np.float32)
    actions = rng.normal(size=(4, 1)).astype(np.float32)
    path = tmp_path / "trajectories.npz"
    np.savez(path, ep0_states=states, ep0_actions=actions)
    grown = add_episodes(base, path, repeat=2)
    assert grown.episode.tolist() == [0, 0, 0, 4, 4, 4, *[5] * 4, *[6] * 4]
    np.testing.assert_array_equal(grown.next_states[6:10], states[1:])
    np.testing.assert_array_equal(grown.states[10:], states[:-1])
    np.savez(path, ep0_states=states, ep0_actions=actions[:2])
    with pytest.raises(DatasetError, match="episode 0 has 5 states for 2 actions"):
        add_episodes(base, path)
