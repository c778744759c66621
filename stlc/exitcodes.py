"""The exit codes of both command lines, `stlc` and `mbrl`, defined once.

rustc's and cargo's convention (docs/cli.md, docs/mbrl.md). When one run handles several
inputs, the status is the largest of theirs.

>>> from stlc.exitcodes import EXIT_ERRORS, EXIT_OK, EXIT_USAGE
>>> max(EXIT_OK, EXIT_ERRORS, EXIT_USAGE)   # a clean file, a bad one, an unreadable one
2
"""

EXIT_OK = 0
"""Done: every input is clean (and every output written)."""

EXIT_ERRORS = 1
"""An input has errors, each reported as a located diagnostic (a spec, a schema, a trace)."""

EXIT_USAGE = 2
"""Usage or I/O: a bad option, a file that cannot be read or written, an unknown name given
on the command line; for `mbrl` also a bad dataset, checkpoint or config, a missing extra."""

EXIT_BUG = 101
"""A bug in the tool, not a problem with the input: the message says so and asks for a
report (never a bare traceback)."""

EXIT_INTERRUPTED = 130
"""Interrupted by Ctrl-C (128 + SIGINT, as a shell reports it)."""

__all__ = ["EXIT_BUG", "EXIT_ERRORS", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_USAGE"]
