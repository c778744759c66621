"""The public API's docstring example runs as written."""

import doctest

import stlc


def test_the_api_example_in_the_package_docstring_runs() -> None:
    result = doctest.testmod(stlc, verbose=False)
    assert result.attempted >= 4
    assert result.failed == 0
