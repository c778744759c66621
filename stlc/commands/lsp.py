"""`stlc lsp [--stdio]`: the language server, for editors (`stlc.lsp`).

What goes in: Language Server Protocol messages on standard input, from an editor's client.
What comes out: the server's answers on standard output (diagnostics as `stlc check` gives
them, hover, go to definition, completion, formatting, document symbols: see `stlc.lsp` and
docs/editing.md), until the client sends `exit`. Nothing else is written to standard output.
`--stdio` is accepted and changes nothing: clients such as VS Code's add it.
Exit status: 0 when the client ended the session; 2 when the `lsp` extra (pygls) is not
installed, with the `pip install` line that installs it.
"""

from __future__ import annotations

import argparse
import importlib

from stlc.commands.common import IOStreams
from stlc.exitcodes import EXIT_OK, EXIT_USAGE

PIP_LINE = "pip install 'stlc[lsp]'"
_PROVIDED = ("pygls", "lsprotocol")
"""The modules the `lsp` extra installs."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--stdio", action="store_true",
                        help="talk over standard input and output (the only way; accepted "
                             "because editor clients pass it)")


def run(args: argparse.Namespace, io: IOStreams) -> int:
    try:
        server = importlib.import_module("stlc.lsp")
    except ModuleNotFoundError as exc:
        missing = (exc.name or "").split(".")[0]
        if missing not in _PROVIDED:
            raise
        io.err.write(f"error: `stlc lsp` needs `{missing}`, which is not installed: "
                     f"{PIP_LINE}\n")
        return EXIT_USAGE
    server.serve()
    return EXIT_OK
