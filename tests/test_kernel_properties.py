"""Property tests: random formulas and traces -> every backend == the naive reference.

The reference (`tests/reference.py`) is docs/semantics.md as loops over the AST; the kernels
go through the IR and the O(T) window algorithms, so agreement checks the lowering and the
algorithms together. Also: batch shapes and dtypes, NaN propagation, dualities, the smooth
semantics' limit, and torch gradients (gradcheck in float64).

Every backend of the registry runs each property (`registered.BACKENDS`), with fewer examples
where a kernel compiles native code (`registered.examples`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from formula_strategies import SCHEMA, as_mapping, formulas, traces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reference import evaluate
from registered import BACKENDS, as_input, as_numpy, examples
from temporal_nodes import (
    FUTURE_TWIN,
    Always,
    Eventually,
    Historically,
    Next,
    Once,
    Release,
    Since,
    Until,
)

import stlc
from stlc import ast, operators
from stlc.program import Spec

FAST = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def spec(formula: ast.Node) -> Spec:
    return Spec("prop", formula, SCHEMA)


def close(got: np.ndarray, want: np.ndarray, tol: float = 1e-9) -> None:
    np.testing.assert_allclose(got, want, rtol=tol, atol=tol)


@pytest.mark.parametrize("backend", BACKENDS)
def test_backends_and_reference_agree(backend: str) -> None:
    @settings(FAST, max_examples=examples(backend, 150))
    @given(formulas(), traces())
    def check(formula: ast.Node, trace: np.ndarray) -> None:
        want = np.array(evaluate(formula, as_mapping(trace), trace.shape[0]))
        kernel = stlc.compile(spec(formula), backend)  # type: ignore[arg-type]
        arg = as_input(kernel, trace)
        close(as_numpy(kernel.signal(arg)), want)
        close(as_numpy(kernel(arg)), want[0])

    check()


@pytest.mark.parametrize("backend", BACKENDS)
def test_batches_and_dtypes(backend: str) -> None:
    @settings(FAST, max_examples=examples(backend, 150))
    @given(formulas(), st.sampled_from([1, 4, 9]), st.data())
    def check(formula: ast.Node, steps: int, data: st.DataObject) -> None:
        batch = np.stack([data.draw(traces(steps)) for _ in range(6)]).reshape(2, 3, steps, 3)
        k_np = stlc.compile(spec(formula))
        kernel = stlc.compile(spec(formula), backend)  # type: ignore[arg-type]
        one = np.stack([k_np.signal(tr) for tr in batch.reshape(6, steps, 3)]).reshape(
            2, 3, steps)
        got = as_numpy(kernel.signal(as_input(kernel, batch)))
        assert got.shape == (2, 3, steps) and got.dtype == np.float64
        close(got, one)
        value = as_numpy(kernel(as_input(kernel, batch)))
        assert value.shape == (2, 3)
        close(value, one[..., 0])
        f32 = kernel.signal(as_input(kernel, batch.astype(np.float32)))
        assert as_numpy(f32).dtype == np.float32 and tuple(f32.shape) == (2, 3, steps)
        close(as_numpy(f32), one, tol=1e-4)
        # A mapping of signals gives the same as the array in schema order.
        mapping = {n: as_input(kernel, batch[..., i]) for i, n in enumerate(SCHEMA.names)}
        close(as_numpy(kernel.signal(mapping)), one)

    check()


@pytest.mark.parametrize("backend", BACKENDS)
def test_nan_propagates(backend: str) -> None:
    """Every value whose definition reads a NaN is NaN; no other value changes."""

    @settings(FAST, max_examples=examples(backend, 60))
    @given(formulas(), traces(), st.data())
    def check(formula: ast.Node, trace: np.ndarray, data: st.DataObject) -> None:
        steps = trace.shape[0]
        at = data.draw(st.integers(0, steps - 1))
        column = data.draw(st.integers(0, 2))
        trace = trace.copy()
        trace[at, column] = math.nan
        want = np.array(evaluate(formula, as_mapping(trace), steps))
        kernel = stlc.compile(spec(formula), backend)  # type: ignore[arg-type]
        arg = as_input(kernel, trace)
        got = as_numpy(kernel.signal(arg))
        assert np.isnan(got[np.isnan(want)]).all()
        keep = ~np.isnan(got)
        close(got[keep], want[keep])
        # The t = 0 plan is rewritten (reductions pushed to the columns): same contract.
        first = float(as_numpy(kernel(arg)))
        assert math.isnan(first) or not math.isnan(want[0])
        if not math.isnan(first):
            close(np.array(first), want[0])

    check()


def both(a: ast.Node, b: ast.Node, trace: np.ndarray, tol: float = 1e-12) -> None:
    close(stlc.compile(spec(a)).signal(trace), stlc.compile(spec(b)).signal(trace), tol)


@FAST
@given(formulas(max_leaves=3), formulas(max_leaves=3),
       st.sampled_from([ast.Interval(0, math.inf), ast.Interval(0, 4), ast.Interval(2, 7),
                        ast.Interval(30, 31)]),
       traces())
def test_dualities(f: ast.Node, g: ast.Node, i: ast.Interval, trace: np.ndarray) -> None:
    n = ast.Not
    both(n(Always(i, f)), Eventually(i, n(f)), trace)
    both(n(Historically(i, f)), Once(i, n(f)), trace)
    both(n(Until(i, f, g)), Release(i, n(f), n(g)), trace)
    both(ast.Implies(f, g), ast.Or(n(f), g), trace)
    both(Eventually(ast.Interval(1, 1), f), Next(f), trace)
    # `not next f` and `next not f` differ only at the last step (+inf against -inf).
    weak = stlc.compile(spec(n(Next(f)))).signal(trace)
    strong = stlc.compile(spec(Next(n(f)))).signal(trace)
    close(weak[:-1], strong[:-1])
    assert weak[-1] == math.inf and strong[-1] == -math.inf
    # Since is until on the reversed trace, read backwards (when f and g can be mirrored).
    try:
        mirror_f, mirror_g = _mirror(f), _mirror(g)
    except _NoMirror:
        return
    since = stlc.compile(spec(Since(i, f, g))).signal(trace)
    mirrored = stlc.compile(spec(Until(i, mirror_f, mirror_g))).signal(trace[::-1].copy())
    close(since, mirrored[::-1])


def _mirror(node: ast.Node) -> ast.Node:
    """Swap future and past operators; `next` and `release` have no past twin here."""
    swap = FUTURE_TWIN | {future: past for past, future in FUTURE_TWIN.items()}
    match node:
        case ast.Temporal(op=op) if op in swap:
            return ast.Temporal(swap[op], node.interval, _mirror(node.operand))
        case ast.BinaryTemporal(op=op) if op in swap:
            return ast.BinaryTemporal(swap[op], node.interval, _mirror(node.left),
                                      _mirror(node.right))
        case ast.Not(operand=o):
            return ast.Not(_mirror(o))
        case ast.And() | ast.Or() | ast.Implies() | ast.Iff():
            return type(node)(_mirror(node.left), _mirror(node.right))
        case ast.Temporal(op=operators.NEXT) | ast.BinaryTemporal(op=operators.RELEASE):
            raise _NoMirror
    return node


class _NoMirror(Exception):
    pass


@pytest.mark.parametrize("backend", BACKENDS)
def test_smooth_tends_to_exact(backend: str) -> None:
    @FAST  # smooth kernels run no fast paths: nothing is compiled, every backend is cheap
    @given(formulas(), traces(ties=False))
    def check(formula: ast.Node, trace: np.ndarray) -> None:
        exact = stlc.compile(spec(formula)).signal(trace)
        kernel = stlc.compile(spec(formula), backend, smooth=1e-4)  # type: ignore[arg-type]
        soft = as_numpy(kernel.signal(as_input(kernel, trace)))
        finite = np.isfinite(exact)
        assert (soft[~finite] == exact[~finite]).all()
        np.testing.assert_allclose(soft[finite], exact[finite], atol=0.02)

    check()


@settings(FAST, max_examples=40)
@given(formulas(bools=False, max_leaves=4, smooth_only=True),
       traces(ties=False), st.booleans())
def test_gradcheck(formula: ast.Node, trace: np.ndarray, smooth: bool) -> None:
    kernel = stlc.compile(spec(formula), "torch", smooth=0.5 if smooth else None)
    x = torch.from_numpy(trace).clone().requires_grad_(True)

    def finite_signal(t: torch.Tensor) -> torch.Tensor:
        return torch.nan_to_num(kernel.signal(t), posinf=0.0, neginf=0.0)

    # Random continuous data has no ties, so the exact kernel is differentiable here.
    assert torch.autograd.gradcheck(finite_signal, (x,), eps=1e-6, atol=1e-5)
