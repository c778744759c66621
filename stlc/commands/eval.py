"""`stlc eval FILE --trace TRACE [--spec NAME] [--signal] [--explain [--at T]]
[--format text|json|github] [--interpolation constant|linear]`.

What goes in: a `.stl` file and a recorded trace (CSV or `.npz`, see `stlc.traces` and
docs/traces.md); `--trace -` reads a CSV trace from standard input. Without `--spec`, every
spec in the file is evaluated.
What comes out, on stdout:

* text: one `NAME: ROBUSTNESS` line per spec; with `--signal`, instead a CSV table with a
  `step` column and one column per spec, a row per step.
* json: one object, `{"file": ..., "trace": ..., "steps": T, "specs": {NAME: {"robustness":
  R, "signal": [...]}}}` (`signal` only with `--signal`). Finite values are JSON numbers
  (Python's shortest round-trip repr); +inf, -inf and NaN, which JSON cannot spell, are the
  strings `"+inf"`, `"-inf"` and `"nan"`, and `float(...)` reads each back. A trace never
  holds NaN (E0506), but spec arithmetic can make one (`0 / 0`, `inf - inf`).
  When the spec file or the trace has errors, stdout is instead the JSON list of their
  diagnostics, the same objects `stlc check --format json` prints (`stlc.diagnostics.to_json`).
* github: results as text; diagnostics as GitHub Actions annotations on stdout.
* `--interpolation constant|linear`: dense time (`stlc.commands.eval_dense`): the trace's
  `time` column (`.npz`: `time` array) gives each sample's time in seconds, irregular
  allowed; the spec is checked with `dense=True` and evaluated by `stlc.dense`. The outputs
  are the ones above with the times in them (docs/cli.md). A file checked for dense time
  anyway needs none when its schema declares an `interpolation` (that one is used); a
  `# stlc: dense` file without such a schema asks for it (exit 2).
* `--explain`: why each spec has its robustness at step 0 (`--at T`: at step T), the chain of
  operators down to the predicate and the step that set it (`Kernel.explain`,
  `stlc.explain`): in text, instead of the `NAME: ROBUSTNESS` lines, one block per spec with
  the chain and the predicate's source line and caret; in json, an `"explanation"` object in
  each spec's entry (`stlc.explain.to_json`). `--at` outside the trace's steps, `--at`
  without `--explain` and `--explain` with `--signal` in text are usage errors.

Diagnostics go to stderr as text (with `--format text`). Floating-point warnings of the
kernels (division by zero in the spec) are not printed: the values say what happened.
Exit status: 0 evaluated, 1 the spec file or the trace has errors (or, with
`--fail-on-violation`, a spec's robustness at the first step is negative or NaN: each such
spec is named on stderr, after the usual output), 2 usage or I/O (a file cannot be read or is
not a regular file, an unknown `--spec`).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from stlc.commands.common import (
    STDIN_NAME,
    IOStreams,
    cannot_read,
    pick_specs,
    report_errors,
    settle_interpolation,
)
from stlc.commands.eval_dense import INTERPOLATIONS, run_dense, violations
from stlc.commands.eval_dense import value_text as _text
from stlc.diagnostics import StlError, printable, render_github, render_json
from stlc.docs_links import doc_page
from stlc.exitcodes import EXIT_ERRORS, EXIT_OK, EXIT_USAGE
from stlc.explain import json_value, render_text_explanation, to_json
from stlc.kernel import Kernel
from stlc.loader import load
from stlc.program import Spec
from stlc.traces import Trace, read_csv, read_trace


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="the `.stl` file")
    parser.add_argument("--trace", required=True, metavar="TRACE",
                        help="a `.csv` (header of signal names, a row per step) or `.npz` "
                             "(one 1-D array per signal) trace; `-` reads CSV from stdin")
    parser.add_argument("--spec", metavar="NAME", help="evaluate only this spec")
    parser.add_argument("--signal", action="store_true",
                        help="print the robustness at every step, not only at t = 0")
    parser.add_argument("--format", choices=("text", "json", "github"), default="text",
                        help="`json`: one object with each spec's robustness (infinities and "
                             "NaN as the strings \"+inf\", \"-inf\" and \"nan\"), or the list "
                             "of diagnostics; `github`: diagnostics as Actions annotations")
    parser.add_argument("--explain", action="store_true",
                        help="say why: the chain of operators down to the predicate and the "
                             "step that set each spec's robustness")
    parser.add_argument("--at", type=int, metavar="T",
                        help="with --explain: explain the robustness at step T, not at 0")
    parser.add_argument("--interpolation", choices=INTERPOLATIONS,
                        help="dense time: read the `time` column (seconds, irregular "
                             "allowed) and evaluate between samples, each value held until "
                             "the next sample (`constant`) or samples joined by straight "
                             f"lines (`linear`); see {doc_page('traces')}")
    parser.add_argument("--fail-on-violation", action="store_true",
                        help="exit 1 when a spec's robustness at the first step is negative "
                             "(or NaN), for CI; each such spec is named on stderr")


def run(args: argparse.Namespace, io: IOStreams) -> int:
    def report(error: StlError, counted: str | None) -> int:
        if args.format == "json":
            io.out.write(render_json(error.diagnostics) + "\n")
        elif args.format == "github":
            io.out.write(render_github(error.diagnostics))
        else:
            report_errors(io, error)
            if counted is not None:
                n = len(error.diagnostics)
                io.err.write(f"{printable(counted)}: {n} error{'s' if n != 1 else ''}\n")
        return EXIT_ERRORS

    if args.at is not None and not args.explain:
        io.err.write("error: --at needs --explain\n")
        return EXIT_USAGE
    if args.explain and args.signal and args.format != "json":
        io.err.write("error: --explain and --signal print one table or the other in text; "
                     "drop one, or use --format json\n")
        return EXIT_USAGE
    try:
        program = load(args.file, dense=args.interpolation is not None)
    except OSError as exc:
        return cannot_read(io, args.file, exc)
    except StlError as exc:
        return report(exc, None)
    specs = pick_specs(program, args.spec, args.file, io, all_when_several=True)
    if isinstance(specs, int):
        return specs
    refused = settle_interpolation(program, args, io)
    if refused is not None:
        return refused
    if args.interpolation is not None:
        return run_dense(args, specs, io, report)
    kernels = [Kernel(spec) for spec in specs]
    try:
        trace = _read(args.trace, specs, {name for k in kernels for _, name in k.reads}, io)
    except OSError as exc:
        return cannot_read(io, args.trace, exc)
    except StlError as exc:
        return report(exc, STDIN_NAME if args.trace == "-" else args.trace)
    with np.errstate(all="ignore"):  # 0 / 0 in a spec is NaN, as documented, not a warning
        signals = {k.spec.name: np.asarray(k.signal(trace.columns), dtype=np.float64)
                   for k in kernels}
    at = 0 if args.at is None else args.at
    if not 0 <= at < trace.steps:
        io.err.write(f"error: --at {at} is not a step of `{printable(args.trace)}` (it has "
                     f"{trace.steps} step{'s' if trace.steps != 1 else ''}: 0..{trace.steps - 1})"
                     "\n")
        return EXIT_USAGE
    explained = {k.spec.name: k.explain(trace.columns, at) for k in kernels} \
        if args.explain else {}
    if args.format == "json":
        result: dict[str, Any] = {}
        for name, sig in signals.items():
            entry: dict[str, Any] = {"robustness": json_value(float(sig[0]))}
            if args.signal:
                entry["signal"] = [json_value(float(v)) for v in sig]
            if name in explained:
                entry["explanation"] = to_json(explained[name])
            result[name] = entry
        io.out.write(json.dumps({"file": args.file, "trace": args.trace, "steps": trace.steps,
                                 "specs": result}, indent=2, allow_nan=False) + "\n")
    elif explained:
        io.out.write("\n".join(render_text_explanation(e) for e in explained.values()))
    elif args.signal:
        io.out.write(",".join(["step", *signals]) + "\n")
        for t in range(trace.steps):
            io.out.write(",".join([str(t), *(_text(float(s[t])) for s in signals.values())])
                         + "\n")
    else:
        for name, sig in signals.items():
            io.out.write(f"{name}: {_text(float(sig[0]))}\n")
    return violations(args, signals, io, EXIT_OK)


def _read(path: str, specs: list[Spec], needed: set[str], io: IOStreams) -> Trace:
    schema = specs[0].schema  # one schema per file
    if path == "-":
        return read_csv(io.stdin, STDIN_NAME, schema, needed)
    return read_trace(path, schema, needed)
