"""From a Gymnasium env's spaces to what the planner and the model need, for any env.

What goes in: an observation space and an action space.
What comes out:

- `state_layout(space)`: the model state as `(key, size)` blocks. A Box observation is one
  block `obs` (flattened); a Dict of Boxes is one block per key, in the Dict's order. Signals
  name their entries as `obs[i]` or `key[i]` (schema `source`s).
- `ActionMap.of(space)`: the planner's continuous box and the maps from a point of it to what
  `env.step` takes (`env_action`) and to what the dynamics model is fed (`model_action`):
  - `Box(low, high, shape)` with finite bounds: the box itself (flattened), clipped;
  - `Discrete(n)` (n >= 2, any `start`): the planner searches `a` in `[-1, 1]`, cut into n equal
    bins, bin k (`start + k` for the env) holding the point `-1 + 2k / (n - 1)`; the env gets
    the index of the nearest point (a tie goes to the lower index), the model gets that point,
    so it learns from the action the env applied, never from one it cannot tell apart. For
    n = 2: `a > 0` pushes `1`, else `0`, and the model sees -1 or +1 (CartPole's mapping).

Anything else (unbounded Box actions, MultiDiscrete, MultiBinary, Tuple, nested Dicts,
non-Box observation entries) raises `UnsupportedSpaceError`, which says what is supported.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

SUPPORTED = ("observations: a Box, or a Dict whose entries are Boxes; actions: a Box with finite "
             "bounds, or Discrete(n) with n >= 2")


class UnsupportedSpaceError(ValueError):
    """An env whose observation or action space the generic adapter cannot plan over."""


def _name(space: Any) -> str:
    return type(space).__name__


def state_layout(space: Any) -> tuple[tuple[str, int], ...]:
    """`(key, size)` blocks of the flat model state; `obs` for a Box observation."""
    from gymnasium import spaces

    if isinstance(space, spaces.Box):
        return (("obs", int(np.prod(space.shape))),)
    if isinstance(space, spaces.Dict):
        blocks = []
        for key, sub in space.spaces.items():
            if not isinstance(sub, spaces.Box):
                raise UnsupportedSpaceError(
                    f"observation entry `{key}` is a {_name(sub)} space; supported: {SUPPORTED}")
            blocks.append((str(key), int(np.prod(sub.shape))))
        return tuple(blocks)
    raise UnsupportedSpaceError(f"the observation space is a {_name(space)} space; "
                                f"supported: {SUPPORTED}")


def flatten_observation(obs: Any, layout: tuple[tuple[str, int], ...]) -> np.ndarray:
    """An observation as the flat float32 state of `layout`."""
    if layout and layout[0][0] == "obs" and len(layout) == 1 and not isinstance(obs, dict):
        return np.asarray(obs, dtype=np.float32).reshape(-1)
    return np.concatenate([np.asarray(obs[key], dtype=np.float32).reshape(-1)
                           for key, _ in layout])


@dataclass(frozen=True)
class ActionMap:
    """The planner's box `[low, high]` and how its points reach the env and the model.

    An adapter may narrow a Box (`dataclasses.replace(map, low=..., high=...)`: FetchReach drops
    its gripper dimension); points are then clipped to the narrowed box and passed on flat.
    """

    low: np.ndarray
    high: np.ndarray
    kind: str  # "box" or "discrete"
    shape: tuple[int, ...] = ()
    n: int = 0
    start: int = 0

    @classmethod
    def of(cls, space: Any) -> ActionMap:
        from gymnasium import spaces

        if isinstance(space, spaces.Box):
            low = np.asarray(space.low, dtype=np.float64).reshape(-1)
            high = np.asarray(space.high, dtype=np.float64).reshape(-1)
            if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
                raise UnsupportedSpaceError(
                    f"the action space {space} has infinite bounds, and the planner searches a "
                    "bounded box; give the env finite action bounds (e.g. a ClipAction or "
                    "RescaleAction wrapper); supported: " + SUPPORTED)
            return cls(low.astype(np.float32), high.astype(np.float32), "box",
                       tuple(space.shape))
        if isinstance(space, spaces.Discrete):
            n = int(space.n)
            if n < 2:
                raise UnsupportedSpaceError(f"the action space {space} has one action: there is "
                                            "nothing to plan")
            return cls(np.array([-1.0], np.float32), np.array([1.0], np.float32), "discrete",
                       n=n, start=int(space.start))
        raise UnsupportedSpaceError(f"the action space is a {_name(space)} space; "
                                    f"supported: {SUPPORTED}")

    def points(self) -> np.ndarray:
        """Discrete only: the model's value of each action, `-1 + 2k / (n - 1)`."""
        return np.linspace(-1.0, 1.0, self.n)

    def index(self, action: np.ndarray) -> int:
        """Discrete only: the bin of the first coordinate (ties to the lower index)."""
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        k = int(np.ceil((a + 1.0) / 2.0 * (self.n - 1) - 0.5))
        return min(max(k, 0), self.n - 1)

    def env_action(self, action: np.ndarray) -> Any:
        """What `env.step` receives for a point of the planner's box."""
        if self.kind == "discrete":
            return self.start + self.index(action)
        clipped = np.clip(np.asarray(action, dtype=np.float32).reshape(-1), self.low, self.high)
        # in the space's shape, unless the box was narrowed (`TaskAdapter._action_box`)
        return clipped.reshape(self.shape) if clipped.size == int(np.prod(self.shape)) else clipped

    def model_action(self, action: Any) -> Any:
        """What the dynamics model is fed: the action the env applies, as planner numbers."""
        if self.kind == "box":
            if isinstance(action, np.ndarray):
                return np.clip(action, self.low, self.high)
            import torch

            low = torch.as_tensor(self.low, dtype=action.dtype, device=action.device)
            high = torch.as_tensor(self.high, dtype=action.dtype, device=action.device)
            return torch.clamp(action, low, high)
        # the nearest of the n points, ties to the lower: k = ceil((a + 1)/2 (n - 1) - 1/2)
        steps = self.n - 1
        if isinstance(action, np.ndarray):
            k = np.clip(np.ceil((np.clip(action, -1, 1) + 1) / 2 * steps - 0.5), 0, steps)
            return (-1.0 + 2.0 * k / steps).astype(action.dtype)
        import torch

        kt = torch.clamp(torch.ceil((torch.clamp(action, -1, 1) + 1) / 2 * steps - 0.5), 0, steps)
        return (-1.0 + 2.0 * kt / steps).to(action.dtype)
