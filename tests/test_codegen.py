"""`stlc compile` and `stlc.codegen`: the generated module equals the in-process kernel, runs
without stlc installed, and no spec can smuggle code into it."""

from __future__ import annotations

import io
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cli_run import run_cli
from formula_strategies import SCHEMA, formulas, traces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from registered import STANDALONE, STANDALONE_NAMES, as_input, as_numpy
from temporal_nodes import Always

import stlc
from stlc import ast
from stlc.backends.scalar import literal
from stlc.cli import IOStreams, main
from stlc.codegen import CodegenError, generate
from stlc.program import Spec
from stlc.schema import Schema, Signal

SPECS = Path(__file__).resolve().parent.parent / "specs"


def load_module(text: str) -> dict[str, Any]:
    namespace: dict[str, Any] = {"__name__": "generated"}
    exec(compile(text, "<generated>", "exec"), namespace)
    return namespace


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formulas(), traces(), st.sampled_from(STANDALONE_NAMES),
       st.sampled_from([None, 0.25]))
def test_generated_module_equals_kernel(formula: ast.Node, trace: np.ndarray, backend: str,
                                        smooth: float | None) -> None:
    spec = Spec("prop", formula, SCHEMA)
    module = load_module(generate(spec, backend, smooth=smooth))  # type: ignore[arg-type]
    kernel = stlc.compile(spec, backend, smooth=smooth)  # type: ignore[arg-type]
    arg = as_input(kernel, trace)
    np.testing.assert_array_equal(as_numpy(module["robustness_signal"](arg)),
                                  as_numpy(kernel.signal(arg)))
    np.testing.assert_array_equal(as_numpy(module["robustness"](arg)), as_numpy(kernel(arg)))


@pytest.mark.parametrize("backend", STANDALONE)
def test_module_runs_standalone(tmp_path: Path, backend: str) -> None:
    out = tmp_path / "kernel.py"
    assert main(["compile", str(SPECS / "cartpole.stl"), "--backend", backend, "-o", str(out)],
                IOStreams(io.StringIO(), io.StringIO())) == 0
    # A fresh interpreter that cannot import stlc (-I: no user site, no cwd; the path hook
    # refuses it) must run the module and never load stlc.
    script = (
        "import sys, importlib.abc\n"
        "class NoStlc(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'stlc' or name.startswith('stlc.'):\n"
        "            raise ImportError('stlc is not allowed here')\n"
        "sys.meta_path.insert(0, NoStlc())\n"
        f"import runpy; m = runpy.run_path({str(out)!r})\n"
        "import numpy as np\n"
        "trace = np.zeros((3, 7, 4)); trace[..., 0] = 0.05\n"
        "trace = m['OPS'].asarray(trace)\n"  # the backend's own array type: a torch tensor...
        "r = m['robustness'](trace); s = m['robustness_signal'](trace)\n"
        "assert tuple(r.shape) == (3,) and tuple(s.shape) == (3, 7), (r.shape, s.shape)\n"
        "assert abs(float(r[0]) - 0.05) < 1e-12, r\n"
        "assert not [k for k in sys.modules if k.startswith('stlc')]\n"
        "print('ok')\n"
    )
    done = subprocess.run([sys.executable, "-I", "-c", script], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"


HOSTILE = [
    'x"); import os; os.system("echo pwned") #',
    "x'\n__import__('os')",
    'x"""\nimport os\n"""',
    "x\u00e9",
    "1x",
    "",
]


@pytest.mark.parametrize("name", HOSTILE)
def test_hostile_signal_names_are_refused(name: str) -> None:
    # The checker only lets identifiers through; build the schema by hand to get past it.
    schema = Schema("evil", (Signal(name),))
    spec = Spec("s", Always(None, ast.Compare("<", ast.Name(name), ast.Num(1.0))), schema)
    with pytest.raises(CodegenError, match="not an identifier"):
        generate(spec)


@pytest.mark.parametrize("name", HOSTILE)
def test_hostile_spec_and_schema_names_are_refused(name: str) -> None:
    ok = Schema.from_signals("s", {"x": "float"})
    formula = ast.Compare("<", ast.Name("x"), ast.Num(1.0))
    with pytest.raises(CodegenError):
        generate(Spec(name, formula, ok))
    with pytest.raises(CodegenError):
        generate(Spec("s", formula, Schema(name, ok.signals)))


def test_numbers_are_literals_or_refused() -> None:
    for value in (0.1, -0.0, 1e-300, 1.7976931348623157e308, 3, -5.5e-07):
        assert float(eval(literal(value), {"math": math})) == value
    assert literal(math.inf) == "math.inf" and literal(-math.inf) == "-math.inf"
    assert literal(math.nan) == "math.nan"  # `x < 0 / 0` folds to a NaN constant
    for bad in ("1", True, None, [1.0]):
        with pytest.raises(CodegenError):
            literal(bad)


def test_compile_cli(tmp_path: Path) -> None:
    spec = SPECS / "cartpole.stl"
    code, out, err = run_cli("compile", str(spec))
    assert code == 0 and "def robustness(trace" in out and "import numpy as np" in out
    assert "import stlc" not in out and "from stlc" not in out
    target = tmp_path / "k.py"
    assert run_cli("compile", str(spec), "-o", str(target))[0] == 0
    first = target.read_text()
    code, _, err = run_cli("compile", str(spec), "--backend", "torch", "-o", str(target))
    assert code == 2 and "--force" in err and target.read_text() == first
    code, _, _ = run_cli("compile", str(spec), "--backend", "torch", "-o", str(target),
                         "--force")
    assert code == 0 and "import torch" in target.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k.py"]  # no temporary left


def test_compile_cli_errors(tmp_path: Path) -> None:
    two = tmp_path / "two.stl"
    two.write_text("signal x: float\nspec a = always (x < 1)\nspec b = eventually (x > 0)\n")
    code, _, err = run_cli("compile", str(two))
    assert code == 2 and "`a`, `b`" in err and "--spec" in err
    code, out, _ = run_cli("compile", str(two), "--spec", "b")
    assert code == 0 and "SPEC = 'b'" in out
    code, _, err = run_cli("compile", str(two), "--spec", "c")
    assert code == 2 and "no spec `c`" in err
    code, _, err = run_cli("compile", str(tmp_path / "missing.stl"))
    assert code == 2 and "cannot read" in err
    bad = tmp_path / "bad.stl"
    bad.write_text("signal x: float\nspec a = always (y < 1)\n")
    code, _, err = run_cli("compile", str(bad))
    assert code == 1 and "error[" in err
    code, _, err = run_cli("compile", str(two), "--spec", "a", "--smooth", "-1")
    assert code == 2 and "positive temperature" in err
