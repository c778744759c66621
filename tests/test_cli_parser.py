"""`stlc.cli_parser`: the parser both command lines use, with close-match hints in its errors
and defaults in its help."""

from __future__ import annotations

import argparse

import pytest
from cli_run import run_cli

from stlc.cli_parser import HintingParser, close_match


def _parser() -> HintingParser:
    parser = HintingParser(prog="tool")
    sub = parser.add_subparsers(dest="command")
    run = sub.add_parser("run")
    run.add_argument("--horizon", type=int, default=20, help="steps looked ahead")
    run.add_argument("--out", default="runs", help="folder [runs/TASK]")
    run.add_argument("--quiet", action="store_true", help="no bars")
    run.add_argument("--name", help="a name")
    other = sub.add_parser("other")
    other.add_argument("--horizontal", action="store_true")
    return parser


def _error(parser: argparse.ArgumentParser, argv: list[str],
           capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as info:
        parser.parse_args(argv)
    assert info.value.code == 2
    return capsys.readouterr().err.splitlines()[-1]


def test_an_unknown_option_gets_the_closest_option_of_its_subcommand(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert _error(_parser(), ["run", "--horizn", "3"], capsys) == (
        "tool: error: unrecognized arguments: --horizn 3; did you mean `--horizon`?")
    assert _error(_parser(), ["run", "--horizn=3", "--qiet"], capsys).endswith(
        "did you mean `--horizon`, `--quiet`?")
    # `--horizontal` is the other subcommand's: never offered to `run`
    assert _error(_parser(), ["other", "--horizn"], capsys).endswith(
        "did you mean `--horizontal`?")
    assert _error(_parser(), ["run", "--zzz"], capsys) == (
        "tool: error: unrecognized arguments: --zzz")


def test_an_invalid_choice_gets_the_closest_choice(capsys: pytest.CaptureFixture[str]) -> None:
    assert _error(_parser(), ["rn"], capsys).endswith(
        "invalid choice: 'rn' (choose from 'run', 'other'); did you mean `run`?")
    assert close_match("xyz", ["run"]) is None


def test_help_shows_defaults_worth_showing() -> None:
    sub = _parser()._subparsers._group_actions[0].choices["run"]  # type: ignore[union-attr]
    text = " ".join(sub.format_help().split())
    assert "steps looked ahead (default: 20)" in text
    assert "folder [runs/TASK]" in text and "[runs/TASK] (default" not in text
    assert "no bars" in text and "no bars (default" not in text  # False: not worth it
    assert "a name (default" not in text  # None: no default


def test_stlc_hints_options_and_commands(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, _ = run_cli("eval", "x.stl", "--trace", "t.csv", "--fromat", "json")
    assert code == 2
    assert capsys.readouterr().err.endswith(
        "stlc: error: unrecognized arguments: --fromat json; did you mean `--format`?\n")
    code, _, _ = run_cli("evl", "x.stl")
    assert code == 2 and capsys.readouterr().err.endswith("did you mean `eval`?\n")
    code, _, _ = run_cli("eval", "x.stl", "--trace", "t.csv", "--format", "jsn")
    assert code == 2 and capsys.readouterr().err.endswith("did you mean `json`?\n")
