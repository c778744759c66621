"""Scalars in generated code: how a plan's pointwise ops and numbers are written as Python on
one value at a time, and the numba settings and helpers the compiled loops share.

What goes in: a plan instruction's kind, a number from a plan, a `signal` instruction.
What comes out: an expression template (`template`: `"{} + {}"`, `"_mn({}, {})"`, ..., from
the op table's scalar column `SCALAR`), a literal (`literal`: `0.5`, `math.inf`, `math.nan`,
or `CodegenError` for anything that is not a number), a checked column index
(`column_index`); `JIT`, the numba options every loop compiles with, and `helpers()`, the
compiled `_mn`/`_mx`/`_truth` the templates call (and `_fmn`/`_fmx`, plain-compare min/max for
loops that flag NaN operands themselves).

Who uses it: the numba backend's loops (`stlc.backends.numba_backend`,
`stlc.backends.numba_signal`), the torch backend's hand-written backward
(`stlc.backends.torch_reverse`, whose CPU form is a numba loop), and the renderer
(`stlc.codegen`, for literals). numba is optional and heavy (a second to import): it is
imported on first use (`numba_module`, `require`), never when this module is.
"""

from __future__ import annotations

import math
import re
from typing import Any

from stlc import ir
from stlc.backends import get


class CodegenError(AssertionError):
    """Something unvalidated was about to reach generated code: a bug upstream, refused."""


_FLOAT = re.compile(r"-?(\d+\.\d*|\d+)(e[-+]?\d+)?\Z")


def literal(value: object) -> str:
    """A float or int literal; infinities as `math.inf`, NaN (`x < 0 / 0`) as `math.nan`."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CodegenError(f"refusing to emit a non-number: {value!r}")
    if isinstance(value, int):
        return str(int(value))
    if math.isnan(value):
        return "math.nan"
    if math.isinf(value):
        return "math.inf" if value > 0 else "-math.inf"
    text = repr(float(value))
    if not _FLOAT.match(text):
        raise CodegenError(f"unexpected float repr {text!r}")
    return text


SCALAR: dict[str, str | None] = {
    "signal": None,  # a trace element: each loop indexes its own (`column_index`)
    "const": None,  # a number: each loop binds its constants
    "add": "{} + {}",
    "sub": "{} - {}",
    "mul": "{} * {}",
    "div": "{} / {}",
    "min": "_mn({}, {})",
    "max": "_mx({}, {})",
    "neg": "-{}",
    "abs": "abs({})",
    "truth": "_truth({}, PINF, NINF)",
    "winmin": None,  # temporal kinds: the loops' own windows (`stlc.backends.numba_windows`)
    "winmax": None,
    "until": None,
    "shift": None,
    "rev": None,
}
"""The scalar column of the op table (`stlc.ir.ROWS`): a pointwise kind on one value at a
time, as the compiled loops write it (`{}` for each operand, in order); None for the kinds
a loop builds itself."""
BINARY = {k: t for k, t in SCALAR.items() if t is not None and ir.ROWS[k].arity == 2}
UNARY = {k: t for k, t in SCALAR.items() if t is not None and ir.ROWS[k].arity == 1}


def template(kind: str) -> str:
    """A pointwise op on scalars, as the compiled loops write it (`{}` for each operand)."""
    return BINARY.get(kind) or UNARY[kind]


def column_index(ins: Any, n_signals: int) -> int | None:
    """The trace column a `signal` instruction reads, or None unless it is an int in range:
    the only plan value, besides template text, that generated loops spell out."""
    column = ins.params[0]
    return column if isinstance(column, int) and 0 <= column < n_signals else None


# --------------------------------------------------------------------------------------------
# numba: imported on first use
# --------------------------------------------------------------------------------------------

JIT = {"nogil": True, "error_model": "numpy", "cache": False}


def numba_module() -> Any:
    """numba, or None where it is not installed."""
    try:
        import numba
    except ModuleNotFoundError:
        return None
    return numba


def require() -> Any:
    """numba, or the registry's `ModuleNotFoundError` with the pip line of the numba extra."""
    nb = numba_module()
    if nb is None:
        raise ModuleNotFoundError(get("numba").missing)
    return nb


_HELPERS: dict[str, Any] = {}


def helpers() -> dict[str, Any]:
    """The scalar helpers the templates call, compiled lazily and shared by every loop."""
    if _HELPERS:
        return _HELPERS
    nb = require()

    def mn(a: Any, b: Any) -> Any:  # np.minimum: NaN if either is NaN (`|`: no branch)
        return a if ((a <= b) | (a != a)) else b

    def mx(a: Any, b: Any) -> Any:
        return a if ((a >= b) | (a != a)) else b

    def fmn(a: Any, b: Any) -> Any:  # one `minsd`; NaN not propagated (callers flag it)
        return a if a < b else b

    def fmx(a: Any, b: Any) -> Any:
        return a if a > b else b

    def truth(a: Any, pos: Any, negative: Any) -> Any:
        if a != a:
            return a
        return pos if a != 0 else negative

    inline = nb.njit(inline="always", **JIT)
    _HELPERS.update(_mn=inline(mn), _mx=inline(mx), _fmn=inline(fmn), _fmx=inline(fmx),
                    _truth=inline(truth))
    return _HELPERS


__all__ = ["BINARY", "JIT", "SCALAR", "UNARY", "CodegenError", "column_index", "helpers", "literal",
           "numba_module", "require", "template"]
