r"""stlc: Signal Temporal Logic specs, checked against signal schemas and compiled to
robustness kernels for numpy and torch.

The whole public API, in one example (a file may also name a schema: `schema cartpole`)::

    >>> import numpy as np, stlc
    >>> program = stlc.check(stlc.parse("signal x: float\nspec near = always (abs(x) < 0.5)"))
    >>> kernel = stlc.compile(program.spec("near"), backend="numpy")
    >>> trace = np.array([[[0.1], [0.2], [-0.3]]])   # (batch, T, signals in schema order)
    >>> kernel(trace)                                  # robustness at t = 0
    array([0.2])
    >>> kernel.signal({"x": np.array([0.1, 0.2, -0.3])})  # or by name: the whole signal
    array([0.2, 0.2, 0.2])

`stlc.load(path)` reads, parses and checks a file; errors raise `StlError`, whose
`diagnostics` render like a compiler's (`stlc.diagnostics.render_text`).
"""

from stlc.ast import SpecFile
from stlc.checker import check
from stlc.diagnostics import Diagnostic, StlError
from stlc.kernel import Kernel, compile
from stlc.loader import load
from stlc.parser import parse, parse_formula

__all__ = [
    "Diagnostic", "Kernel", "SpecFile", "StlError", "check", "compile", "load", "parse",
    "parse_formula",
]
__version__ = "0.1.0"
