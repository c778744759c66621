"""Gymnasium wrappers, one per file (Gymnasium's own layout).

- `RobustnessWrapper` (`robustness.py`): the spec's robustness of the episode so far in `info`,
  and optionally as the reward.

Needs gymnasium (the `mbrl` extra); without it, importing this package says which pip line
installs it instead of failing on a bare `ModuleNotFoundError`.
"""

from mbrl.extras import require

require("gymnasium", extra="mbrl", by="`mbrl.wrappers`")

from mbrl.wrappers.robustness import REWARD_MODES, RewardMode, RobustnessWrapper  # noqa: E402

__all__ = ["REWARD_MODES", "RewardMode", "RobustnessWrapper"]
