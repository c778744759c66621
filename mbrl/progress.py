"""Progress bars on standard error, only where a person watches them.

What goes in: what the bar counts (`total`, `unit`, a description) and whether the command
wants bars at all (`--quiet` turns them off).
What comes out: a tqdm bar on `sys.stderr` that draws only when stderr is a terminal
(tqdm's `disable=None`): a log file or a CI job gets no carriage-return spam, a terminal gets
a bar. `--quiet` disables it everywhere.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from typing import Any


def bar(iterable: Iterable[Any] | None = None, *, total: float | None = None, desc: str,
        unit: str, enabled: bool = True) -> Any:
    """A tqdm bar over `iterable` (or counting to `total`), drawn only on a terminal."""
    from tqdm import tqdm

    # disable=None: tqdm asks the stream whether it is a terminal and stays silent if not
    return tqdm(iterable, total=total, desc=desc, unit=unit, file=sys.stderr,
                disable=None if enabled else True, dynamic_ncols=True)


__all__ = ["bar"]
