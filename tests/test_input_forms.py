"""Every input form a kernel takes gives the same values, on the same path, on every backend.

Forms (`forms`): an array `(..., T, S)` C-ordered, Fortran-ordered, strided along the steps
or the columns, with negative strides, with batch axes that cannot be merged without a
copy; a mapping name -> `(..., T)` of views or of copies, with names the spec does not read;
each with no batch axis, one, or two; float64 and float32; numpy arrays and torch tensors
(non-contiguous ones too). Every form's values are bit for bit those of the C-ordered array,
which equal the naive reference (`tests/reference.py`). The numba backend's compiled loops
and torch's reverse pass take every float form (`test_compiled_paths_take_every_form`): the
by-name input once ran numpy's plan, 5-9x slower (issue 17). Bad forms are ValueErrors that
name the problem.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import torch
from formula_strategies import SCHEMA, as_mapping, formulas, traces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reference import evaluate
from registered import BACKENDS, as_numpy, examples

import stlc
from stlc import ast
from stlc.program import Spec

FAST = settings(max_examples=40, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
LEADS = [(), (5,), (2, 3)]
DTYPES = [np.float64, np.float32]


def forms(batch: np.ndarray, torch_tensors: bool = False) -> Iterator[tuple[str, Any]]:
    """`batch (..., T, S)` in every form, each holding the same values."""
    names = SCHEMA.names
    wide = np.zeros((*batch.shape[:-1], 2 * batch.shape[-1]), dtype=batch.dtype)
    wide[..., 1::2] = batch
    arrays = {
        "array": batch,
        "fortran": np.asfortranarray(batch),
        "strided steps": np.repeat(batch, 2, axis=-2)[..., ::2, :],
        "strided columns": wide[..., 1::2],
    }
    if batch.ndim >= 4:  # batch axes a reshape cannot merge without a copy
        arrays["swapped batch axes"] = np.ascontiguousarray(batch.swapaxes(0, 1)).swapaxes(0, 1)
    if not torch_tensors:  # torch has no negative strides
        arrays["reversed steps"] = np.ascontiguousarray(batch[..., ::-1, :])[..., ::-1, :]
    convert = torch.as_tensor if torch_tensors else (lambda a: a)
    for name, array in arrays.items():
        assert np.array_equal(array, batch, equal_nan=True)
        yield name, convert(array)
    yield "mapping of views", {n: convert(batch[..., i]) for i, n in enumerate(names)}
    yield "mapping of copies", {n: convert(batch[..., i].copy()) for i, n in enumerate(names)}
    yield "mapping with unread names", {**{n: convert(batch[..., i]) for i, n in
                                           enumerate(names)}, "unread": "anything"}


def spec(formula: ast.Node) -> Spec:
    return Spec("forms", formula, SCHEMA)


def batch_of(data: st.DataObject, lead: tuple[int, ...], dtype: Any) -> np.ndarray:
    steps = data.draw(st.sampled_from([1, 4, 13]))
    rows = [data.draw(traces(steps)) for _ in range(int(np.prod(lead, dtype=int)))]
    return np.stack(rows).reshape(*lead, steps, 3).astype(dtype)


def check_forms(kernel: stlc.Kernel, batch: np.ndarray) -> None:
    """Every form's signal and value are bit for bit the C-ordered array's, dtype and batch
    shape kept."""
    tensors = kernel.backend == "torch"
    base = torch.as_tensor(batch) if tensors else batch
    want_signal, want_value = as_numpy(kernel.signal(base)), as_numpy(kernel(base))
    assert want_signal.shape == batch.shape[:-1] and want_signal.dtype == batch.dtype
    assert want_value.shape == batch.shape[:-2] and want_value.dtype == batch.dtype
    for name, form in forms(batch, tensors):
        got_signal, got_value = as_numpy(kernel.signal(form)), as_numpy(kernel(form))
        assert got_signal.dtype == batch.dtype and got_value.dtype == batch.dtype, name
        np.testing.assert_array_equal(got_signal, want_signal, err_msg=name)
        np.testing.assert_array_equal(got_value, want_value, err_msg=name)


@pytest.mark.parametrize("dtype", DTYPES, ids=["float64", "float32"])
@pytest.mark.parametrize("lead", LEADS, ids=["one trace", "batch", "batch of batches"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_every_form_equals_the_reference(backend: str, lead: tuple[int, ...],
                                         dtype: Any) -> None:
    # numba compiles each fused formula for every layout and dtype: fewer examples there
    @settings(FAST, max_examples=min(examples(backend, 25 if lead == (5,) else 10),
                                     4 if backend == "numba" else 25))
    @given(formulas(), st.data())
    def check(formula: ast.Node, data: st.DataObject) -> None:
        batch = batch_of(data, lead, dtype)
        kernel = stlc.compile(spec(formula), backend)  # type: ignore[arg-type]
        check_forms(kernel, batch)
        got = as_numpy(kernel.signal(torch.as_tensor(batch) if backend == "torch" else batch))
        tol = 1e-9 if dtype == np.float64 else 1e-4
        for index in np.ndindex(*lead):
            trace = batch[index].astype(np.float64)
            want = np.array(evaluate(formula, as_mapping(trace), trace.shape[0]))
            np.testing.assert_allclose(got[index], want, rtol=tol, atol=tol)

    check()


# The shapes the compiled paths take: a box constraint at t = 0 (the planner's call) and
# windows over pointwise work (a long trace's whole signal).
COMPILED = {
    "box": "always (abs(x) < 0.5 and y > -1)",
    "windows": "always[0,6] (x < 0.5) and eventually[0,3] (y > 0.25)",
}


def compiled_spec(text: str) -> Spec:
    source = "signal x: float\nsignal y: float\nsignal b: bool\nspec s = " + text + "\n"
    return stlc.check(stlc.parse(source, "<forms>")).spec("s")


def tripwire(*_: Any) -> Any:
    raise AssertionError("the generic kernel ran")


@pytest.mark.parametrize("text", list(COMPILED.values()), ids=list(COMPILED))
def test_compiled_paths_take_every_form(text: str) -> None:
    """numba: both compiled loops (value and whole signal) run for every float form, the
    generic kernel never; values bit for bit numpy's."""
    pytest.importorskip("numba")
    from stlc.backends.numba_backend import FusedValue
    from stlc.backends.numba_signal import FusedSignal

    kernel, numpy_kernel = stlc.compile(compiled_spec(text), "numba"), stlc.compile(
        compiled_spec(text))
    assert isinstance(kernel._value, FusedValue) and isinstance(kernel._signal, FusedSignal)
    kernel._value._generic = kernel._signal._generic = tripwire
    rng = np.random.default_rng(17)
    for lead in LEADS:
        for dtype in DTYPES:
            batch = rng.integers(-4, 5, size=(*lead, 9, 3)).astype(dtype) / 4
            for name, form in forms(batch):
                np.testing.assert_array_equal(kernel.signal(form), numpy_kernel.signal(batch),
                                              err_msg=name)
                np.testing.assert_array_equal(kernel(form), numpy_kernel(batch), err_msg=name)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32], ids=["float64", "float32"])
def test_torch_reverse_pass_takes_every_form(dtype: torch.dtype) -> None:
    """Under autograd a mapping of tensors takes the one-node reverse pass like an array
    (its columns stacked once); values and gradients equal the array's bit for bit."""
    kernel = stlc.compile(compiled_spec(COMPILED["box"]), "torch")
    rng = np.random.default_rng(3)
    batch = torch.as_tensor(rng.standard_normal((2, 3, 7, 3))).to(dtype)
    x = batch.clone().requires_grad_(True)
    want = kernel(x)
    want.sum().backward()
    assert x.grad is not None and type(want.grad_fn).__name__ == "_PlanFunctionBackward"
    strided = torch.repeat_interleave(batch, 2, dim=-2)[..., ::2, :].requires_grad_(True)
    assert not strided.is_contiguous()
    leaves = {n: batch[..., i].clone().requires_grad_(True) for i, n in enumerate(SCHEMA.names)}
    for form, grads in ((strided, lambda: [strided.grad[..., i] for i in range(3)]),
                        (leaves, lambda: [leaves[n].grad for n in SCHEMA.names])):
        got = kernel(form)
        assert type(got.grad_fn).__name__ == "_PlanFunctionBackward"
        assert torch.equal(got, want)
        got.sum().backward()
        for i, grad in enumerate(grads()):
            if i == 2:  # `b` is not read: no gradient for a mapping's leaf, zeros for a column
                assert grad is None or not grad.any()
                continue
            assert torch.equal(grad, x.grad[..., i])


@pytest.mark.parametrize("backend", BACKENDS)
def test_mixed_dtypes_keep_numpy_promotion(backend: str) -> None:
    """A mapping of float32 and float64 signals: each op in the dtype numpy's promotion gives
    it, as before (the compiled loops leave it to the generic kernel)."""
    rng = np.random.default_rng(5)
    x, y = rng.standard_normal((4, 9)).astype(np.float32), rng.standard_normal((4, 9))
    for text in COMPILED.values():
        kernel = stlc.compile(compiled_spec(text), backend)  # type: ignore[arg-type]
        convert = torch.as_tensor if backend == "torch" else np.asarray
        mapping = {"x": convert(x), "y": convert(y)}
        want = stlc.compile(compiled_spec(text)).signal({"x": x, "y": y})
        assert want.dtype == np.float64
        np.testing.assert_array_equal(as_numpy(kernel.signal(mapping)), want)


BAD = [
    (np.zeros((5, 2)), r"needs shape \(\.\.\., T, 3\) with T >= 1 \(columns `x`, `y`, `b`\)"),
    (np.zeros((5,)), r"needs shape \(\.\.\., T, 3\)"),
    (np.zeros((4, 0, 3)), r"T >= 1"),
    ({"y": np.zeros(3), "b": np.zeros(3)}, "signals missing from the trace: `x`"),
    ({"x": np.zeros((2, 3)), "y": np.zeros((2, 4)), "b": np.zeros((2, 3))},
     r"trace signals differ in shape: `x` \(2, 3\), `y` \(2, 4\)"),
    ({"x": np.zeros(3), "y": np.float64(1.0)}, "differ in shape"),
    ({"x": 1.0, "y": 2.0, "b": 0.0}, r"needs shape \(\.\.\., T\) with T >= 1, not \(\)"),
    (np.zeros((5, 3), dtype=complex), "a trace needs real numbers, not dtype complex128"),
    ({"x": np.zeros(3, dtype=complex), "y": np.zeros(3), "b": np.zeros(3)},
     "signal `x` needs real numbers, not dtype complex128"),
    ({"x": np.zeros(3), "y": np.array(["a", "b", "c"]), "b": np.zeros(3)},
     "signal `y` needs real numbers"),
    (np.zeros((5, 3), dtype="datetime64[s]"), "a trace needs real numbers"),
]


@pytest.mark.parametrize("text", list(COMPILED.values()), ids=list(COMPILED))
@pytest.mark.parametrize(("trace", "message"), BAD)
@pytest.mark.parametrize("backend", BACKENDS)
def test_bad_forms_are_clear_errors(backend: str, trace: Any, message: str, text: str) -> None:
    """The same ValueError from every backend, whichever path the kernel would take."""
    kernel = stlc.compile(compiled_spec(text), backend)  # type: ignore[arg-type]
    for call in (kernel, kernel.signal):
        with pytest.raises(ValueError, match=message):
            call(trace)
