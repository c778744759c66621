"""Load a `.stl` file: read it, parse it, check it. The language front's passes, in order.

What goes in: a path (or bytes read elsewhere, such as standard input, and the name to report
them under), optionally the `Schema` to check against, and where to look for `schema NAME`.
What comes out: the checked `stlc.program.Program`; or one `StlError` whose diagnostics say
everything wrong with the file's content (its `sources` hold the text, so they render with
carets); a file that cannot be read at all raises the OS's `OSError`.

    read_source (stlc.source) -> decode (stlc.source) -> parse (stlc.parser)
        -> check (stlc.checker)

`load` is `stlc.load`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from stlc.checker import check
from stlc.diagnostics import Source
from stlc.parser import parse
from stlc.program import Program
from stlc.schema import Schema
from stlc.source import decode, dense_pragma, read_source


def load(path: str | Path, schema: Schema | None = None, *, dense: bool = False) -> Program:
    """Read, parse and check a `.stl` file; `schema NAME` is looked up beside it first.

    Every problem with the file's content is raised as one `StlError` whose `sources` hold
    the text; a file that cannot be read at all raises `OSError`. `dense=True` checks it for
    dense time (`stlc.check`'s `dense`), as does a `# stlc: dense` line among the comments
    that open the file (`stlc.source.dense_pragma`) or a schema with an `interpolation`.

    Examples:
        >>> import stlc
        >>> program = stlc.load(stlc.shipped_specs_dir() / "cartpole.stl")
        >>> program.schema.name, list(program.specs)
        ('cartpole', ['balance'])
    """
    return load_bytes(read_source(path), str(path), schema, search=(Path(path).parent,),
                      dense=dense)


def load_bytes(data: bytes, path: str, schema: Schema | None = None, *,
               search: Sequence[Path] = (), dense: bool = False) -> Program:
    """Parse and check a file's bytes read elsewhere (`stlc check -` reads standard input),
    reported as `path`; `schema NAME` is looked up in `search`, then the shipped specs."""
    text = decode(data, path)
    source = Source(path, text)
    return check(parse(text, path), schema, source=source, search=search,
                 dense=dense or dense_pragma(text))
