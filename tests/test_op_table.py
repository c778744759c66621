"""The op table of the IR (`stlc.ir.ROWS`) and its columns, as a registry test.

Every IR kind has one row (what it means) and an entry in every column (how each target
computes it): the array code the renderer writes and numpy, torch and numba run
(`stlc.backends.window.CODE_FOR_OP`, over the op tables' methods it names), the scalar
templates of the compiled loops (`stlc.backends.scalar.SCALAR`), the gradient rules of the
hand-written backward (`stlc.backends.torch_reverse.BACKWARD`), and the monitor's nodes and
inline float source (`stlc.stream.STREAM`, `stlc.monitor_scalar.STREAM_SCALAR`). A kind added
to `ROWS` without its rules fails here, not in a user's kernel; so does a column entry for a
kind that no longer exists. And where a column restates a rule on floats, it is checked
against the row's (NaN, infinities and signed zeros included).
"""

from __future__ import annotations

import importlib
import math
import re
import string
import struct
from itertools import product
from typing import Any, get_args

import numpy as np
import pytest

from stlc import backends, ir, monitor_scalar, stream
from stlc.backends import scalar, window

# The plan's own instructions (`stlc.plan.Instr`): a window's value at t = 0.
PLAN_KINDS = {"first", "last", "headmin", "headmax"}
SPECIAL = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -2.5, 3.0, 1e-300)


def _bits(x: float) -> bytes:
    return struct.pack("<d", x) if not math.isnan(x) else b"nan"


def _holes(template: str) -> list[str]:
    return [field for _, field, _, _ in string.Formatter().parse(template) if field is not None]


def _column_keys() -> dict[str, set[str]]:
    columns: dict[str, set[str]] = {
        "window.CODE_FOR_OP": set(window.CODE_FOR_OP) - PLAN_KINDS,
        "scalar.SCALAR": set(scalar.SCALAR),
        "stream.STREAM": set(stream.STREAM),
        "monitor_scalar.STREAM_SCALAR": set(monitor_scalar.STREAM_SCALAR),
    }
    if backends.get("torch").installed():
        from stlc.backends import torch_reverse

        columns["torch_reverse.BACKWARD"] = set(torch_reverse.BACKWARD)
    return columns


def test_the_kind_literal_is_the_table() -> None:
    # the type checker cannot read `ROWS`: `Kind` is a second copy, held equal here
    assert list(get_args(ir.Kind)) == list(ir.ROWS)


def test_rows_are_consistent() -> None:
    for kind, row in ir.ROWS.items():
        assert row.kind == kind
        assert (row.family == "leaf") == (row.arity == 0), kind
        assert (row.value is not None) == (row.family == "pointwise"), kind
        assert not row.folds or row.family == "pointwise", kind
        assert row.monotone is None or len(row.monotone) == row.arity, kind
        assert not row.horizon or row.params[:1] in (("w",), ("k",)), kind
        if row.lattice is not None:
            assert row.identity == (math.inf if row.lattice == "min" else -math.inf)
    assert ir.POINTWISE | ir.TEMPORAL | {"signal", "const"} == set(ir.ROWS)
    assert not ir.POINTWISE & ir.TEMPORAL


@pytest.mark.parametrize("column", sorted(_column_keys()))
def test_every_kind_has_an_entry_in_every_column(column: str) -> None:
    keys = _column_keys()[column]
    missing = sorted(set(ir.ROWS) - keys)
    stale = sorted(keys - set(ir.ROWS))
    assert not missing, f"{column} has no rule for {missing}"
    assert not stale, f"{column} has rules for kinds the IR does not have: {stale}"


def test_the_array_column_covers_the_plan_kinds_and_its_holes() -> None:
    assert set(window.CODE_FOR_OP) == set(ir.ROWS) | PLAN_KINDS
    for kind, code in window.CODE_FOR_OP.items():
        for hole in _holes(code):
            assert re.fullmatch(r"args|params|[ap]\[\d\]", hole), (kind, hole)


@pytest.mark.parametrize("name", [b.name for b in backends.TABLE])
def test_the_array_column_names_only_what_each_op_table_has(name: str) -> None:
    info = backends.get(name)
    if not info.installed():
        pytest.skip(info.missing)
    module, _, attribute = info.ops.partition(":")
    table = getattr(importlib.import_module(module), attribute)
    for kind, code in window.CODE_FOR_OP.items():
        for method in re.findall(r"\bOPS\.(\w+)\(", code):
            assert callable(getattr(table, method, None)), f"{name}: {kind} needs OPS.{method}"
        for primitive in re.findall(r"(?<![.\w])(\w+)\(OPS", code):
            assert primitive in window.PRIMITIVES, (kind, primitive)
        if kind in ir.POINTWISE:  # the monitor's `_Pointwise` calls the method of its kind
            assert callable(getattr(table, kind, None)), (name, kind)


def test_the_scalar_column() -> None:
    for kind, template in scalar.SCALAR.items():
        row = ir.ROWS[kind]
        assert (template is not None) == (row.family == "pointwise"), kind
        if template is not None:
            assert len(_holes(template)) == row.arity, kind
            assert scalar.template(kind) == template
    assert {k: t for k, t in scalar.SCALAR.items() if t} == {**scalar.BINARY, **scalar.UNARY}


def test_the_backward_column() -> None:
    if not backends.get("torch").installed():
        pytest.skip(backends.get("torch").missing)
    from stlc.backends.torch_reverse import BACKWARD

    for kind, rule in BACKWARD.items():
        row = ir.ROWS[kind]
        assert (rule is not None) == (row.family == "pointwise"), kind
        if rule is None:
            continue
        for scalar_form in (False, True):
            _, shares = rule("gd", [f"x{i}" for i in range(row.arity)], scalar_form)
            assert shares and all(0 <= pos < row.arity for pos, _ in shares), kind


def _values(arity: int) -> list[tuple[float, ...]]:
    return list(product(SPECIAL, repeat=arity))


@pytest.mark.parametrize("kind", sorted(ir.POINTWISE))
def test_the_fold_rule_is_numpys_on_float64(kind: str) -> None:
    row = ir.ROWS[kind]
    assert row.value is not None
    ops = backends.make_ops("numpy")
    for values in _values(row.arity):
        arrays = [np.array([v], dtype=np.float64) for v in values]
        with np.errstate(invalid="ignore"):  # inf - inf, 0 * inf: NaN, as the rule says
            expected = float(getattr(ops, kind)(*arrays)[0])
        assert _bits(row.value(*values)) == _bits(expected), (kind, values)
        if row.folds:
            assert _bits(ir.fold(kind, *values)) == _bits(expected), (kind, values)  # type: ignore[arg-type]
    if not row.folds:
        with pytest.raises(ValueError, match="cannot fold"):
            ir.fold(kind, *(1.0,) * row.arity)  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", sorted(ir.POINTWISE))
def test_the_monitors_inline_source_is_the_rule(kind: str) -> None:
    row = ir.ROWS[kind]
    template = monitor_scalar.STREAM_SCALAR[kind]
    assert row.value is not None and template is not None
    names = [f"a{i}" for i in range(row.arity)]
    code = compile(template.format(*names), kind, "eval")
    for values in _values(row.arity):
        got: Any = eval(code, {**monitor_scalar._HELPERS, **dict(zip(names, values, strict=True))})
        expected = row.value(*values)
        if kind in ("min", "max"):
            # the monitor keeps its first operand at a tie of 0.0 and -0.0 (`_min`), numpy
            # its second: equal values, and the same bits as the monitor's own functions
            assert got == expected or (math.isnan(got) and math.isnan(expected)), (kind, values)
            function = monitor_scalar._min if kind == "min" else monitor_scalar._max
            assert _bits(got) == _bits(function(*values)), (kind, values)
        else:
            assert _bits(got) == _bits(expected), (kind, values)


def test_pointwise_kinds_stream_through_numpys_method() -> None:
    for kind in ir.POINTWISE:
        assert stream.STREAM[kind] is stream._Builder._pointwise
    for kind in ir.TEMPORAL | {"signal", "const"}:
        assert stream.STREAM[kind] is not stream._Builder._pointwise


def test_a_node_has_the_arguments_its_row_declares() -> None:
    x = ir.signal(0, "x")
    assert ir.Op.make("winmin", (x,), (3,)).args == (x,)
    with pytest.raises(ValueError, match="winmin takes 1 arguments"):
        ir.Op.make("winmin", (x, x), (3,))
    with pytest.raises(ValueError, match="the parameters"):
        ir.Op.make("shift", (x,), (1,))


@pytest.mark.parametrize("kind", sorted(ir.POINTWISE))
def test_the_scalar_templates_are_the_rule(kind: str) -> None:
    # the compiled loops' helpers, run as Python (`py_func`: numba compiles nothing here)
    if scalar.numba_module() is None:
        pytest.skip(backends.get("numba").missing)
    row = ir.ROWS[kind]
    template = scalar.SCALAR[kind]
    assert row.value is not None and template is not None
    names = [f"a{i}" for i in range(row.arity)]
    code = compile(template.format(*names), kind, "eval")
    helpers = {name: f.py_func for name, f in scalar.helpers().items()}
    for values in _values(row.arity):
        env = {**helpers, "PINF": math.inf, "NINF": -math.inf, "abs": abs}
        try:
            got: Any = eval(code, {**env, **dict(zip(names, values, strict=True))})
        except ZeroDivisionError:  # Python's `/`; numba's error_model="numpy" gives IEEE's
            assert kind == "div" and values[1] == 0
            continue
        expected = row.value(*values)
        if kind in ("min", "max") and got == expected == 0:
            continue  # `_mn` keeps its first operand at a tie of 0.0 and -0.0, numpy its second
        assert _bits(got) == _bits(expected), (kind, values)
