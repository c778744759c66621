"""`stlc eval FILE --trace TRACE --interpolation constant|linear`: dense-time evaluation.

What goes in: the specs of a `.stl` file checked with `dense=True` (intervals in seconds,
`stlc.check`), the parsed arguments of `stlc eval` and its streams.
What comes out, on stdout (docs/cli.md), the outputs of `stlc eval` with the sample times:

* text: one `NAME: ROBUSTNESS` line per spec, the robustness at the first sample, t_0;
  with `--signal`, a CSV table with a `time` column (seconds, as the trace gives them) and
  one column per spec, a row per sample.
* json: today's object plus `"interpolation"` and `"start_time"` (t_0, seconds); with
  `--signal` also `"time"`, the list of sample times the `signal` lists go with.
* `--explain`: the dense evaluator (`stlc.dense`) has no chain of operators to show yet, so
  the explanation says what it can and no more: the robustness, the sample it is at
  (`--at K`: the K-th sample, counting from 0) and that sample's time in seconds, and that
  the chain is explained in discrete time only.

The trace is read with `dense=True` (`stlc.traces`: `time` strictly increasing, E0510
otherwise) and every value comes from `stlc.dense.signal(spec, columns, time,
interpolation)`, the same function the Python API uses.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from stlc import ast
from stlc.commands.common import STDIN_NAME, IOStreams, cannot_read
from stlc.diagnostics import StlError, printable
from stlc.exitcodes import EXIT_ERRORS, EXIT_OK, EXIT_USAGE
from stlc.explain import json_value
from stlc.program import Spec
from stlc.traces import Trace, read_csv, read_trace

INTERPOLATIONS = ("constant", "linear")
"""What `--interpolation` takes: sample-and-hold, or straight lines between samples."""

EXPLAIN_NOTE = ("the chain of operators down to the predicate is explained in discrete time "
                "only: drop `--interpolation` (with a uniform trace) to see it")

Report = Callable[[StlError, "str | None"], int]


def value_text(value: float) -> str:
    """A robustness as `stlc eval` prints it: `repr`, infinities as `+inf` and `-inf`."""
    return ("+inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)


def violations(args: argparse.Namespace, signals: dict[str, np.ndarray], io: IOStreams,
               code: int) -> int:
    """With `--fail-on-violation`: one line on stderr per spec whose robustness at the first
    step is negative (or NaN, which is no verdict), and `EXIT_ERRORS` when there is one;
    otherwise `code` unchanged."""
    if not args.fail_on_violation or code != EXIT_OK:
        return code
    failed = [(name, float(sig[0])) for name, sig in signals.items()
              if not float(sig[0]) >= 0.0]
    for name, value in failed:
        why = "is violated" if value < 0 else "has no verdict (NaN)"
        io.err.write(f"error: spec `{printable(name)}` {why}: robustness "
                     f"{value_text(value)} at the first step (--fail-on-violation)\n")
    return EXIT_ERRORS if failed else code


def signals_read(node: object) -> Iterator[str]:
    """The names of the signals a resolved formula reads (every `Name` in it is one)."""
    if isinstance(node, ast.Name):
        yield node.id
    elif dataclasses.is_dataclass(node) and not isinstance(node, type):
        for f in dataclasses.fields(node):
            child = getattr(node, f.name)
            for item in child if isinstance(child, tuple) else (child,):
                yield from signals_read(item)


def run_dense(args: argparse.Namespace, specs: list[Spec], io: IOStreams,
              report: Report) -> int:
    """`stlc eval` with `--interpolation`: read the timestamped trace, evaluate, print."""

    needed = {name for spec in specs for name in signals_read(spec.formula)}
    schema = specs[0].schema  # one schema per file
    try:
        trace = (read_csv(io.stdin, STDIN_NAME, schema, needed, dense=True)
                 if args.trace == "-" else read_trace(args.trace, schema, needed, dense=True))
    except OSError as exc:
        return cannot_read(io, args.trace, exc)
    except StlError as exc:
        return report(exc, STDIN_NAME if args.trace == "-" else args.trace)
    assert trace.time is not None  # read with dense=True
    from stlc import dense  # the dense evaluator: discrete `stlc eval` never loads it

    try:
        with np.errstate(all="ignore"):  # 0 / 0 in a spec is NaN, as documented, no warning
            signals = {spec.name: np.asarray(dense.signal(spec, trace.columns, trace.time,
                                                          args.interpolation),
                                             dtype=np.float64)
                       for spec in specs}
    except NotImplementedError as exc:  # a part of dense time the evaluator lacks: say so
        io.err.write(f"error: `--interpolation {args.interpolation}` cannot evaluate this "
                     f"spec yet: {printable(str(exc))}\n")
        return EXIT_USAGE
    at = 0 if args.at is None else args.at
    if not 0 <= at < trace.steps:
        io.err.write(f"error: --at {at} is not a sample of `{printable(args.trace)}` (it has "
                     f"{trace.steps} sample{'s' if trace.steps != 1 else ''}: "
                     f"0..{trace.steps - 1})\n")
        return EXIT_USAGE
    if args.format == "json":
        io.out.write(_json(args, trace, signals, at) + "\n")
    elif args.explain:
        io.out.write("\n".join(_explanation_text(name, sig, trace, at)
                               for name, sig in signals.items()))
    elif args.signal:
        io.out.write(",".join(["time", *signals]) + "\n")
        for k, t in enumerate(trace.time):
            io.out.write(",".join([repr(float(t)),
                                   *(value_text(float(s[k])) for s in signals.values())])
                         + "\n")
    else:
        for name, sig in signals.items():
            io.out.write(f"{name}: {value_text(float(sig[0]))}\n")
    return violations(args, signals, io, EXIT_OK)


def _explanation(sig: np.ndarray, trace: Trace, at: int) -> dict[str, Any]:
    assert trace.time is not None
    return {"robustness": json_value(float(sig[at])), "sample": at,
            "time": float(trace.time[at]), "note": EXPLAIN_NOTE}


def _explanation_text(name: str, sig: np.ndarray, trace: Trace, at: int) -> str:
    assert trace.time is not None
    return (f"spec `{name}`: robustness {value_text(float(sig[at]))} at t = "
            f"{float(trace.time[at])!r} s (sample {at})\n"
            f"  = note: {EXPLAIN_NOTE}\n")


def _json(args: argparse.Namespace, trace: Trace, signals: dict[str, np.ndarray],
          at: int) -> str:
    assert trace.time is not None
    result: dict[str, Any] = {}
    for name, sig in signals.items():
        entry: dict[str, Any] = {"robustness": json_value(float(sig[0]))}
        if args.signal:
            entry["signal"] = [json_value(float(v)) for v in sig]
        if args.explain:
            entry["explanation"] = _explanation(sig, trace, at)
        result[name] = entry
    document: dict[str, Any] = {"file": args.file, "trace": args.trace, "steps": trace.steps,
                                "interpolation": args.interpolation,
                                "start_time": float(trace.time[0])}
    if args.signal:
        document["time"] = [float(t) for t in trace.time]
    document["specs"] = result
    return json.dumps(document, indent=2, allow_nan=False)
