"""`stlc mine FILE --trace A.csv [--trace B.csv ...] [--spec NAME] [--format text|json]
[--interpolation constant|linear] [--points N]`: the tightest parameter values the traces meet.

What goes in: a `.stl` file with a parametric spec (`param p in [LO, HI]`, docs/language.md)
and recorded traces, read as `stlc eval` reads them (CSV or `.npz`; `-` reads one CSV from
standard input); with `--interpolation`, timestamped traces in dense time, as `stlc eval`.
Without `--spec`, the file's one parametric spec.
What comes out, on stdout (`stlc.mine`):

* text: the spec, then a line per parameter: its tightest value (with its unit: steps, and
  seconds when the schema gives `dt`), which way robustness moves with it, and the trace that
  sets it; several parameters: the front, one line per point.
* json: `{"file", "spec", "formula", "params": {NAME: value}, "polarity": {NAME:
  "increasing"|"decreasing"}, "units": {NAME: "" | "steps" | "s"}, "tightest": TRACE,
  "robustness": R, "traces": N, "evaluations": E}`, and `"front": [{NAME: value, ...}, ...]`
  with several parameters.

Exit status: 0 mined; 1 the spec file or a trace has errors, or no value in the range makes
every trace satisfy the spec (the message names the trace that rules them all out); 2 usage
or I/O (a file cannot be read, no parametric spec, an unknown `--spec`).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from stlc.commands.common import (
    STDIN_NAME,
    IOStreams,
    cannot_read,
    report_errors,
    settle_interpolation,
)
from stlc.commands.eval_dense import INTERPOLATIONS, signals_read
from stlc.diagnostics import StlError, printable, render_json
from stlc.exitcodes import EXIT_ERRORS, EXIT_OK, EXIT_USAGE
from stlc.fmt import format_node
from stlc.loader import load
from stlc.mine import FRONT_POINTS, Mined, NoValue, mine
from stlc.params import ParamError
from stlc.program import Param, Program, Spec
from stlc.traces import Trace, read_csv, read_trace


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="the `.stl` file")
    parser.add_argument("--trace", required=True, action="append", metavar="TRACE",
                        help="a `.csv` or `.npz` trace, as for `stlc eval`; give it once per "
                             "trace; `-` reads one CSV from stdin")
    parser.add_argument("--spec", metavar="NAME",
                        help="the spec to mine (needed when the file holds several "
                             "parametric specs)")
    parser.add_argument("--format", choices=("text", "json"), default="text",
                        help="`json`: one object with the values, or the list of diagnostics")
    parser.add_argument("--interpolation", choices=INTERPOLATIONS,
                        help="dense time: read each trace's `time` column, as `stlc eval "
                             "--interpolation` does")
    parser.add_argument("--points", type=int, default=FRONT_POINTS, metavar="N",
                        help="several parameters: the grid points per parameter of the front "
                             f"(default {FRONT_POINTS})")


def run(args: argparse.Namespace, io: IOStreams) -> int:
    def report(error: StlError, counted: str | None) -> int:
        if args.format == "json":
            io.out.write(render_json(error.diagnostics) + "\n")
            return EXIT_ERRORS
        report_errors(io, error)
        if counted is not None:
            n = len(error.diagnostics)
            io.err.write(f"{printable(counted)}: {n} error{'s' if n != 1 else ''}\n")
        return EXIT_ERRORS

    if args.points < 2:
        io.err.write("error: --points needs at least 2 (both ends of each range)\n")
        return EXIT_USAGE
    if args.trace.count("-") > 1:
        io.err.write("error: standard input (`--trace -`) can be read once\n")
        return EXIT_USAGE
    try:
        program = load(args.file, dense=args.interpolation is not None)
    except OSError as exc:
        return cannot_read(io, args.file, exc)
    except StlError as exc:
        return report(exc, None)
    spec = _pick(program, args, io)
    if isinstance(spec, int):
        return spec
    refused = settle_interpolation(program, args, io)
    if refused is not None:
        return refused
    dense = args.interpolation is not None
    needed = set(signals_read(spec.formula)) & set(spec.schema.names)
    traces: list[Trace] = []
    for path in args.trace:
        try:
            traces.append(read_csv(io.stdin, STDIN_NAME, spec.schema, needed, dense=dense)
                          if path == "-" else
                          read_trace(path, spec.schema, needed, dense=dense))
        except OSError as exc:
            return cannot_read(io, path, exc)
        except StlError as exc:
            return report(exc, STDIN_NAME if path == "-" else path)
    names = [STDIN_NAME if path == "-" else path for path in args.trace]
    try:
        mined = mine(spec, [t.columns for t in traces],
                     time=[t.time for t in traces] if dense else None,
                     interpolation=args.interpolation, points=args.points)
    except NoValue as exc:
        io.err.write(f"error: no value of `{exc.param.name}` in its range "
                     f"[{_value(exc.param, exc.param.lo, spec)}, "
                     f"{_value(exc.param, exc.param.hi, spec)}] makes "
                     f"`{printable(names[exc.trace])}` satisfy spec `{spec.name}`: its "
                     f"robustness is {exc.robustness!r} even at `{exc.param.name}` = "
                     f"{_value(exc.param, exc.value, spec)}\n")
        return EXIT_ERRORS
    except ParamError as exc:
        io.err.write(f"error: {printable(str(exc))}\n")
        return EXIT_USAGE
    io.out.write(_json(args, spec, mined, names) if args.format == "json"
                 else _text(spec, mined, names))
    return EXIT_OK


def _pick(program: Program, args: argparse.Namespace, io: IOStreams) -> Spec | int:
    parametric = [s for s in program.specs.values() if s.params]
    if args.spec is not None:
        spec = program.specs.get(args.spec)
        if spec is None:
            have = ", ".join(f"`{n}`" for n in program.specs)
            io.err.write(f"error: `{printable(args.file)}` has no spec "
                         f"`{printable(args.spec)}` (it has {have})\n")
            return EXIT_USAGE
        if not spec.params:
            io.err.write(f"error: spec `{spec.name}` has no parameters to mine: declare one "
                         "with `param NAME in [LO, HI]` and use it in the spec\n")
            return EXIT_USAGE
        return spec
    if len(parametric) == 1:
        return parametric[0]
    if not parametric:
        io.err.write(f"error: `{printable(args.file)}` holds no spec with parameters: "
                     "declare one with `param NAME in [LO, HI]` and use it in a spec\n")
        return EXIT_USAGE
    names = ", ".join(f"`{s.name}`" for s in parametric)
    io.err.write(f"error: `{printable(args.file)}` holds several specs with parameters "
                 f"({names}); pick one with --spec\n")
    return EXIT_USAGE


def _value(param: Param, value: float, spec: Spec) -> str:
    """A value as the text output shows it: `3.5`, `28 steps (0.56 s)`, `1.25 s`."""
    shown = str(int(value)) if float(value).is_integer() else repr(float(value))
    if param.kind == "value":
        return shown
    if param.seconds:
        return f"{shown} s"
    dt = spec.schema.dt
    return f"{shown} steps" + (f" ({value * dt:g} s)" if dt is not None else "")


def _written(spec: Spec) -> str:
    """The spec's declaration as written (one line), or in canonical form."""
    span, source = spec.span, spec.source
    if source is not None and span.line:
        text = " ".join(source.text[span.start: span.end].split())
        if text:
            return printable(text)
    return f"spec {spec.name} = {format_node(spec.formula)}"


def _direction(param: Param) -> str:
    if param.polarity > 0:
        return f"robustness rises with `{param.name}`: the smallest value that holds"
    return f"robustness falls as `{param.name}` rises: the largest value that holds"


def _text(spec: Spec, mined: Mined, names: list[str]) -> str:
    params = {p.name: p for p in spec.params}
    lines = [_written(spec)]
    if not mined.front:
        for name, value in mined.values.items():
            param = params[name]
            by = ("the end of its range: every trace holds there" if mined.tightest is None
                  else f"set by `{printable(names[mined.tightest])}`")
            lines.append(f"{name} = {_value(param, value, spec)}  ({_direction(param)}; {by})")
        return "\n".join(lines) + "\n"
    for param in spec.params:
        lines.append(f"{param.name}: {_direction(param)}")
    lines.append(f"front ({len(mined.front)} points, {len(names)} traces):")
    for point in mined.front:
        lines.append("  " + ", ".join(f"{n} = {_value(params[n], v, spec)}"
                                      for n, v in point.items()))
    return "\n".join(lines) + "\n"


def _json(args: argparse.Namespace, spec: Spec, mined: Mined, names: list[str]) -> str:
    params = {p.name: p for p in spec.params}

    def number(name: str, value: float) -> float | int:
        param = params[name]
        return int(value) if param.kind == "time" and not param.seconds else value

    document: dict[str, Any] = {
        "file": args.file, "spec": spec.name, "formula": _written(spec),
        "params": {n: number(n, v) for n, v in mined.values.items()},
        "polarity": {p.name: "increasing" if p.polarity > 0 else "decreasing"
                     for p in spec.params},
        "units": {p.name: p.unit for p in spec.params},
        "tightest": names[mined.tightest] if mined.tightest is not None else None,
        "robustness": mined.robustness if mined.robustness != float("inf") else "+inf",
        "traces": len(names), "evaluations": mined.evaluations,
    }
    if mined.front:
        document["front"] = [{n: number(n, v) for n, v in point.items()}
                             for point in mined.front]
    return json.dumps(document, indent=2, allow_nan=False) + "\n"
