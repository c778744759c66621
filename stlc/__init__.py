r"""stlc: Signal Temporal Logic specs, checked against signal schemas and compiled to
robustness kernels for numpy and torch.

The heart of the public API, in one example (a file may also name a schema: `schema cartpole`)::

    >>> import numpy as np, stlc
    >>> program = stlc.check(stlc.parse("signal x: float\nspec near = always (abs(x) < 0.5)"))
    >>> kernel = stlc.compile(program.spec("near"), backend="numpy")
    >>> trace = np.array([[[0.1], [0.2], [-0.3]]])   # (batch, T, signals in schema order)
    >>> kernel(trace)                                  # robustness at t = 0
    array([0.2])
    >>> kernel.signal({"x": np.array([0.1, 0.2, -0.3])})  # or by name: the whole signal
    array([0.2, 0.2, 0.2])

`stlc.load(path)` reads, parses and checks a file; errors raise `StlError`, whose
`diagnostics` render like a compiler's (`stlc.render_text`)::

    >>> try:
    ...     stlc.parse("spec s = always (x > 0 && y > 0)", "a.stl")
    ... except stlc.StlError as error:
    ...     print(stlc.render_text(error.diagnostics, error.sources), end="")
    error[E0002]: `&&` is not an STL operator
     --> a.stl:1:24
      |
    1 | spec s = always (x > 0 && y > 0)
      |                        ^^ use `and` or `&`
      |
      = help: write `a and b` or `a & b`

For tools built on stlc (what `mbrl` needs, to be imported from `stlc` itself):

- checked files and specs: `Program` (what `check`/`load` return; `program.spec(name)`) and
  `Spec` (one checked spec, what `compile` takes);
- schemas: `Schema` (`Schema.load(path)`: signals in trace-column order, `dt`),
  `find_schema(name, search)` (the `.schema.toml` a `schema NAME` line means),
  `shipped_specs_dir()` (the schemas and specs shipped with stlc);
- diagnostics of your own about user files: `Diagnostic`, `Span` and `NO_SPAN` (where it
  points), `Source` (the text it points into), raised as `StlError`, rendered with
  `render_text(diagnostics, sources, colour=use_colour(stream))`;
- figures of a trace: `signal_thresholds(spec)`, the levels each signal's predicates compare
  it with (`abs(x) < 0.1`: -0.1 and 0.1), as `stlc plot` draws them;
- output files published atomically and never over what the user did not offer
  (`stlc.files`): `publish(path, write)`, `publish_text(path, text)`, `refuse_special(path)`,
  failing with `OutputError`; `process_alive(pid)` tells whether a writer still runs;
  `clear_dead_reservation(path)` before checking whether an output exists.

Parametric specs (`param p in [LO, HI]`, docs/language.md): `compile(spec, params={"p": 3.0})`
evaluates one at chosen values (arrays of values: one batch over values and traces), and
`mine(spec, traces)` finds the tightest values every trace satisfies, a `Mined` (`NoValue`
when none does; `ParamError` for values that do not fit; `Param` is one parameter as the
checker resolved it, with its polarity)::

    >>> program = stlc.check(stlc.parse(
    ...     "signal x: float\nparam p in [0, 10]\nspec low = always (x < p)"))
    >>> mined = stlc.mine(program.spec("low"), [np.array([[0.5], [2.5], [1.0]])])
    >>> mined.values, mined.polarity
    ({'p': 2.5}, {'p': 1})
    >>> stlc.compile(program.spec("low"), params={"p": np.array([2.0, 3.0])})(trace)
    array([[1.8],
           [2.8]])

The modules these come from (`stlc.schema`, `stlc.diagnostics`, `stlc.ast`, `stlc.files`)
stay importable, but only the names here are the API; exit codes of the command lines are
`stlc.exitcodes`.
"""

from stlc.ast import NO_SPAN, Span, SpecFile
from stlc.checker import check
from stlc.diagnostics import Diagnostic, Source, StlError, render_text, use_colour
from stlc.files import (
    OutputError,
    clear_dead_reservation,
    process_alive,
    publish,
    publish_text,
    refuse_special,
)
from stlc.kernel import Kernel, compile
from stlc.levels import signal_thresholds
from stlc.loader import load
from stlc.mine import Mined, NoValue, mine
from stlc.monitor import Monitor, monitor
from stlc.params import ParamError
from stlc.parser import parse, parse_formula
from stlc.program import Param, Program, Spec
from stlc.schema import Schema, find_schema, shipped_specs_dir

__all__ = [
    "NO_SPAN", "Diagnostic", "Kernel", "Mined", "Monitor", "NoValue", "OutputError", "Param",
    "ParamError", "Program", "Schema", "Source", "Span", "Spec", "SpecFile", "StlError", "check",
    "clear_dead_reservation", "compile", "find_schema", "load", "mine", "monitor", "parse",
    "parse_formula", "process_alive", "publish", "publish_text", "refuse_special",
    "render_text", "shipped_specs_dir", "signal_thresholds", "use_colour",
]
__version__ = "0.1.0"
