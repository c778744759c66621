"""Every entry of tests/slow_tier.py's SLOW names a test file that exists and, for a
`file::test` entry, a test function defined in it: a renamed or removed test must leave the
list, or the fast tier would quietly start running it."""

from __future__ import annotations

import re

from shared_helpers import ROOT
from slow_tier import SLOW


def test_every_slow_entry_names_a_test() -> None:
    assert len(set(SLOW)) == len(SLOW), "an entry is listed twice"
    for entry in SLOW:
        path, _, name = entry.partition("::")
        assert (ROOT / path).is_file(), f"{entry}: no file {path}"
        function = name.split("::")[-1].split("[")[0]
        if function and "*" not in function:
            source = (ROOT / path).read_text()
            assert re.search(rf"^\s*(async )?def {re.escape(function)}\(", source, re.M), (
                f"{entry}: no test {function} in {path}")
