"""The Gymnasium ids this package provides, registered when `mbrl` is imported.

What goes in: nothing; `import mbrl` calls `register_envs()` (when gymnasium is installed).
What comes out: `gymnasium.make("stlc/ACC-v0")` and `gymnasium.make("stlc/Parking-v0")`, or in
one line from a fresh interpreter `gymnasium.make("mbrl:stlc/ACC-v0")` (Gymnasium imports the
module before the colon). Entry points are strings, as highway-env and gymnasium-robotics
register theirs, so registering imports neither highway-env nor the env modules: that happens
in `make`. Linters that flag `import mbrl` as unused are answered by
`gymnasium.register_envs(mbrl)`, Gymnasium 1.x's idiom for it.

This table is the one home of each id's entry point, keyword arguments and time limit; the env
modules (`mbrl/envs/acc.py`, `mbrl/envs/parking.py`) read their ids and constants from here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

ACC_ID = "stlc/ACC-v0"
PARKING_ID = "stlc/Parking-v0"

# The paper ran highway-env's parking for 100 steps without walls; since highway-env 1.6
# `duration` counts seconds (0.2 s a step), so 20 s (mbrl/envs/parking.py says more).
PARKING_PAPER_CONFIG: dict[str, Any] = {"duration": 20, "add_walls": False}
PARKING_MAX_EPISODE_STEPS = 100
# The ACC env truncates itself after `duration` (20 s at 10 Hz); the limit makes the length
# visible to callers as `env.spec.max_episode_steps`.
ACC_MAX_EPISODE_STEPS = 200


@dataclass(frozen=True)
class EnvEntry:
    id: str
    entry_point: str
    max_episode_steps: int
    kwargs: dict[str, Any] = field(default_factory=dict)
    extra: str = "envs"  # the pip extra that `make` needs


ENVS: tuple[EnvEntry, ...] = (
    EnvEntry(ACC_ID, "mbrl.envs.acc:AccEnv", ACC_MAX_EPISODE_STEPS),
    EnvEntry(PARKING_ID, "mbrl.envs.parking:FastParkingEnv", PARKING_MAX_EPISODE_STEPS,
             {"config": PARKING_PAPER_CONFIG}),
)


def register_envs() -> None:
    """Register every id of `ENVS` with gymnasium; idempotent, imports no env module."""
    import gymnasium as gym

    for entry in ENVS:
        if entry.id not in gym.registry:
            gym.register(id=entry.id, entry_point=entry.entry_point,
                         max_episode_steps=entry.max_episode_steps,
                         kwargs={k: dict(v) if isinstance(v, dict) else v
                                 for k, v in entry.kwargs.items()})
