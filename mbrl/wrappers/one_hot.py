"""`OneHotObservation`: a Discrete(n) observation as n indicators, which a model can learn.

What goes in: an env whose observation space is `Discrete(n)` (FrozenLake, Taxi, CliffWalking).
What comes out: the same env observing `Box(0, 1, (n,))`, 1 at the state's index and 0
elsewhere; registered as `stlc/OneHot-v0`, which makes any such env by its id, so a schema can
name it without Python: `env = "stlc/OneHot-v0"`, `env_kwargs = { env_id = "FrozenLake-v1" }`
(what `mbrl init` offers for a Discrete observation).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class OneHotObservation(gym.ObservationWrapper[np.ndarray, Any, Any]):
    """Observe `Discrete(n)` (with its `start`) as a one-hot `Box(0, 1, (n,), float32)`."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, gym.spaces.Discrete):
            raise ValueError(f"OneHotObservation needs a Discrete observation, not {space}")
        self.n, self.start = int(space.n), int(space.start)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (self.n,), np.float32)

    def observation(self, observation: Any) -> np.ndarray:
        vector = np.zeros(self.n, dtype=np.float32)
        vector[int(observation) - self.start] = 1.0
        return vector


def make_one_hot(env_id: str, **kwargs: Any) -> gym.Env[Any, Any]:
    """`gymnasium.make(env_id, **kwargs)`, observed one-hot (the entry point of
    `stlc/OneHot-v0`)."""
    return OneHotObservation(gym.make(env_id, **kwargs))


__all__ = ["OneHotObservation", "make_one_hot"]
