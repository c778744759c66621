"""Config files and flags: every bad value is one `ConfigError` line naming the file, exit 2."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from mbrl_cli import run_mbrl

from mbrl.config import ACTIVATIONS, ConfigError, load_config, validate


def _text(text: str) -> Callable[[Path], Path]:
    def make(path: Path) -> Path:
        path.write_text(text, encoding="utf-8")
        return path
    return make


def _bytes(data: bytes) -> Callable[[Path], Path]:
    def make(path: Path) -> Path:
        path.write_bytes(data)
        return path
    return make


HOSTILE: dict[str, tuple[Callable[[Path], Path], str]] = {
    "unknown activation": (_text('[train]\nactivation = "gelu"\n'),
                           "unknown activation `gelu`"),
    "smooth nan": (_text("[plan]\nsmooth = nan\n"), "`plan.smooth` must be a finite number"),
    "smooth inf": (_text("[plan]\nsmooth = inf\n"), "`plan.smooth` must be a finite number"),
    "lr inf": (_text("[train]\nlr = inf\n"), "`train.lr` must be a finite number"),
    "lr nan": (_text("[train]\nlr = nan\n"), "`train.lr` must be a finite number"),
    "weight_decay inf": (_text("[train]\nweight_decay = inf\n"),
                         "`train.weight_decay` must be a finite number"),
    "negative seed": (_text("[collect]\ncollect_seed = -1\n"),
                      "`collect.collect_seed` must not be negative, not -1"),
    "negative eval seed": (_text("[evaluate]\neval_seed = -5\n"), "`evaluate.eval_seed`"),
    "not UTF-8": (_bytes(b'[plan]\nspec = "\xff\xfe"\n'), "not UTF-8 text (byte 0xff"),
    "nested 2000 deep": (_text("x = " + "[" * 2000 + "]" * 2000 + "\n"), "nested too deeply"),
    "other task": (_text('task = "acc"\n[plan]\nhorizon = 3\n'),
                   "the file is for task `acc`, but the command names `cartpole`"),
    "task not a name": (_text("task = 3\n"), "`task` must be a task name"),
    "too large": (_text("# " + "x" * (1 << 20) + "\n"), "larger than 1 MiB"),
    "a folder": (lambda p: (p.mkdir(), p)[1], "not a regular file"),
    "invalid TOML": (_text("[plan\n"), "invalid TOML"),
    "unknown option": (_text('[plan]\noptimizer = "cem"\n[plan.options]\nalpah = 0.2\n'),
                       "`plan.options`: optimizer `cem` has no option `alpah` (its options: "
                       "`elite_fraction`, `alpha`); did you mean `alpha`?"),
    "option of another optimizer": (_text('[plan.options]\nsampler = "numpy"\n'),
                                    "optimizer `cma` has no option `sampler` (its options: "
                                    "`pycma`)"),
    "option of the wrong type": (_text('[plan]\noptimizer = "cma-vec"\n[plan.options]\n'
                                       "sampler = 3\n"), "option `sampler` of optimizer "
                                 "`cma-vec`: expected str | None, got 3"),
    "options not a table": (_text("[plan]\noptions = 3\n"),
                            "`plan.options` must be a table (`[plan.options]`)"),
}


@pytest.mark.parametrize("case", HOSTILE)
def test_hostile_config_is_a_one_line_error(case: str, tmp_path: Path) -> None:
    make, message = HOSTILE[case]
    config = make(tmp_path / "c.toml")
    code, _, err = run_mbrl("collect", "cartpole", "--config", str(config), "--out",
                            str(tmp_path / "d.npz"), "--quiet")
    assert code == 2, err
    assert message in err, err
    if case not in ("smooth nan", "smooth inf", "lr inf", "lr nan", "weight_decay inf",
                    "negative seed", "negative eval seed", "unknown activation"):
        assert str(config) in err  # range errors name the key; file errors name the file
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "d.npz").exists()


@pytest.mark.parametrize(("flags", "message"), [
    (["--lr", "inf"], "`train.lr` must be a finite number"),
    (["--smooth", "nan"], "`plan.smooth` must be a finite number"),
    (["--collect-seed", "-1"], "`collect.collect_seed` must not be negative"),
    (["--activation", "gelu"], "unknown activation `gelu`"),
    (["--hidden", "100000", "100000"], "`train.hidden` widths must be between 1 and 65536"),
])
def test_bad_flags_are_config_errors(flags: list[str], message: str, tmp_path: Path) -> None:
    code, _, err = run_mbrl("run", "cartpole", "--run-dir", str(tmp_path / "r"), *flags,
                            "--quiet")
    assert code == 2 and message in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


def test_a_file_for_the_same_task_applies(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text('task = "cartpole"\n[plan]\nhorizon = 7\n')
    assert load_config("cartpole", path).plan.horizon == 7
    assert load_config(None, path).task == "cartpole"
    with pytest.raises(ConfigError, match="for task `cartpole`, but the command names `acc`"):
        load_config("acc", path)


def test_plan_options_reach_the_optimiser_and_round_trip(tmp_path: Path) -> None:
    from mbrl.config import PlanConfig, RunConfig, from_data
    from mbrl.optim import CEM, VectorisedCMA, make_optimizer
    from mbrl.planner import MPCPlanner

    path = tmp_path / "c.toml"
    path.write_text('[plan]\noptimizer = "cem"\n[plan.options]\nelite_fraction = 1\n'
                    "alpha = 0.25\n")
    config = validate(load_config("cartpole", path))
    assert config.plan.options == {"elite_fraction": 1.0, "alpha": 0.25}  # widened to float
    assert isinstance(config.plan.options["elite_fraction"], float)
    text = config.to_toml()
    assert "\n[plan.options]\nelite_fraction = 1.0\nalpha = 0.25\n\n[evaluate]" in text
    again = tmp_path / "again.toml"
    again.write_text(text)
    assert load_config("cartpole", again) == config
    assert config.to_dict()["plan"]["options"] == config.plan.options
    # no options: the same records as before `[plan.options]` existed
    plain = RunConfig("cartpole")
    assert "options" not in plain.to_dict()["plan"] and "options" not in plain.to_toml()
    opt = make_optimizer("cem", [0.0, 0.0], 0.5, 10, options=config.plan.options)
    assert isinstance(opt, CEM) and opt.n_elite == 10 and opt.alpha == 0.25
    planner = MPCPlanner(lambda s, a: s, lambda t: t[..., 0].sum(-1), -1.0, 1.0, config.plan)
    assert planner.optimizer_options == {"elite_fraction": 1.0, "alpha": 0.25}
    pycma = from_data({"plan": {"options": {"pycma": {"CMA_diagonal": True}}}}, "x", plain)
    assert pycma.plan.options == {"pycma": {"CMA_diagonal": True}}
    assert "\n[plan.options]\npycma = { CMA_diagonal = true }\n" in pycma.to_toml()
    vec = make_optimizer("cma-vec", [0.0], 0.5, 6, options={"sampler": "numpy"})
    assert isinstance(vec, VectorisedCMA) and vec.sampler == "numpy"
    with pytest.raises(ValueError, match="optimizer `cma-vec` has no option `alpha`"):
        MPCPlanner(lambda s, a: s, lambda t: t[..., 0].sum(-1), -1.0, 1.0,
                   PlanConfig(optimizer="cma-vec", options={"alpha": 0.1}))


def test_a_flag_that_changes_the_optimizer_rechecks_the_options(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text('[plan]\noptimizer = "cem"\n[plan.options]\nalpha = 0.2\n')
    code, _, err = run_mbrl("run", "cartpole", "--config", str(path), "--optimizer", "cma-vec",
                            "--run-dir", str(tmp_path / "r"), "--quiet")
    assert code == 2 and "Traceback" not in err
    assert err == ("mbrl: error: `plan.options`: optimizer `cma-vec` has no option `alpha` "
                   "(its options: `sampler`)\n")
    assert not (tmp_path / "r").exists()


def test_every_optimiser_documents_its_options() -> None:
    from mbrl.config import field_docs
    from mbrl.optim import OPTIMIZERS, optimizer_class, option_types

    docs = (Path(__file__).resolve().parents[2] / "docs" / "mbrl.md").read_text("utf-8")
    for name in OPTIMIZERS:
        options = optimizer_class(name).Options
        assert set(field_docs(options)) == set(option_types(name)), name
        for option in option_types(name):  # and each is a row of docs/mbrl.md's table
            assert any(line.startswith(f"| `{name}`") and f"| `{option}` |" in line
                       for line in docs.splitlines()), (name, option)


def test_activations_are_the_models() -> None:
    from mbrl.model import DynamicsModel

    for name in ACTIVATIONS:  # every name the config accepts builds a model
        DynamicsModel(2, 1, [4], name)
    config = load_config("cartpole")
    config.train.activation = "gelu"
    with pytest.raises(ConfigError, match=r"known: relu, tanh, silu\)"):
        validate(config)
