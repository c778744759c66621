"""Regression tests for the dense-time bugs of the peers (issue 23): each situation of the
report rebuilt on a timestamped trace, with the right value worked out here from the
definitions of docs/semantics.md ("Dense time"), checked on the reference
(`tests/dense_reference.py`) and on `stlc.dense.signal`.

- rtamt #210: dense-time offline `until` is negative where it must be positive, when a step
  signal jumps exactly at the witness.
- mtl #217: timed `until` wrong (False at a time where it holds).
- mtl #215: timed `until` fails outright (no value at all, the start included).
- mtl #107 / #125: signals whose first sample is not at t = 0 (the value at the first sample
  and a window from there).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from dense_reference import evaluate, seconds_bounds
from temporal_nodes import Always, Until

from stlc import ast, dense
from stlc.program import Spec
from stlc.schema import Schema

INF = math.inf


def secs(lo: float, hi: float) -> ast.Interval:
    return ast.Interval(lo, hi, seconds=True)


def both(formula: ast.Node, signals: dict[str, str], time: list[float],
         columns: dict[str, list[float]], interpolation: str) -> tuple[list[float], Any]:
    """rho at every sample by the reference, and the spec with its mapping trace for the API."""
    ref = evaluate(formula, columns, signals, time, seconds_bounds,
                   interpolation).tolist()  # type: ignore[arg-type]
    spec = Spec("regression", formula, Schema.from_signals("regression", signals))
    return ref, (spec, {k: np.array(v) for k, v in columns.items()}, np.array(time))


def api(spec_trace_time: Any, interpolation: str) -> list[float]:
    spec, trace, time = spec_trace_time
    return [float(v) for v in dense.signal(spec, trace, time, interpolation)]


# rtamt #210: `(h < 0.5) until[0,1] (h >= 0.5)` on samples (0, 0), (0.5, 1).
RTAMT_210 = Until(secs(0, 1), ast.Compare("<", ast.Name("h"), ast.Num(0.5)),
                  ast.Compare(">=", ast.Name("h"), ast.Num(0.5)))


def test_rtamt_210_until_at_a_jump_constant() -> None:
    # Constant: h = 0 on [0, 0.5), h(0.5) = 1. At t = 0 the witness t' = 0.5 has
    # h - 0.5 = 0.5, and the inner range [0, 0.5) (strict at t') has 0.5 - h = 0.5: min 0.5.
    # Witnesses in [0, 0.5) have h - 0.5 = -0.5. So +0.5 (rtamt answers -0.5). At t = 0.5
    # the witness t' = t needs nothing of the left operand: 0.5.
    want = [0.5, 0.5]
    ref, case = both(RTAMT_210, {"h": "float"}, [0.0, 0.5], {"h": [0.0, 1.0]}, "constant")
    assert ref == want
    assert api(case, "constant") == want


def test_rtamt_210_until_at_a_jump_linear() -> None:
    # Linear: h = 2t on [0, 0.5]. For t' in (0, 0.5]: right margin 2t' - 0.5; left margin
    # 0.5 - 2s falls, so its inf over [0, t') is its limit at t', 0.5 - 2t'. The min of the
    # two is largest where they cross, t' = 0.25: 0. The witness t' = 0 gives -0.5. So 0: the
    # ramp passes 0.5 at t = 0.25, where both predicates are only just (un)satisfied.
    want = [0.0, 0.5]
    ref, case = both(RTAMT_210, {"h": "float"}, [0.0, 0.5], {"h": [0.0, 1.0]}, "linear")
    assert ref == want
    assert api(case, "linear") == pytest.approx(want, abs=1e-12)


# mtl #217: `(start U[0,20] success)` on start: (0, T), (1, F), (5, T), (6, T) and
# success: (0, F), (20, T); on one time axis [0, 1, 5, 6, 20] (start held true at 20).
MTL_217 = Until(secs(0, 20), ast.Name("start"), ast.Name("success"))
MTL_217_TRACE = {"start": [1.0, 0.0, 1.0, 1.0, 1.0], "success": [0.0, 0.0, 0.0, 0.0, 1.0]}
BOOLS_217 = {"start": "bool", "success": "bool"}


@pytest.mark.parametrize("interpolation", ["constant", "linear"])
def test_mtl_217_timed_until(interpolation: str) -> None:
    # success first holds at t' = 20. At t = 5 and 6: 20 is in [t, t + 20] and start holds on
    # [t, 20): true (mtl says False at 6). At t = 0 and 1: start is false on [1, 5), inside
    # [t, 20), and no earlier witness has success: false. At 20: the witness t' = t.
    # Bools are sample-and-hold under both interpolations.
    want = [-INF, -INF, INF, INF, INF]
    ref, case = both(MTL_217, BOOLS_217, [0.0, 1.0, 5.0, 6.0, 20.0], MTL_217_TRACE,
                     interpolation)
    assert ref == want
    assert api(case, interpolation) == want


# mtl #215: `(a U[0,3] b)` on a: (0,T) (1,T) (3,T) (4,T) (5,F) (6,T), b: (0,F) (3,T), where mtl
# raised instead of answering.
MTL_215_TIME = [0.0, 1.0, 3.0, 4.0, 5.0, 6.0]
MTL_215_TRACE = {"a": [1.0, 1.0, 1.0, 1.0, 0.0, 1.0], "b": [0.0, 0.0, 1.0, 1.0, 1.0, 1.0]}
BOOLS_215 = {"a": "bool", "b": "bool"}


@pytest.mark.parametrize("shift", [0.0, 100.0, -7.25])
@pytest.mark.parametrize("interpolation", ["constant", "linear"])
def test_mtl_215_timed_until_answers_at_every_sample(interpolation: str, shift: float) -> None:
    # U[0,3]: at 0 and 1 the witness t' = 3 (b turns true) is within 3 s and a holds on
    # [t, 3); from 3 on, b holds at t' = t. True everywhere, the first sample included.
    # U[0,2]: at 0 the window [0, 2] ends before b turns true: false; at 1, [1, 3] reaches it.
    # The same whatever the trace's start (mtl #107: signals not starting at t = 0).
    time = [t + shift for t in MTL_215_TIME]
    for bound, want in ((3.0, [INF] * 6), (2.0, [-INF] + [INF] * 5)):
        formula = Until(secs(0, bound), ast.Name("a"), ast.Name("b"))
        ref, case = both(formula, BOOLS_215, time, MTL_215_TRACE, interpolation)
        assert ref == want
        assert api(case, interpolation) == want


# mtl #107 / #125: a: (1, 100), (2, 90), (3, 800); `G a` gave 800 (the last value) because the
# trace did not start at 0; the right answer at the first sample is 90.
@pytest.mark.parametrize("interpolation", ["constant", "linear"])
def test_mtl_107_signal_not_starting_at_zero(interpolation: str) -> None:
    # D = [1, 3]. always (a > 0) at t = 1 is the inf of a over [1, 3]: 90 under both
    # interpolations (a linear signal's inf over a window is at a sample or a window end);
    # at 2 it is min(90, 800); at 3 it is a(3) = 800. The predicate at the first sample is
    # a(1) = 100, and always[0.5s, 0.5s] reads a(1.5): 100 held, or 95 interpolated.
    time, cols = [1.0, 2.0, 3.0], {"a": [100.0, 90.0, 800.0]}
    a_pos = ast.Compare(">", ast.Name("a"), ast.Num(0.0))
    half = 100.0 if interpolation == "constant" else 95.0
    for formula, want in ((Always(None, a_pos), [90.0, 90.0, 800.0]),
                          (a_pos, [100.0, 90.0, 800.0]),
                          (Always(secs(0.5, 0.5), a_pos), [half, 90.0 if interpolation
                                                           == "constant" else 445.0, INF])):
        ref, case = both(formula, {"a": "float"}, time, cols, interpolation)
        assert ref == want
        assert api(case, interpolation) == want
