"""Score a folder of logged traces with the Python API and write a table.

Every `*.csv` / `*.npz` trace in FOLDER is read against the spec file's schema and every spec
of the file is evaluated on it (robustness at t = 0). A trace that cannot be read or does not
fit the schema gets its diagnostic in the table's last column instead of stopping the run.

    python examples/score_traces.py SPEC.stl FOLDER [--out table.csv]
    python examples/score_traces.py specs/cartpole.stl specs/traces

Prints a markdown table on stdout; `--out` also writes it as CSV (never over an existing file).
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path

import numpy as np

import stlc
from stlc.diagnostics import render_text
from stlc.files import OutputError, publish_text
from stlc.traces import read_trace


def score_folder(spec_file: Path, folder: Path) -> tuple[list[str], list[list[str]]]:
    """The header and one row per trace: file, steps, one robustness per spec, problem."""
    program = stlc.load(spec_file)
    kernels = {name: stlc.compile(spec) for name, spec in program.specs.items()}
    needed = {name for kernel in kernels.values() for _, name in kernel.reads}  # (column, name)
    header = ["trace", "steps", *kernels, "problem"]
    rows = []
    for path in sorted(p for p in folder.iterdir() if p.suffix.lower() in (".csv", ".npz")):
        try:
            trace = read_trace(path, program.schema, needed)
        except stlc.StlError as exc:
            first = exc.diagnostics[0]
            rows.append([path.name, "", *([""] * len(kernels)), f"{first.code}: {first.message}"])
            continue
        except OSError as exc:
            rows.append([path.name, "", *([""] * len(kernels)), exc.strerror or str(exc)])
            continue
        columns = {k: np.asarray(v) for k, v in trace.columns.items()}
        values = [f"{float(kernel(columns)):.6g}" for kernel in kernels.values()]
        rows.append([path.name, str(trace.steps), *values, ""])
    return header, rows


def markdown(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("spec_file", type=Path, metavar="SPEC.stl")
    parser.add_argument("folder", type=Path, metavar="FOLDER")
    parser.add_argument("--out", type=Path, help="also write the table as CSV here")
    args = parser.parse_args(argv)
    try:
        header, rows = score_folder(args.spec_file, args.folder)
    except stlc.StlError as exc:
        print(render_text(exc.diagnostics, exc.sources), file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"error: {exc.filename}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    sys.stdout.write(markdown(header, rows))
    if args.out is not None:
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerows([header, *rows])
        try:
            publish_text(args.out, buffer.getvalue(), hint="choose another --out")
        except OutputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
