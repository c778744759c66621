"""`RobustnessWrapper`: a Gymnasium wrapper that scores the episode so far with a compiled spec.

What goes in: any Gymnasium env, a compiled numpy kernel (`stlc.compile(spec)`), and a function
from an observation to the spec's signal row `(S,)` in schema order; or just a task name
(`RobustnessWrapper.for_task("cartpole")`), which takes all three from the task adapter.
What comes out: the same env (same spaces, same observations), whose `info["robustness"]`
after `reset` and every `step` is the robustness at t = 0 of the trajectory so far (the initial
observation included), and whose reward is, by `reward=`:

- `"env"` (default): the env's own reward, untouched (robustness only in `info`);
- `"robustness"`: the robustness so far, every step (dense, but not a sum: its return is not a
  robustness);
- `"delta"`: the change of the robustness so far since the previous step, so the return of an
  episode telescopes to `rho(whole episode) - rho(initial state)`; this is the one to use with
  return-maximising model-free learners (stable-baselines3, CleanRL; `examples/ppo_cartpole.py`).

`info["env_reward"]` always keeps the env's own reward. STL robustness scores a whole trace; with
a compiled kernel the wrapper keeps a streaming monitor of its spec (`kernel.monitor(first_only=
True)`, docs/monitor.md) and asks it for the robustness of the episode so far, so a step costs
O(the spec's windows), whatever the episode's length. Any other function of the trace is
re-evaluated on the whole prefix every step (O(T) a step).

    >>> import gymnasium as gym, stlc
    >>> from mbrl.wrappers import RobustnessWrapper
    >>> spec = stlc.check(stlc.parse(
    ...     "signal x: float\\nsignal v: float\\nspec stay = always (abs(x) < 2.4)")).spec("stay")
    >>> env = RobustnessWrapper(gym.make("CartPole-v1"), stlc.compile(spec),
    ...                         signals=lambda obs: obs[:2], reward="delta")
    >>> obs, info = env.reset(seed=0)
    >>> round(info["robustness"], 4)
    2.3863
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Generic, Literal, SupportsFloat, TypeVar, get_args

import gymnasium as gym
import numpy as np

ObsType = TypeVar("ObsType")
ActType = TypeVar("ActType")

RewardMode = Literal["env", "robustness", "delta"]
"""What `RobustnessWrapper` returns as the reward (the module docstring says each).

Examples:
    >>> import typing
    >>> from mbrl.wrappers import RewardMode
    >>> typing.get_args(RewardMode)
    ('env', 'robustness', 'delta')
"""
REWARD_MODES: tuple[str, ...] = get_args(RewardMode)
"""The reward modes by name, for a command line's `choices` or a config check.

Examples:
    >>> from mbrl.wrappers import REWARD_MODES
    >>> REWARD_MODES
    ('env', 'robustness', 'delta')
"""


class RobustnessWrapper(gym.Wrapper[ObsType, ActType, ObsType, ActType],
                        gym.utils.RecordConstructorArgs, Generic[ObsType, ActType]):
    """Add the spec's robustness of the episode so far to `info` (and, if asked, the reward).

    Args:
        env: the env to wrap; its observations pass through unchanged.
        kernel: a compiled kernel (`stlc.compile(spec)`, any backend: the wrapper streams its
            spec through a numpy monitor), or any function from a `(T, S)` float64 trace to
            the robustness at t = 0 (called on the whole prefix every step).
        signals: observation -> the `(S,)` signal row in the spec's schema order.
        reward: `"env"`, `"robustness"` or `"delta"` (see the module docstring).

    Examples:
        >>> from mbrl.wrappers import RobustnessWrapper
        >>> env = RobustnessWrapper.for_task("cartpole", reward="delta")  # its shipped spec
        >>> obs, info = env.reset(seed=0)
        >>> round(info["robustness"], 4)
        0.0863
        >>> obs, reward, terminated, truncated, info = env.step(0)
        >>> sorted(info)
        ['env_reward', 'robustness']
    """

    def __init__(self, env: gym.Env[ObsType, ActType], kernel: Callable[[np.ndarray], Any],
                 signals: Callable[[ObsType], Any], *, reward: RewardMode = "env") -> None:
        if reward not in REWARD_MODES:
            raise ValueError(f"reward must be one of {', '.join(REWARD_MODES)}, not {reward!r}")
        gym.utils.RecordConstructorArgs.__init__(self, kernel=kernel, signals=signals,
                                                 reward=reward)
        gym.Wrapper.__init__(self, env)
        self.kernel, self.signals_of, self.reward_mode = kernel, signals, reward
        # A compiled kernel (`stlc.Kernel`) has a monitor; a plain function keeps the rows.
        self._monitor_of: Callable[[], Any] | None = None
        if callable(getattr(kernel, "monitor", None)) and hasattr(kernel, "spec"):
            self._monitor_of = lambda: kernel.monitor(first_only=True)  # type: ignore[attr-defined]
        self._monitor: Any = None
        self._final: float | None = None  # the robustness, once no later step can change it
        self._rows: list[np.ndarray] = []
        self._last = 0.0

    @classmethod
    def for_task(cls, task: str, env: gym.Env[Any, Any] | None = None, *, spec: str = "",
                 reward: RewardMode = "env") -> RobustnessWrapper[Any, Any]:
        """Wrap `env` (default: the task's own env) with the task's shipped spec `spec`."""
        from mbrl.envs import get_adapter
        from mbrl.evaluate import compile_kernel

        adapter = get_adapter(task)
        kernel = compile_kernel(adapter, spec, "numpy")
        return RobustnessWrapper(env if env is not None else adapter.make_env(),
                                 kernel, lambda obs: adapter.signals(adapter.state_from_obs(obs)),
                                 reward=reward)

    def robustness(self) -> float:
        """Robustness at t = 0 of the episode so far (call after `reset`)."""
        if self._monitor is not None:
            if self._final is not None:
                return self._final
            return float(self._monitor.provisional()[0])
        if not self._rows:
            raise RuntimeError("call reset() before asking for the robustness")
        return float(self.kernel(np.stack(self._rows)))

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[ObsType, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        if self._monitor_of is not None:
            self._monitor, self._final = self._monitor_of(), None
        else:
            self._rows = []
        self._record(obs)
        self._last = self.robustness()
        return obs, {**info, "robustness": self._last}

    def step(self, action: ActType) -> tuple[ObsType, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, env_reward, terminated, truncated, info = self.env.step(action)
        self._record(obs)
        rho = self.robustness()
        reward: SupportsFloat
        if self.reward_mode == "robustness":
            reward = rho
        elif self.reward_mode == "delta":
            reward = rho - self._last
        else:
            reward = env_reward
        self._last = rho
        return obs, reward, terminated, truncated, {**info, "robustness": rho,
                                                    "env_reward": env_reward}

    def _record(self, obs: ObsType) -> None:
        row = np.asarray(self.signals_of(obs), dtype=np.float64).reshape(-1)
        if self._monitor is None:
            self._rows.append(row)
            return
        final = self._monitor.push(row[None])
        if final.shape[0]:
            self._final = float(final[0])
