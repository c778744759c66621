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


def test_activations_are_the_models() -> None:
    from mbrl.model import DynamicsModel

    for name in ACTIVATIONS:  # every name the config accepts builds a model
        DynamicsModel(2, 1, [4], name)
    config = load_config("cartpole")
    config.train.activation = "gelu"
    with pytest.raises(ConfigError, match=r"known: relu, tanh, silu\)"):
        validate(config)
