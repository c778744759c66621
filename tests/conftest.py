"""Fixtures shared by the test modules. Helper functions they share (`load_benchmark`,
`predict_in_threads`) live beside this file in shared_helpers.py: pytest puts this folder on
`sys.path` when it loads this conftest, so every test under tests/ imports them by name."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def at_root(monkeypatch: pytest.MonkeyPatch) -> None:
    """Run from the repository root with colour off: paths and output as the goldens hold."""
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv("NO_COLOR", "1")
