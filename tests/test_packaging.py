"""Every Python package of the source tree ships in the wheel.

pyproject.toml lists the packages by name (`[tool.setuptools] packages`), so a new subpackage
(a folder with an `__init__.py` under `stlc/` or `mbrl/`) must be added there, or the wheel
lacks it and an installed `mbrl` fails on import (issue 24 made `mbrl/optim.py` a package, and
only the install check, at the very end of CI, noticed). This test says so in seconds.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _listed() -> set[str]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    return set(config["tool"]["setuptools"]["packages"])


def _source_packages() -> set[str]:
    found = set()
    for top in ("stlc", "mbrl"):
        for init in (ROOT / top).rglob("__init__.py"):
            found.add(".".join(init.parent.relative_to(ROOT).parts))
    return found


def test_every_source_package_is_listed_in_pyproject() -> None:
    missing = _source_packages() - _listed()
    assert not missing, f"add to [tool.setuptools] packages in pyproject.toml: {sorted(missing)}"


def test_the_rule_sees_the_packages() -> None:
    assert {"stlc", "stlc.backends", "mbrl", "mbrl.optim"} <= _source_packages()
