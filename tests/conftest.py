"""Fixtures shared by the test modules. Helper functions they share (`load_benchmark`,
`predict_in_threads`) live beside this file in shared_helpers.py: pytest puts this folder on
`sys.path` when it loads this conftest, so every test under tests/ imports them by name."""

from __future__ import annotations

from pathlib import Path

import pytest
from slow_tier import is_slow

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def at_root(monkeypatch: pytest.MonkeyPatch) -> None:
    """Run from the repository root with colour off: paths and output as the goldens hold."""
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv("NO_COLOR", "1")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The slow tier (tests/slow_tier.py) gets the `slow` marker: `-m "not slow"` leaves it out."""
    for item in items:
        if is_slow(item.nodeid):
            item.add_marker(pytest.mark.slow)
