"""The numba loops' template engine (`stlc.backends.numba_template`): holes, blocks, copies.

The loops it renders are held byte for byte by `tests/test_generated_golden.py`; these pin the
engine's own rules, which every generator relies on.
"""

from __future__ import annotations

import pytest

from stlc.backends.numba_template import lanes, render, source, suffixed

LOOP = """\
for t in range({n}):
    {body}
    out[t] = {v}
"""


def test_a_block_hole_indents_each_statement_and_each_of_its_lines() -> None:
    body = ["a = x[t]", "if a != a:\n    bad = True"]
    assert render(LOOP, n="T", body=body, v="a") == [
        "for t in range(T):", "    a = x[t]", "    if a != a:", "        bad = True",
        "    out[t] = a"]


def test_an_empty_block_leaves_no_line_and_numbers_fill_inline_holes() -> None:
    assert render(LOOP, n=3, body=[], v="0.0") == ["for t in range(3):", "    out[t] = 0.0"]


def test_rendered_lines_fill_an_enclosing_block() -> None:
    inner = render(LOOP, n="n", body=["a = 1"], v="a")
    assert source(render("def f(out, n):\n    {body}\n", body=inner)) == (
        "def f(out, n):\n    for t in range(n):\n        a = 1\n        out[t] = a\n")


def test_every_hole_is_filled_and_every_fill_has_a_hole() -> None:
    with pytest.raises(KeyError):
        render(LOOP, n=3, body=[])
    with pytest.raises(TypeError, match="without a hole"):
        render(LOOP, n=3, body=[], v="a", w="b")
    with pytest.raises(TypeError, match="inside a line"):
        render(LOOP, n=["3"], body=[], v="a")


def test_lanes_copy_each_statement_for_every_lane_with_its_suffix_and_row() -> None:
    assert lanes(["v1@ = tr[ROW, t, 0]", "bad@ = v1@ != v1@"], 2) == [
        "v1_0 = tr[b, t, 0]", "v1_1 = tr[b + 1, t, 0]", "bad_0 = v1_0 != v1_0",
        "bad_1 = v1_1 != v1_1"]


def test_suffixed_renames_values_and_the_step_but_nothing_else() -> None:
    statement = "v12 = _mn(w3, flat[r + U(0)]) + c1"
    assert suffixed(statement, "_4", step="r_4") == "v12_4 = _mn(w3_4, flat[r_4 + U(0)]) + c1"
    assert suffixed(statement, "_f", names="v", step="rr") == (
        "v12_f = _mn(w3, flat[rr + U(0)]) + c1")
