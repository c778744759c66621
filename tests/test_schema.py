"""Signal schemas (`stlc.schema`): each key's validator as data, input -> the exact messages,
and `SchemaSearch`, the one reader of the schema a `schema NAME` line names."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from stlc.diagnostics import StlError
from stlc.schema import Schema, SchemaSearch, Signal, shipped_specs_dir

GOOD: dict[str, Any] = {"name": "s", "signals": [{"name": "x"}]}

# (what is changed in GOOD, the messages after "invalid schema: ", in order)
BAD: list[tuple[dict[str, Any], list[str]]] = [
    ({"nmae": "s"}, ["unknown key `nmae` (expected one of `description`, `dt`, `env`, "
                     "`env_kwargs`, `interpolation`, `max_episode_steps`, `name`, "
                     "`not_model_inputs`, `not_model_targets`, `observation_keys`, "
                     "`signals`, `success`)"]),
    ({"success": "info.crashed or x"},
     ["`success` must name a key of the env's `info`, as `\"info.is_success\"` or "
      "`\"not info.crashed\"`, not 'info.crashed or x'"]),
    ({"success": 1}, ["`success` must name a key of the env's `info`, as "
                      "`\"info.is_success\"` or `\"not info.crashed\"`, not 1"]),
    ({"dt": "?"}, ["`dt` is not set ('?'): write the env's seconds per step (`dt = 0.05`, "
                   "from its documentation), or delete the line to count time in steps"]),
    ({"name": "1s"}, ["`name` must be an identifier such as `cartpole`"]),
    ({"dt": 0}, ["`dt` must be a positive number of seconds, not 0"]),
    ({"dt": True}, ["`dt` must be a positive number of seconds, not True"]),
    ({"dt": float("inf")}, ["`dt` must be a positive number of seconds, not inf"]),
    ({"env": 3}, ["`env` must be a string, not an integer"]),
    ({"signals": {}}, ["`signals` must be an array of tables (`[[signals]]`)"]),
    ({"signals": []}, ["a schema needs at least one `[[signals]]` table"]),
    ({"signals": [3]}, ["signal 1: must be a table"]),
    ({"signals": [{"name": "x", "units": "m"}]},
     ["signal 1: unknown key `units` (expected one of `bounds`, `description`, "
      "`interpolation`, `name`, `source`, `type`, `unit`)"]),
    ({"signals": [{"name": "2x"}]}, ["signal 1: `name` must be an identifier, not '2x'"]),
    ({"signals": [{"name": "x"}, {"name": "x"}]}, ["signal `x`: declared twice"]),
    ({"signals": [{"name": "x", "unit": [1]}]},
     ["signal `x`: `unit` must be a string, not an array"]),
    ({"signals": [{"name": "x", "type": "int"}]},
     ["signal `x`: `type` must be \"float\" or \"bool\", not 'int'"]),
    ({"signals": [{"name": "x", "bounds": [2, 1]}]},
     ["signal `x`: `bounds` must be `[low, high]` with low <= high"]),
    ({"signals": [{"name": "x", "bounds": [0, True]}]},
     ["signal `x`: `bounds` must be `[low, high]` with low <= high"]),
    ({"signals": [{"name": "x", "source": "obs0"}]},
     ["signal `x`: `source` must look like `obs[0]` or `desired_goal[2]`, not 'obs0'"]),
    ({"max_episode_steps": 0}, ["`max_episode_steps` must be a positive whole number, not 0"]),
    ({"max_episode_steps": 2**31},
     ["`max_episode_steps` must be a positive whole number, not 2147483648"]),
    ({"env_kwargs": {"render-mode": 1}},
     ["`env_kwargs` must be a table of keyword arguments "
      "(`env_kwargs = { render_mode = \"rgb_array\" }`)"]),
    ({"interpolation": "cubic"},
     ["`interpolation` must be \"constant\" or \"linear\", not 'cubic'"]),
    ({"signals": [{"name": "x", "interpolation": 1}]},
     ["signal `x`: `interpolation` must be \"constant\" or \"linear\", not 1"]),
    ({"signals": [{"name": "b", "type": "bool", "interpolation": "linear"}]},
     ["signal `b`: a bool signal is always held between samples: `interpolation` can only "
      "be \"constant\" here"]),
    ({"observation_keys": ["a", "a"]},
     ["`observation_keys` must be a list of distinct Dict observation keys such as "
      "`[\"observation\", \"desired_goal\"]`"]),
    # Every problem at once, in the order of the documented keys.
    ({"name": 3, "dt": -1, "signals": [{"name": "x", "type": "int", "bounds": 1}],
      "max_episode_steps": 1.5, "extra": 1},
     ["unknown key `extra` (expected one of `description`, `dt`, `env`, `env_kwargs`, "
      "`interpolation`, `max_episode_steps`, `name`, `not_model_inputs`, "
      "`not_model_targets`, `observation_keys`, `signals`, `success`)",
      "`name` must be an identifier such as `cartpole`",
      "`dt` must be a positive number of seconds, not -1",
      "signal `x`: `type` must be \"float\" or \"bool\", not 'int'",
      "signal `x`: `bounds` must be `[low, high]` with low <= high",
      "`max_episode_steps` must be a positive whole number, not 1.5"]),
]


@pytest.mark.parametrize(("change", "messages"), BAD, ids=[str(c) for c, _ in BAD])
def test_each_problem_is_one_e0401(change: dict[str, Any], messages: list[str]) -> None:
    with pytest.raises(StlError) as info:
        Schema.from_data({**GOOD, **change}, "p.schema.toml")
    diagnostics = info.value.diagnostics
    assert [d.message for d in diagnostics] == [f"invalid schema: {m}" for m in messages]
    assert {(d.code, d.path, d.help) for d in diagnostics} == {
        ("E0401", "p.schema.toml", "see docs/schemas.md for the schema format")}


def test_every_key_is_kept() -> None:
    schema = Schema.from_data({
        "name": "s", "env": "E-v0", "dt": 1, "description": "d", "max_episode_steps": 9,
        "env_kwargs": {"render_mode": "x"}, "observation_keys": ["a", "b"],
        "signals": [{"name": "x", "type": "bool", "unit": "m", "bounds": [0, 2],
                     "source": "a[1]", "description": "e"}]}, "p")
    assert schema == Schema("s", (Signal("x", "bool", "m", (0.0, 2.0), "a[1]", "e"),), 1.0,
                            "E-v0", "d", "p", 9, {}, ("a", "b"))
    assert isinstance(schema.dt, float) and dict(schema.env_kwargs) == {"render_mode": "x"}


def test_search_reads_the_first_folder_holding_the_name(tmp_path: Path) -> None:
    near, far = tmp_path / "near", tmp_path / "far"
    for folder, signal in ((near, "a"), (far, "b")):
        folder.mkdir()
        (folder / "mine.schema.toml").write_text(f'name = "mine"\n[[signals]]\nname = "{signal}"\n')
    search = SchemaSearch.of([str(near), far])
    assert search.folders == (near, far)
    found = search.load("mine")
    assert found is not None and found.names == ("a",)
    assert found.path == str(near / "mine.schema.toml")
    assert search.load("nothing_here") is None
    assert "mine" in search.names() and "cartpole" in search.names()


def test_search_falls_back_to_the_shipped_specs() -> None:
    found = SchemaSearch().load("cartpole")
    assert found == Schema.load(shipped_specs_dir() / "cartpole.schema.toml")


def test_search_raises_a_broken_files_diagnostics(tmp_path: Path) -> None:
    (tmp_path / "bad.schema.toml").write_text("name = \n")
    with pytest.raises(StlError) as info:
        SchemaSearch.of([tmp_path]).load("bad")
    assert [d.code for d in info.value.diagnostics] == ["E0401"]


def test_an_unknown_key_is_located_with_a_caret_and_a_close_match(tmp_path: Path) -> None:
    from stlc import render_text

    path = tmp_path / "t.schema.toml"
    path.write_text('name = "t"\ncolour = 3\n\n[[signals]]\nname = "x"\n\n[[signals]]\n'
                    'name = "y"\n  units = "m"\n', encoding="utf-8")
    with pytest.raises(StlError) as info:
        Schema.load(path)
    top, signal = info.value.diagnostics
    assert (top.span.line, top.span.column, top.label) == (2, 1, "not a schema key")
    assert (signal.span.line, signal.span.column, signal.span.end_column) == (9, 3, 8)
    assert signal.label == "did you mean `unit`?"
    text = render_text(info.value.diagnostics, info.value.sources)
    assert f"--> {path}:9:3\n" in text and "9 |   units = \"m\"\n" in text
    assert "  |   ^^^^^ did you mean `unit`?" in text


def test_a_key_written_another_way_is_still_reported_unlocated(tmp_path: Path) -> None:
    path = tmp_path / "t.schema.toml"
    path.write_text('name = "t"\nsignals = [{ name = "x", units = "m" }]\n', encoding="utf-8")
    with pytest.raises(StlError) as info:
        Schema.load(path)
    (diagnostic,) = info.value.diagnostics
    assert "unknown key `units`" in diagnostic.message and diagnostic.span.line == 0


def test_success_is_kept_normalised() -> None:
    schema = Schema.from_data({**GOOD, "success": "not   info.crashed"})
    assert schema.success == "not info.crashed"
    assert Schema.from_data(GOOD).success == ""


def test_a_dt_placeholder_is_located(tmp_path: Path) -> None:
    path = tmp_path / "t.schema.toml"
    path.write_text('name = "t"\ndt = "fill in: seconds per step"\n\n[[signals]]\nname = "x"\n',
                    encoding="utf-8")
    with pytest.raises(StlError) as info:
        Schema.load(path)
    (diagnostic,) = info.value.diagnostics
    assert (diagnostic.span.line, diagnostic.span.column) == (2, 1)
    assert diagnostic.label == "a placeholder to fill in"
    assert diagnostic.message.startswith("invalid schema: `dt` is not set")
