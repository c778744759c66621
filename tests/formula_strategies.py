"""Hypothesis strategies for resolved formulas and traces, shared by the kernel tests.

What goes in: nothing. What comes out: `formulas()` draws resolved ASTs (what the checker
hands the compiler) over `SCHEMA`, using every operator and interval shape: bounded, unbounded,
point intervals, windows that start past the end of short traces, past operators and `next`.
`traces(steps)` draws `(T, 3)` float arrays in schema order, with ties on purpose.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st
from temporal_nodes import Always, Eventually, Historically, Next, Once, Release, Since, Until

from stlc import ast
from stlc.schema import Schema

SCHEMA = Schema.from_signals("props", {"x": "float", "y": "float", "b": "bool"})
STEPS = (1, 2, 3, 5, 8, 13, 21, 34)

intervals = st.one_of(
    st.none(),
    st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(0, 6), st.integers(0, 9)),
    st.builds(lambda lo: ast.Interval(lo, math.inf), st.integers(0, 6)),
    st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(20, 40), st.integers(0, 40)),
)

numbers = st.sampled_from([-1.0, -0.5, 0.0, 0.25, 0.5, 1.0, 2.0])


def expressions(smooth_only: bool = False) -> st.SearchStrategy[ast.Node]:
    leaves = st.one_of(st.builds(ast.Num, numbers), st.sampled_from([ast.Name("x"),
                                                                      ast.Name("y")]))

    def extend(inner: st.SearchStrategy[ast.Node]) -> st.SearchStrategy[ast.Node]:
        ops: list[st.SearchStrategy[ast.Node]] = [
            st.builds(ast.Neg, inner),
            st.builds(ast.BinOp, st.sampled_from(["+", "-", "*"]), inner, inner),
            st.builds(lambda a, c: ast.BinOp("/", a, ast.Num(c)), inner,
                      st.sampled_from([2.0, -4.0, 0.5])),
        ]
        if not smooth_only:  # abs/min/max have kinks; gradcheck avoids them
            ops += [
                st.builds(lambda a: ast.Call("abs", (a,)), inner),
                st.builds(lambda f, a, b: ast.Call(f, (a, b)), st.sampled_from(["min", "max"]),
                          inner, inner),
            ]
        return st.one_of(*ops)

    return st.one_of(leaves, st.recursive(leaves, extend, max_leaves=3))


def formulas(*, bools: bool = True, max_leaves: int = 6,
             smooth_only: bool = False) -> st.SearchStrategy[ast.Node]:
    expr = expressions(smooth_only)
    compare = st.builds(ast.Compare, st.sampled_from(["<", "<=", ">", ">="]), expr, expr)
    atoms: list[st.SearchStrategy[ast.Node]] = [compare, compare, compare]
    if bools:
        atoms += [st.builds(ast.BoolConst, st.booleans()), st.just(ast.Name("b"))]

    def extend(f: st.SearchStrategy[ast.Node]) -> st.SearchStrategy[ast.Node]:
        temporal = [
            st.builds(Always, intervals, f), st.builds(Eventually, intervals, f),
            st.builds(Historically, intervals, f), st.builds(Once, intervals, f),
            st.builds(Next, f),
            st.builds(Until, intervals, f, f), st.builds(Release, intervals, f, f),
            st.builds(Since, intervals, f, f),
        ]
        return st.one_of(
            st.builds(ast.Not, f),
            st.builds(ast.And, f, f), st.builds(ast.Or, f, f),
            st.builds(ast.Implies, f, f), st.builds(ast.Iff, f, f),
            *temporal, *temporal,
        )

    # Atoms come first in `one_of`, so shrinking moves towards them; temporal operators are
    # listed twice as often as connectives so that most examples exercise a window.
    return st.recursive(st.one_of(*atoms), extend, max_leaves=max_leaves)


@st.composite
def traces(draw: st.DrawFn, steps: int | None = None, *, ties: bool = True) -> np.ndarray:
    """A `(T, 3)` float64 trace: x, y on a coarse grid (ties) or continuous; b in {0, 1}."""
    t = steps if steps is not None else draw(st.sampled_from(STEPS))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    xy = rng.integers(-4, 5, size=(t, 2)) / 4 if ties and draw(st.booleans()) \
        else rng.normal(size=(t, 2))
    b = rng.integers(0, 2, size=(t, 1))
    return np.concatenate([xy, b], axis=1).astype(np.float64)


def as_mapping(trace: np.ndarray) -> dict[str, list[float]]:
    return {name: trace[:, i].tolist() for i, name in enumerate(SCHEMA.names)}


def states() -> st.SearchStrategy[ast.Node]:
    """Formulas with no temporal operator: comparisons of simple expressions on x and y, the
    bool b and constants, under not/and/or/implies."""
    names = st.sampled_from([ast.Name("x"), ast.Name("y")])
    expr = st.one_of(
        names,
        st.builds(lambda a: ast.Call("abs", (a,)), names),
        st.builds(lambda c: ast.BinOp("-", ast.Name("x"), ast.Num(c)),
                  st.sampled_from([0.5, -1.0])),
        st.builds(lambda c: ast.BinOp("/", ast.Name("y"), ast.Num(c)),
                  st.sampled_from([0.0, 2.0])),
        st.builds(lambda a, b: ast.BinOp("*", a, b), names, names),
    )
    threshold = st.builds(ast.Num, st.sampled_from([-0.5, 0.0, 0.25, 1.0]))
    compare = st.builds(ast.Compare, st.sampled_from(["<", "<=", ">", ">="]), expr,
                        st.one_of(expr, threshold))
    return st.recursive(
        st.one_of(compare, compare, st.just(ast.Name("b")),
                  st.builds(ast.BoolConst, st.booleans())),
        lambda f: st.one_of(st.builds(ast.Not, f), st.builds(ast.And, f, f),
                            st.builds(ast.Or, f, f), st.builds(ast.Implies, f, f)),
        max_leaves=4)


def reduction_formulas() -> st.SearchStrategy[ast.Node]:
    """Formulas whose t = 0 plan is pointwise work under time-prefix reductions: `always` /
    `eventually` over [0, w] or everything, `eventually always`, `always eventually`, and
    boolean combinations of those (the plans the numba loop and torch's reverse pass take)."""
    state = states()
    prefix = st.one_of(st.none(), st.builds(lambda w: ast.Interval(0, w), st.integers(0, 12)),
                       st.just(ast.Interval(0, math.inf)))
    reduction = st.one_of(
        st.builds(Always, prefix, state), st.builds(Eventually, prefix, state),
        st.builds(lambda f: Eventually(None, Always(None, f)), state),
        st.builds(lambda f: Always(None, Eventually(None, f)), state))
    return st.recursive(reduction, lambda f: st.one_of(
        st.builds(ast.Not, f), st.builds(ast.And, f, f), st.builds(ast.Or, f, f)), max_leaves=3)


def window_formulas() -> st.SearchStrategy[ast.Node]:
    """Formulas built from states by `always` / `eventually` over [a, b] (a > 0 too, and past
    the end of short traces), [a, inf] or everything, `next`, and not/and/or/implies, windows
    nested in windows included (the plans the numba backend's tiled signal loop takes)."""
    interval = st.one_of(
        st.none(),
        st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(0, 4), st.integers(0, 12)),
        st.builds(lambda lo, w: ast.Interval(lo, lo + w), st.integers(20, 60), st.integers(0, 9)),
        st.builds(lambda lo: ast.Interval(lo, math.inf), st.integers(0, 3)))
    return st.recursive(states(), lambda f: st.one_of(
        st.builds(Always, interval, f), st.builds(Eventually, interval, f),
        st.builds(Always, interval, f), st.builds(Eventually, interval, f),
        st.builds(Next, f),
        st.builds(ast.Not, f), st.builds(ast.And, f, f), st.builds(ast.Or, f, f),
        st.builds(ast.Implies, f, f)), max_leaves=4)
