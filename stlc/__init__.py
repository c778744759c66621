"""stlc: Signal Temporal Logic specs, checked against signal schemas and compiled to
robustness kernels for numpy and torch."""

from stlc.ast import SpecFile
from stlc.checker import check, load
from stlc.diagnostics import Diagnostic, StlError
from stlc.kernel import Kernel, compile
from stlc.parser import parse, parse_formula

__all__ = [
    "Diagnostic", "Kernel", "SpecFile", "StlError", "check", "compile", "load", "parse",
    "parse_formula",
]
__version__ = "0.1.0"
