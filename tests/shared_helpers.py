"""Helpers that several test files share (tests/conftest.py puts this folder on the path, so any
test under tests/ imports them with `from shared_helpers import ...`):

- `load_benchmark(name)`: a script of benchmarks/ as a module, for the tests that call its
  functions or its `main(argv)` in-process;
- `predict_in_threads(model, inputs, repeats)`: a model's `predict` called from one thread per
  input at once, what every "predict is thread-safe" test runs.
"""

from __future__ import annotations

import importlib
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

ROOT = Path(__file__).resolve().parent.parent


def load_benchmark(name: str) -> ModuleType:
    """benchmarks/<name>.py imported as `benchmarks.<name>` (once per process, as any import),
    with the repository root on the path so the script's own `from benchmarks import ...` works."""
    if not (ROOT / "benchmarks" / f"{name}.py").is_file():
        raise FileNotFoundError(f"no benchmark script benchmarks/{name}.py")
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    return importlib.import_module(f"benchmarks.{name}")


def predict_in_threads(model: Any, inputs: Sequence[tuple[Any, Any]],
                       repeats: int) -> list[list[Any]]:
    """`model.predict(state, action)` called `repeats` times under `torch.inference_mode()` in
    one thread per `(state, action)` of `inputs`, all threads started before any is joined.
    Returns each thread's outputs, in the order of `inputs`; an exception in a thread is raised
    here."""
    import torch

    got: dict[int, list[Any]] = {}
    failed: list[BaseException] = []

    def work(i: int) -> None:
        try:
            with torch.inference_mode():
                got[i] = [model.predict(*inputs[i]) for _ in range(repeats)]
        except BaseException as error:  # handed to the caller's thread below
            failed.append(error)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(inputs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if failed:
        raise failed[0]
    return [got[i] for i in range(len(inputs))]
