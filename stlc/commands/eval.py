"""`stlc eval FILE --trace TRACE [--spec NAME] [--signal] [--format text|json]`.

What goes in: a `.stl` file and a recorded trace (CSV or `.npz`, see `stlc.traces`). Without
`--spec`, every spec in the file is evaluated.
What comes out, on stdout:

* text: one `NAME: ROBUSTNESS` line per spec; with `--signal`, instead a CSV table with a
  `step` column and one column per spec, a row per step.
* json: one object, `{"file": ..., "trace": ..., "steps": T, "specs": {NAME: {"robustness":
  R, "signal": [...]}}}` (`signal` only with `--signal`). Finite values are JSON numbers
  (Python's shortest round-trip repr); +inf and -inf, which JSON cannot spell, are the strings
  `"+inf"` and `"-inf"`, and `float("+inf")` reads them back. NaN never appears: traces with
  NaN are rejected (E0506).

Diagnostics go to stderr. Exit status: 0 evaluated, 1 the spec file or the trace has errors,
2 usage or I/O (a file cannot be read, an unknown `--spec`).
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from stlc.cli import EXIT_ERRORS, EXIT_OK, EXIT_USAGE, IOStreams
from stlc.commands.compile import load_specs
from stlc.diagnostics import StlError, render_text, use_colour
from stlc.kernel import Kernel
from stlc.traces import read_trace


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="the `.stl` file")
    parser.add_argument("--trace", required=True, metavar="TRACE",
                        help="a `.csv` (header of signal names, a row per step) or `.npz` "
                             "(one 1-D array per signal) trace")
    parser.add_argument("--spec", metavar="NAME", help="evaluate only this spec")
    parser.add_argument("--signal", action="store_true",
                        help="print the robustness at every step, not only at t = 0")
    parser.add_argument("--format", choices=("text", "json"), default="text",
                        help="`json`: one object with each spec's robustness (infinities as "
                             "the strings \"+inf\" and \"-inf\")")


def encode(value: float) -> float | str:
    """A robustness value as JSON data: a number, or "+inf" / "-inf"."""
    if math.isinf(value):
        return "+inf" if value > 0 else "-inf"
    return value


def _text(value: float) -> str:
    return ("+inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)


def run(args: argparse.Namespace, io: IOStreams) -> int:
    specs = load_specs(args.file, args.spec, io, all_when_several=True)
    if isinstance(specs, int):
        return specs
    kernels = [Kernel(spec) for spec in specs]
    needed = {name for k in kernels for _, name in k.reads}
    try:
        trace = read_trace(args.trace, specs[0].schema, needed)  # one schema per file
    except OSError as exc:
        io.err.write(f"error: cannot read `{args.trace}`: {exc.strerror or exc}\n")
        return EXIT_USAGE
    except StlError as exc:
        io.err.write(render_text(exc.diagnostics, exc.sources, colour=use_colour(io.err)))
        n = len(exc.diagnostics)
        io.err.write(f"{args.trace}: {n} error{'s' if n != 1 else ''}\n")
        return EXIT_ERRORS
    signals = {k.spec.name: np.asarray(k.signal(trace.columns), dtype=np.float64)
               for k in kernels}
    if args.format == "json":
        result: dict[str, Any] = {}
        for name, sig in signals.items():
            entry: dict[str, Any] = {"robustness": encode(float(sig[0]))}
            if args.signal:
                entry["signal"] = [encode(float(v)) for v in sig]
            result[name] = entry
        io.out.write(json.dumps({"file": args.file, "trace": args.trace, "steps": trace.steps,
                                 "specs": result}, indent=2) + "\n")
    elif args.signal:
        io.out.write(",".join(["step", *signals]) + "\n")
        for t in range(trace.steps):
            io.out.write(",".join([str(t), *(_text(float(s[t])) for s in signals.values())])
                         + "\n")
    else:
        for name, sig in signals.items():
            io.out.write(f"{name}: {_text(float(sig[0]))}\n")
    return EXIT_OK
