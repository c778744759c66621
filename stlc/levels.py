"""Where a spec's predicates put their thresholds, signal by signal: what a plot of a trace
draws on each signal's axis (`stlc plot`, and `mbrl`'s episode figures through the public
`stlc.signal_thresholds`).

What goes in: a formula (`thresholds`) or a checked `Spec` (`signal_thresholds`).
What comes out: signal name -> the levels its predicates compare it with: `x < c` and
`c < x` give c, `abs(x) < c` gives -c and c (the band `|x| < c`), `-x < c` gives -c, either
side of any comparison; a threshold on arithmetic of several signals (`abs(x - y) < 1`) is
not a level of one signal and is left out, as is a non-finite one. Needs no matplotlib.
"""

from __future__ import annotations

import math

from stlc import ast
from stlc.explain import formula_text
from stlc.program import Spec

__all__ = ["signal_thresholds", "thresholds"]


def thresholds(formula: ast.Node) -> dict[str, list[tuple[float, ast.Compare]]]:
    """signal name -> the levels its predicates compare it with, and each predicate:
    `x < c` and `c < x` give c, `abs(x) < c` gives -c and c, `-x < c` gives -c."""
    found: dict[str, list[tuple[float, ast.Compare]]] = {}

    def levels(side: ast.Node, c: float) -> tuple[str, list[float]] | None:
        match side:
            case ast.Name(id=name):
                return name, [c]
            case ast.Neg(operand=ast.Name(id=name)):
                return name, [-c]
            case ast.Call(func="abs", args=(ast.Name(id=name),)):
                return name, [-c, c] if c > 0 else [c] if c == 0 else []
        return None

    def walk(node: ast.Node) -> None:
        if isinstance(node, ast.Compare):
            for side, other in ((node.left, node.right), (node.right, node.left)):
                if isinstance(other, ast.Num) and math.isfinite(other.value):
                    hit = levels(side, other.value)
                    if hit is not None:
                        found.setdefault(hit[0], []).extend((v, node) for v in hit[1])
            return
        for child in ast.children(node):
            walk(child)

    walk(formula)
    return found


def signal_thresholds(spec: Spec, width: int = 40) -> dict[str, list[tuple[float, str]]]:
    """signal name -> `(level, predicate)` for each level a predicate of `spec` compares the
    signal with (see the module docstring), the predicate as the user wrote it (at most about
    `width` characters); units are already applied (`12 deg` is its value in radians)::

        >>> import stlc
        >>> program = stlc.check(stlc.parse(
        ...     "signal x: float\\nspec near = always (abs(x) < 0.1 and x > -0.05)"))
        >>> stlc.signal_thresholds(program.spec("near"))
        {'x': [(-0.1, 'abs(x) < 0.1'), (0.1, 'abs(x) < 0.1'), (-0.05, 'x > -0.05')]}
    """
    return {name: [(level, formula_text(spec, predicate, width)) for level, predicate in found]
            for name, found in thresholds(spec.formula).items()}
