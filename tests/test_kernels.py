"""Kernel unit tests: each operator on hand-computed traces, the API contract, the shipped specs.

The hand-computed values come from docs/semantics.md by hand, not from the reference
evaluator, so a shared misreading of the docs would still show up here. Every backend of the
registry (`stlc.backends.TABLE`, through `registered.BACKENDS`) runs the same cases.
"""

from __future__ import annotations

import importlib
import math
import sys
import typing
from pathlib import Path

import numpy as np
import pytest
import torch
from reference import evaluate
from registered import BACKENDS, as_input, as_numpy
from temporal_nodes import (
    Always,
    Eventually,
    Historically,
    Next,
    Once,
    Release,
    Since,
    Until,
    node_name,
)

import stlc
from stlc import ast, backends, codegen, ir
from stlc.lower import lower
from stlc.program import Spec
from stlc.schema import Schema, shipped_specs_dir

INF = math.inf
SCHEMA = Schema.from_signals("t", {"x": "float", "y": "float", "b": "bool"})
X_POS = ast.Compare(">", ast.Name("x"), ast.Num(0.0))  # rho = x
Y_POS = ast.Compare(">", ast.Name("y"), ast.Num(0.0))  # rho = y


def iv(lo: int, hi: float) -> ast.Interval:
    return ast.Interval(lo, hi)


def signal(formula: ast.Node, x: list[float], y: list[float] | None = None,
           b: list[float] | None = None, backend: str = "numpy") -> list[float]:
    y = y if y is not None else [0.0] * len(x)
    b = b if b is not None else [0.0] * len(x)
    trace = np.array([x, y, b], dtype=np.float64).T
    k = stlc.compile(Spec("t", formula, SCHEMA), backend)  # type: ignore[arg-type]
    return as_numpy(k.signal(as_input(k, trace))).tolist()  # type: ignore[no-any-return]


X = [3.0, -1.0, 2.0, 5.0, 0.0]
Y = [-2.0, 4.0, -3.0, 1.0, 6.0]

CASES = [
    ("always[1,2]", Always(iv(1, 2), X_POS), [-1.0, 2.0, 0.0, 0.0, INF]),
    ("always", Always(None, X_POS), [-1.0, -1.0, 0.0, 0.0, 0.0]),
    ("eventually[0,1]", Eventually(iv(0, 1), X_POS), [3.0, 2.0, 5.0, 5.0, 0.0]),
    ("eventually[2,inf]", Eventually(iv(2, INF), X_POS), [5.0, 5.0, 0.0, -INF, -INF]),
    ("window past the end", Eventually(iv(7, 9), X_POS), [-INF] * 5),
    ("historically[0,1]", Historically(iv(0, 1), X_POS), [3.0, -1.0, -1.0, 2.0, 0.0]),
    ("once[1,2]", Once(iv(1, 2), X_POS), [-INF, 3.0, 3.0, 2.0, 5.0]),
    ("next", Next(X_POS), [-1.0, 2.0, 5.0, 0.0, -INF]),
    # strict until: f need not hold where g does. At t=0, t'=1: min(g=4, f(0)=3) = 3.
    ("until[0,2]", Until(iv(0, 2), X_POS, Y_POS), [3.0, 4.0, 2.0, 5.0, 6.0]),
    # at t=0: t'=1: min(4, 3) = 3; t'=2: min(-3, 3, -1) = -3 -> 3
    ("until[1,2]", Until(iv(1, 2), X_POS, Y_POS), [3.0, -1.0, 2.0, 5.0, -INF]),
    ("release[0,1]", Release(iv(0, 1), X_POS, Y_POS), [-2.0, -1.0, -3.0, 1.0, 6.0]),
    # since at t=2 over s in [0, 2]: s=2: g=-3; s=1: min(4, x(2)=2) = 2; s=0: min(-2, ..) -> 2
    ("since[0,2]", Since(iv(0, 2), X_POS, Y_POS), [-2.0, 4.0, 2.0, 2.0, 6.0]),
    ("implies", ast.Implies(X_POS, Y_POS), [-2.0, 4.0, -2.0, 1.0, 6.0]),
    ("iff", ast.Iff(X_POS, Y_POS), [-2.0, -1.0, -2.0, 1.0, 0.0]),
    ("true", ast.BoolConst(True), [INF] * 5),
    ("bool signal", ast.Name("b"), [INF, -INF, -INF, INF, -INF]),
]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(("name", "formula", "want"), CASES, ids=[c[0] for c in CASES])
def test_operator_by_hand(name: str, formula: ast.Node, want: list[float], backend: str) -> None:
    assert signal(formula, X, Y, b=[1, 0, 0, 1, 0], backend=backend) == want
    assert evaluate(formula, {"x": X, "y": Y, "b": [1, 0, 0, 1, 0]}, 5) == want


def test_strict_until_differs_from_non_strict() -> None:
    # f is false where g becomes true: strict until holds, non-strict does not.
    x, y = [1.0, -5.0], [-1.0, 2.0]
    strict = signal(Until(None, X_POS, Y_POS), x, y)
    non_strict = signal(Until(None, X_POS, ast.And(X_POS, Y_POS)), x, y)
    assert strict[0] == 1.0 and non_strict[0] == -1.0


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("formula", [
    Always(iv(0, 37), X_POS), Eventually(iv(5, 60), X_POS),
    Until(iv(0, 45), X_POS, Y_POS), Until(iv(3, 50), X_POS, Y_POS),
    Release(iv(0, INF), X_POS, Y_POS), Since(iv(2, 40), X_POS, Y_POS),
    Until(iv(0, 63), X_POS, Y_POS), Until(iv(0, 64), X_POS, Y_POS),
], ids=lambda f: node_name(f) + (str(f.interval.hi) if getattr(f, "interval", None) else ""))
def test_long_windows_match_reference(formula: ast.Node, backend: str) -> None:
    k = stlc.compile(Spec("t", formula, SCHEMA), backend)  # type: ignore[arg-type]
    for steps in (1, 2, 7, 64, 150):  # one kernel for every length: numba compiles once
        rng = np.random.default_rng(steps)
        x, y = rng.normal(size=steps), rng.normal(size=steps)
        want = evaluate(formula, {"x": x.tolist(), "y": y.tolist()}, steps)
        trace = np.stack([x, y, np.zeros(steps)], axis=-1)
        np.testing.assert_allclose(as_numpy(k.signal(as_input(k, trace))), want)


NUM = ast.Num


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("formula", [
    Eventually(None, Always(None, X_POS)),
    Always(None, Eventually(None, X_POS)),
    Always(None, ast.Compare("<", ast.Call("abs", (ast.Name("x"),)), NUM(0.5))),
    Always(iv(0, 2), ast.Compare("<", ast.Name("x"), ast.Name("y"))),
    Eventually(iv(0, 3), ast.Not(ast.Compare("<", NUM(1.0), ast.Name("x")))),
    Always(None, ast.And(ast.Compare(">", ast.BinOp("+", ast.Name("x"), NUM(2.0)),
                                         NUM(1.0)),
                             ast.Compare("<", ast.BinOp("+", NUM(3.0), ast.Name("y")),
                                         NUM(0.0)))),
    Eventually(None, Always(None, ast.Or(X_POS, Y_POS))),
    Always(iv(0, 1), Always(iv(0, 2), X_POS)),
], ids=str)
def test_value_at_zero_rewrites_are_exact(formula: ast.Node, backend: str) -> None:
    """The t = 0 plan (reductions pushed through min/max, +-c, -, and `F G x` read as
    max(x(T - 1), min x)) gives the definition's value, bit for bit, at +-inf and NaN too."""
    k = stlc.compile(Spec("t", formula, SCHEMA), backend)  # type: ignore[arg-type]
    for x in ([3.0, -1.0, 2.0, 5.0, 0.0], [INF, 1.0, -INF, 2.0, 0.5],
              [1.0, math.nan, 2.0, 0.0, 4.0], [INF, INF, INF, INF, INF], [-INF] * 5,
              [2.0, 1.0, 0.0, -1.0, math.nan], [7.0]):  # one kernel: numba compiles once
        y = [v * -0.5 + 1.0 for v in x]
        want = evaluate(formula, {"x": x, "y": y, "b": [0.0] * len(x)}, len(x))[0]
        trace = as_input(k, np.array([x, y, [0.0] * len(x)], dtype=np.float64).T)
        got = float(as_numpy(k(trace)))
        if math.isnan(want):
            assert math.isnan(got), x
        else:
            assert got == want, x
        assert got == float(as_numpy(k.signal(trace))[0]) or math.isnan(got), x


def test_shared_subformulas_are_one_node() -> None:
    g = Always(iv(0, 5), X_POS)
    root = lower(ast.And(g, ast.Or(g, Eventually(None, g))), SCHEMA)
    assert sum(n.kind == "winmin" for n in ir.nodes(root)) == 1
    assert lower(ast.Not(ast.Not(X_POS)), SCHEMA) is lower(X_POS, SCHEMA)


def test_shapes_dtypes_and_mappings() -> None:
    kernel = stlc.compile(Spec("t", Always(iv(0, 2), X_POS), SCHEMA))
    batch = np.zeros((4, 2, 6, 3), dtype=np.float32)
    assert kernel(batch).shape == (4, 2) and kernel(batch).dtype == np.float32
    assert kernel.signal(batch).shape == (4, 2, 6)
    ints = np.zeros((6, 3), dtype=np.int64)
    assert kernel.signal(ints).dtype == np.float64
    # Mappings need only the signals the spec reads; others are ignored.
    out = kernel.signal({"x": np.arange(4.0), "unrelated": "ignored"})
    assert out.tolist() == [0.0, 1.0, 2.0, 3.0]
    assert kernel({"x": [[1.0, 2.0], [3.0, 0.5]]}).tolist() == [1.0, 0.5]
    # A formula that reads no signal still has the batch shape.
    const = stlc.compile(Spec("c", Always(None, ast.BoolConst(True)), SCHEMA))
    assert const(batch).shape == (4, 2) and np.isinf(const(batch)).all()


@pytest.mark.parametrize(("trace", "message"), [
    (np.zeros((5, 2)), r"\(\.\.\., T, 3\)"),
    (np.zeros((0, 3)), "T >= 1"),
    (np.zeros(3), r"\(\.\.\., T, 3\)"),
    ({"y": np.zeros(3)}, "missing from the trace: `x`"),
    ({"x": np.zeros(3), "y": np.zeros(4)}, "differ in shape"),
])
def test_bad_traces_are_clear_errors(trace: object, message: str) -> None:
    kernel = stlc.compile(Spec("t", Until(None, X_POS, Y_POS), SCHEMA))
    with pytest.raises(ValueError, match=message):
        kernel(trace)


def test_bad_options() -> None:
    spec = Spec("t", X_POS, SCHEMA)
    with pytest.raises(ValueError, match="unknown backend"):
        stlc.compile(spec, "jax")  # type: ignore[arg-type]
    for bad in (0.0, -1.0, INF, "1"):
        with pytest.raises(ValueError, match="positive temperature"):
            stlc.compile(spec, smooth=bad)  # type: ignore[arg-type]


def test_torch_keeps_dtype_device_and_gives_subgradients() -> None:
    kernel = stlc.compile(Spec("t", Always(None, X_POS), SCHEMA), "torch")
    trace = torch.tensor([[[1.0, 0, 0], [0.5, 0, 0], [0.5, 0, 0], [2.0, 0, 0]]],
                         dtype=torch.float32, requires_grad=True)
    rob = kernel(trace)
    assert rob.dtype == torch.float32 and rob.device == trace.device and rob.shape == (1,)
    rob.sum().backward()
    assert trace.grad is not None
    grad = trace.grad[0, :, 0]
    # A tie between steps 1 and 2: the gradient is a subgradient (weights summing to 1 on
    # the minimisers), never spread onto the non-minimal steps.
    assert float(grad.sum()) == pytest.approx(1.0)
    assert float(grad[0]) == 0.0 and float(grad[3]) == 0.0


def test_smooth_is_an_upper_or_lower_approximation() -> None:
    rng = np.random.default_rng(1)
    trace = rng.normal(size=(50, 3))
    f = Eventually(iv(0, 9), X_POS)
    exact = stlc.compile(Spec("t", f, SCHEMA)).signal(trace)
    soft = stlc.compile(Spec("t", f, SCHEMA), smooth=0.1).signal(trace)
    # A soft max over n <= 10 values lies in [max, max + tau log n].
    assert (soft >= exact - 1e-12).all() and (soft <= exact + 0.1 * math.log(10) + 1e-12).all()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_runs_on_device_without_host_syncs() -> None:
    spec = Spec("t", ast.And(Until(iv(0, 20), X_POS, Y_POS),
                             Always(None, Eventually(iv(0, 5), X_POS))), SCHEMA)
    kernel = stlc.compile(spec, "torch")
    trace = torch.randn(64, 500, 3, device="cuda", requires_grad=True)
    torch.cuda.synchronize()
    torch.cuda.set_sync_debug_mode("error")
    try:
        rob = kernel(trace)
        rob.sum().backward()
    finally:
        torch.cuda.set_sync_debug_mode("default")
    assert rob.device.type == "cuda" and trace.grad is not None
    cpu = stlc.compile(spec)(trace.detach().cpu().double().numpy())
    np.testing.assert_allclose(rob.detach().cpu().numpy(), cpu, rtol=1e-5, atol=1e-5)


SHIPPED = sorted(shipped_specs_dir().glob("*.stl"))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_spec_compiles_and_matches_reference(path: object, backend: str) -> None:
    program = stlc.load(path)  # type: ignore[arg-type]
    rng = np.random.default_rng(0)
    for spec in program.specs.values():
        trace = rng.normal(size=(3, 12, len(spec.schema.names)))
        k = stlc.compile(spec, backend)  # type: ignore[arg-type]
        got = as_numpy(k(as_input(k, trace)))
        for b in range(3):
            mapping = {n: trace[b, :, i].tolist() for i, n in enumerate(spec.schema.names)}
            assert got[b] == pytest.approx(evaluate(spec.formula, mapping, 12)[0])


def test_smooth_gradients_stay_finite_next_to_infinities() -> None:
    # Empty windows (+-inf) and `true` inside soft min/max must not turn gradients into NaN.
    f = ast.And(Eventually(iv(2, 4), X_POS),
                ast.Or(Next(Y_POS), Historically(iv(1, 2), ast.BoolConst(False))))
    kernel = stlc.compile(Spec("t", f, SCHEMA), "torch", smooth=0.5)
    trace = torch.randn(4, 8, 3, dtype=torch.float64, requires_grad=True)
    out = kernel.signal(trace)
    assert torch.isinf(out).any() and torch.isfinite(out).any()  # windows run off the end
    torch.nan_to_num(out, posinf=0.0, neginf=0.0).sum().backward()
    assert trace.grad is not None and torch.isfinite(trace.grad).all()
    assert trace.grad.abs().sum() > 0


# --------------------------------------------------------------------------------------------
# The registry (stlc.backends): the one list of backends
# --------------------------------------------------------------------------------------------


def test_the_registry_is_the_one_list_of_backends() -> None:
    names = tuple(b.name for b in backends.TABLE)
    assert len(set(names)) == len(names)
    assert backends.NAMES == names == stlc.kernel.BACKENDS
    assert typing.get_args(backends.BackendName) == names  # the type checker's copy
    standalone = tuple(b.name for b in backends.TABLE if b.standalone)
    assert backends.STANDALONE == standalone == codegen.BACKENDS
    assert typing.get_args(backends.StandaloneName) == standalone


@pytest.mark.parametrize("backend", BACKENDS)
def test_every_entry_names_code_that_exists(backend: str) -> None:
    info = backends.get(backend)
    for path in (info.ops, info.fast):
        if path is not None:
            module, _, attribute = path.partition(":")
            assert callable(getattr(importlib.import_module(module), attribute)), path
    if info.standalone:  # `stlc compile` copies this section of the op table's file
        source = importlib.import_module(info.ops.partition(":")[0]).__file__
        assert source is not None
        text = Path(source).read_text(encoding="utf-8")
        assert "# codegen: begin ops\n" in text and "# codegen: end ops" in text


@pytest.mark.parametrize("info", [b for b in backends.TABLE if b.extra],
                         ids=lambda b: b.name)
def test_a_missing_dependency_prints_its_pip_line(info: backends.BackendInfo,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    module = info.ops.partition(":")[0]
    package, _, leaf = module.rpartition(".")
    parent = importlib.import_module(package)
    if hasattr(parent, leaf):
        monkeypatch.setattr(parent, leaf, getattr(parent, leaf))  # restored afterwards
    assert info.extra is not None
    monkeypatch.setitem(sys.modules, info.extra, None)  # `import torch` (...) now fails
    monkeypatch.delitem(sys.modules, module, raising=False)  # so the op table is imported anew
    with pytest.raises(ModuleNotFoundError) as caught:
        stlc.compile(Spec("t", X_POS, SCHEMA), info.name)  # type: ignore[arg-type]
    assert str(caught.value) == \
        f"the {info.name} backend needs {info.extra}: pip install 'stlc[{info.extra}]'"
