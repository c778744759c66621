"""Every public name has a reference entry with an example that runs (issue 28).

The public names are the site's API pages (docs/site_hooks.py `API`: `stlc.__all__`, and
mbrl's `Task`, Gymnasium ids, wrapper, optimisers and planner). For each, the docstring the
reference shows (a class's or function's own, a constant's attribute docstring, as
mkdocstrings reads them) must hold a `>>>` example, and its examples run here as doctests,
in the namespace of the module that defines the name (as `doctest.testmod` runs them).
"""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import inspect
import io
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parent.parent


def site_hooks() -> ModuleType:
    spec = importlib.util.spec_from_file_location("site_hooks", ROOT / "docs" / "site_hooks.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


HOOKS = site_hooks()
NAMES = [name for page in HOOKS.API for name in HOOKS.public_names(page)]


def namespace(name: str) -> dict[str, object]:
    """The globals an example of `name` runs in: its defining module's, else its module's."""
    module_name, _, attr = name.rpartition(".")
    module = importlib.import_module(module_name)
    obj = getattr(module, attr)
    defined_in = getattr(obj, "__module__", None)
    if (inspect.isclass(obj) or inspect.isroutine(obj) or hasattr(obj, "__wrapped__")) \
            and isinstance(defined_in, str) and defined_in in sys.modules:
        module = sys.modules[defined_in]
    return dict(vars(module))


def run_examples(name: str, text: str, globs: dict[str, object] | None = None
                 ) -> tuple[int, str]:
    """(examples attempted, the report of those that failed) for one docstring."""
    test = doctest.DocTestParser().get_doctest(text, globs or {}, name, None, 0)
    out = io.StringIO()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS, verbose=False)
    runner.run(test, out=out.write)
    return len(test.examples), out.getvalue()


def test_the_public_names_are_all_of_stlcs_and_mbrls() -> None:
    import stlc

    assert [n.removeprefix("stlc.") for n in NAMES if n.startswith("stlc.")] == stlc.__all__
    for expected in ("mbrl.Task", "mbrl.wrappers.RobustnessWrapper", "mbrl.optim.BoxOptimizer",
                     "mbrl.optim.make_optimizer", "mbrl.planner.MPCPlanner",
                     "mbrl.registration.ACC_ID"):
        assert expected in NAMES


@pytest.mark.parametrize("name", NAMES)
def test_every_public_name_has_an_example_that_runs(name: str) -> None:
    text = HOOKS.docstring(name)
    assert text, f"{name} has no docstring: the reference would show nothing"
    attempted, failures = run_examples(name, text, namespace(name))
    assert attempted, f"{name}'s docstring has no `>>>` example"
    assert not failures, failures


def test_a_failing_example_is_reported() -> None:
    attempted, failures = run_examples("demo", "Doc.\n\n>>> 1 + 1\n3\n")
    assert attempted == 1 and "Expected:\n    3\nGot:\n    2" in failures
    assert run_examples("demo", "Doc without an example.")[0] == 0
