"""A gymnasium wrapper that scores the episode so far with a compiled STL spec.

What goes in: any gymnasium env, a compiled numpy kernel (`stlc.compile(spec)`), and a function
from an observation to the spec's signal row `(S_signals,)` in schema order; or just a task name
(`RobustnessWrapper.for_task("cartpole")`), which takes all three from the task adapter.
What comes out: the same env, whose `info["robustness"]` after every step is the robustness at
t = 0 of the trajectory so far (the initial observation included), and whose reward is, by
`reward=`:

- `"env"` (default): the env's own reward, untouched (robustness only in `info`);
- `"robustness"`: the robustness so far, every step (dense, but not a sum: its return is not a
  robustness);
- `"delta"`: the change of the robustness so far since the previous step, so the return of an
  episode telescopes to `rho(whole episode) - rho(initial state)`; this is the one to use with
  return-maximising model-free learners (stable-baselines3, CleanRL).

`info["env_reward"]` always keeps the env's own reward. STL robustness scores a whole trace, so
each step re-evaluates the kernel on the prefix: O(T) per step, fine for episodes of hundreds
of steps.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

REWARD_MODES = ("env", "robustness", "delta")


class RobustnessWrapper(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    def __init__(self, env: gym.Env[Any, Any], kernel: Callable[[np.ndarray], Any],
                 signals: Callable[[Any], np.ndarray], *, reward: str = "env") -> None:
        gym.utils.RecordConstructorArgs.__init__(self, kernel=kernel, signals=signals,
                                                 reward=reward)
        gym.Wrapper.__init__(self, env)
        if reward not in REWARD_MODES:
            raise ValueError(f"reward must be one of {', '.join(REWARD_MODES)}, not {reward!r}")
        self.kernel, self.signals_of, self.reward_mode = kernel, signals, reward
        self._rows: list[np.ndarray] = []
        self._last = 0.0

    @classmethod
    def for_task(cls, task: str, env: gym.Env[Any, Any] | None = None, *, spec: str = "",
                 reward: str = "env") -> RobustnessWrapper:
        """Wrap `env` (default: the task's own env) with the task's shipped spec."""
        from mbrl.envs import get_adapter
        from mbrl.evaluate import compile_kernel

        adapter = get_adapter(task)
        kernel = compile_kernel(adapter, spec, "numpy")
        return cls(env if env is not None else adapter.make_env(),
                   kernel, lambda obs: adapter.signals(adapter.state_from_obs(obs)),
                   reward=reward)

    def robustness(self) -> float:
        """Robustness at t = 0 of the episode so far."""
        return float(self.kernel(np.stack(self._rows).astype(np.float64)))

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._rows = [np.asarray(self.signals_of(obs), dtype=np.float64)]
        self._last = self.robustness()
        return obs, {**info, "robustness": self._last}

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, env_reward, terminated, truncated, info = self.env.step(action)
        self._rows.append(np.asarray(self.signals_of(obs), dtype=np.float64))
        rho = self.robustness()
        if self.reward_mode == "robustness":
            reward: SupportsFloat = rho
        elif self.reward_mode == "delta":
            reward = rho - self._last
        else:
            reward = env_reward
        self._last = rho
        return obs, reward, terminated, truncated, {**info, "robustness": rho,
                                                    "env_reward": env_reward}
