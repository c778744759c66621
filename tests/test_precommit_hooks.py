"""The pre-commit hooks (`.pre-commit-hooks.yaml`), run the way pre-commit runs them.

pre-commit is not installed here, so the test does its part: it reads the manifest, keeps the
file names a hook's `files` and `types` select, and runs `entry` + `args` + file names with
the environment's `bin` first on `PATH`, from the folder holding the files (pre-commit runs
from the repository root with relative names). A good spec passes, a bad one fails with its
located error, `stlc-fmt` rewrites a file into canonical form and `args: [--check]` turns it
into a check.

The manifest is written in JSON, which is YAML too: PyYAML is not in the environment, and
JSON lets the standard library parse the very file pre-commit reads. Where PyYAML is
importable the test also checks that it reads the same hooks.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest

from stlc.fmt import format_source

ROOT = Path(__file__).resolve().parent.parent
MANIFEST = ROOT / ".pre-commit-hooks.yaml"
BIN = Path(sys.executable).parent

# The keys pre-commit's manifest schema knows (pre-commit.com, "Creating new hooks").
KNOWN_KEYS = frozenset({
    "id", "name", "entry", "language", "files", "exclude", "types", "types_or",
    "exclude_types", "always_run", "fail_fast", "verbose", "pass_filenames",
    "require_serial", "description", "language_version", "minimum_pre_commit_version",
    "args", "stages", "additional_dependencies",
})


def manifest() -> list[dict[str, Any]]:
    hooks: list[dict[str, Any]] = json.loads(MANIFEST.read_text(encoding="utf-8"))
    return hooks


HOOKS = {hook["id"]: hook for hook in manifest()}


def selected(hook: dict[str, Any], names: list[str]) -> list[str]:
    """The names pre-commit would pass: `files` matches, and `types` is only `file`."""
    assert set(hook.get("types", ["file"])) == {"file"}
    return [n for n in names if re.search(hook["files"], n)]


def run_hook(hook_id: str, names: list[str], cwd: Path,
             args: list[str] | None = None) -> subprocess.CompletedProcess[str]:
    hook = HOOKS[hook_id]
    argv = [*shlex.split(hook["entry"]), *(hook.get("args", []) if args is None else args),
            *selected(hook, names)]
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
           "NO_COLOR": "1"}
    env.pop("FORCE_COLOR", None)
    return subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=120, check=False)


def test_the_manifest_is_json_and_yaml() -> None:
    hooks = manifest()
    assert isinstance(hooks, list) and all(isinstance(h, dict) for h in hooks)
    try:
        import yaml
    except ImportError:
        return  # not in the environment (see the module docstring)
    assert yaml.safe_load(MANIFEST.read_text(encoding="utf-8")) == hooks


def test_the_hooks_are_declared() -> None:
    assert list(HOOKS) == ["stlc-check", "stlc-fmt"]
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    for hook in HOOKS.values():
        assert set(hook) <= KNOWN_KEYS, set(hook) - KNOWN_KEYS
        assert {"id", "name", "entry", "language"} <= set(hook)
        assert hook["language"] == "python"  # pre-commit pip-installs this repository
        assert shlex.split(hook["entry"])[0] in scripts
        # `types: [text]` would lean on identify's guess for `.stl`, which some tools
        # know as a binary 3D-model format: select by name only
        assert hook["types"] == ["file"]
        assert re.search(hook["files"], "specs/cartpole.stl")
        assert not re.search(hook["files"], "specs/cartpole.schema.toml")
        assert not re.search(hook["files"], "notes.stl.orig")
    assert shlex.split(HOOKS["stlc-check"]["entry"]) == ["stlc", "check"]
    assert shlex.split(HOOKS["stlc-fmt"]["entry"]) == ["stlc", "fmt"]
    assert HOOKS["stlc-fmt"]["args"] == ["--write"]


GOOD = "schema cartpole\n\nspec balance = always (abs(x) < 0.1 and abs(theta) < 12 deg)\n"
BAD = "signal x: float\nspec a = always y > 0\n"
UGLY = "signal x: float\nspec a = G[0,5] (x>0 & !(x > 1))   # stays\n"


@pytest.fixture
def repo(tmp_path: Path) -> Path:
    (tmp_path / "specs").mkdir()
    (tmp_path / "specs" / "good.stl").write_text(GOOD)
    (tmp_path / "specs" / "bad.stl").write_text(BAD)
    (tmp_path / "ugly.stl").write_text(UGLY)
    (tmp_path / "README.md").write_text("not a spec: {\n")
    return tmp_path


def test_check_passes_a_good_file(repo: Path) -> None:
    result = run_hook("stlc-check", ["specs/good.stl", "README.md"], repo)
    assert result.returncode == 0, result.stderr
    assert "specs/good.stl: ok (1 spec, schema cartpole)" in result.stdout


def test_check_fails_a_bad_file_with_its_located_error(repo: Path) -> None:
    result = run_hook("stlc-check", ["specs/good.stl", "specs/bad.stl", "README.md"], repo)
    assert result.returncode == 1
    assert "error[E0101]: unknown name `y`" in result.stderr
    assert "--> specs/bad.stl:2:17" in result.stderr
    assert "Traceback" not in result.stderr
    assert "specs/good.stl: ok" in result.stdout  # every file is still checked


def test_fmt_rewrites_a_file_into_canonical_form(repo: Path) -> None:
    result = run_hook("stlc-fmt", ["ugly.stl", "specs/good.stl", "README.md"], repo)
    # pre-commit fails the run because a file changed; the hook itself succeeds
    assert result.returncode == 0, result.stderr
    assert result.stderr == "reformatted ugly.stl\n"
    text = (repo / "ugly.stl").read_text()
    assert text == format_source(UGLY, "ugly.stl") != UGLY
    assert text == "signal x: float\nspec a = always[0, 5] (x > 0 and not x > 1)  # stays\n"
    assert (repo / "specs" / "good.stl").read_text() == GOOD
    assert (repo / "README.md").read_text() == "not a spec: {\n"
    again = run_hook("stlc-fmt", ["ugly.stl"], repo)
    assert (again.returncode, again.stderr) == (0, "")


def test_fmt_as_a_check_leaves_files_alone(repo: Path) -> None:
    result = run_hook("stlc-fmt", ["ugly.stl", "specs/good.stl"], repo, args=["--check"])
    assert result.returncode == 1
    assert result.stderr == "would reformat ugly.stl\n"
    assert (repo / "ugly.stl").read_text() == UGLY


def test_fmt_reports_a_syntax_error_and_writes_nothing(repo: Path) -> None:
    (repo / "broken.stl").write_text("signal x: float\nspec a = x >\n")
    result = run_hook("stlc-fmt", ["broken.stl"], repo)
    assert result.returncode == 1
    assert "--> broken.stl:" in result.stderr and "error[E" in result.stderr
    assert (repo / "broken.stl").read_text() == "signal x: float\nspec a = x >\n"
