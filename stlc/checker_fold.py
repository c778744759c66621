"""Constant folding, for `const`s: a resolved constant expression in, its value out.

What goes in: a resolved node made only of numbers and arithmetic (`Num`, `-`, `+ - * /`,
`abs`, `min`, `max`), as the typing pass builds a `const`'s body.
What comes out: the float the kernels would compute for it (`stlc.ir.fold`: IEEE, NaN
propagating through `min`/`max`), bit for bit; the typing pass then requires it to be finite.
"""

from __future__ import annotations

from stlc import ast, ir

_ARITH: dict[str, ir.Kind] = {"+": "add", "-": "sub", "*": "mul", "/": "div"}


def fold_constant(node: ast.Node) -> float:
    """The value of a resolved constant expression (only numbers and arithmetic), folded as
    the kernels compute it (`stlc.ir.fold`: IEEE, NaN propagating through `min`/`max`)."""
    match node:
        case ast.Num(value=v):
            return v
        case ast.Neg(operand=o):
            return ir.fold("neg", fold_constant(o))
        case ast.BinOp(op=op, left=left, right=right):
            return ir.fold(_ARITH[op], fold_constant(left), fold_constant(right))
        case ast.Call(func="abs", args=(arg,)):
            return ir.fold("abs", fold_constant(arg))
        case ast.Call(func="min" | "max" as func, args=(first, *rest)):
            value = fold_constant(first)
            for arg in rest:
                value = ir.fold(func, value, fold_constant(arg))
            return value
    raise AssertionError(f"not a constant expression: {type(node).__name__}")
