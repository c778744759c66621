"""Running the `stlc` command line inside the test process, shared by the CLI tests."""

from __future__ import annotations

import io

from stlc.cli import IOStreams, main


def run_cli(*argv: str) -> tuple[int, str, str]:
    """`stlc ARGV...` with captured streams: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    status = main(list(argv), IOStreams(out, err))
    return status, out.getvalue(), err.getvalue()
