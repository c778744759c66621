"""A task's `.stl` may hold the paper's spec and refined ones; the adapter names its default."""

import pytest

from mbrl.envs import get_adapter
from mbrl.evaluate import SpecNotFoundError, load_spec


@pytest.mark.parametrize(("task", "default", "refined"), [
    ("fetchreach", "reach", "reach_and_stay"),
    ("parking", "park", "park_and_stay"),
])
def test_default_is_the_papers_spec_and_refined_ones_are_selectable(
    task: str, default: str, refined: str
) -> None:
    adapter = get_adapter(task)
    assert load_spec(adapter).name == default
    assert load_spec(adapter, refined).name == refined
    with pytest.raises(SpecNotFoundError):
        load_spec(adapter, "no_such_spec")
