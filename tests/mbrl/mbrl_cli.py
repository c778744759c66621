"""Running `mbrl` in the test process, or in a fresh interpreter with some imports blocked."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path

from mbrl.cli import main

ROOT = Path(__file__).resolve().parents[2]


def run_mbrl(*argv: str) -> tuple[int, str, str]:
    """`mbrl ARGV...` with captured streams: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), out, err)
    return code, out.getvalue(), err.getvalue()


def run_blocked(blocked: Sequence[str], code: str, cwd: Path,
                timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """Run `code` in a fresh interpreter where importing any of `blocked` (or a submodule)
    fails as if it were not installed (`sys.modules[name] = None`)."""
    prelude = textwrap.dedent(f"""
        import sys
        for name in {list(blocked)!r}:
            sys.modules[name] = None
    """)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NO_COLOR": "1"}
    return subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=timeout)


def mbrl_blocked(blocked: Sequence[str], argv: Sequence[str],
                 cwd: Path) -> subprocess.CompletedProcess[str]:
    """`mbrl ARGV` as its console script runs it, with `blocked` imports failing."""
    return run_blocked(blocked, f"""
        from mbrl.cli import main
        raise SystemExit(main({list(argv)!r}))
    """, cwd)
