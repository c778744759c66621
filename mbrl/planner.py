"""Receding-horizon MPC over a learned model, scored by an STL robustness kernel (Algorithm 2).

What goes in:
- `dynamics(states (N, S), actions (N, A)) -> next states (N, S)`: a batched, pure model step
  (gymnasium's `FuncEnv.transition` shape), called once per horizon step for a whole generation.
- `objective(trace (N, T, S)) -> (N,)`: robustness, higher is better; normally a compiled torch
  STL kernel over the predicted states. T = H + 1 (the current state, then H predictions), or
  K + H + 1 with `include_history=True`, the K executed states passed to `act` prepended, so
  `eventually`/`always` are judged over the whole episode rather than the look-ahead only.
- the action box, and one `PlanConfig` (`mbrl.config`): horizon H, generations per step,
  samples per generation, the optimiser and its options, the quality options below.

What comes out: `act(state, history) -> (A,)` float64, the first action of the best plan seen
(best robustness over every sample of every generation). `last_plan` keeps that plan, its
predicted trace and the best robustness per generation, for plots.

Each step the optimiser searches action sequences in the normalised box [-1, 1]^(H*A) (so one
step size fits every action dimension and pycma needs no per-coordinate transform) and starts
from the previous step's final mean shifted by one step, its last action repeated.

Options that refine the search (all off by default, docs/planner.md "Contract"):
- `elitism`: the previous step's best plan, shifted by one step, replaces one sample of the
  first generation, so a step's best plan is never worse under the model than the shifted one.
- `refine_std`: the last `refine_generations` generations sample around the best plan so far
  with that step size instead of asking the optimiser (a local search at no extra rollouts).
- `gradient_steps`: after the generations, Adam steps on the best plan with the objective's
  gradient through the model (autograd through `dynamics`, `action_map` and `objective`);
  the result is kept only where its robustness is higher, so the plan is never worse.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from mbrl.config import PlanConfig
from mbrl.optim import check_optimizer, make_optimizer

Dynamics = Callable[[Tensor, Tensor], Tensor]
Objective = Callable[[Tensor], Tensor]


@dataclass(frozen=True)
class PlanInfo:
    """Diagnostics of the last `act` call.

    Examples:
        >>> import numpy as np
        >>> from mbrl.config import PlanConfig
        >>> from mbrl.planner import MPCPlanner
        >>> planner = MPCPlanner(lambda s, a: s + 0.1 * a, lambda trace: trace[:, -1, 0], -1.0, 1.0,
        ...                      PlanConfig(horizon=4, iterations=2, samples=16, optimizer="cem"))
        >>> _ = planner.act(np.zeros(1))
        >>> info = planner.last_plan
        >>> info.actions.shape, info.trajectory.shape, len(info.best_per_generation)
        ((4, 1), (5, 1), 2)
    """

    actions: np.ndarray
    """(H, A) the best plan, in env action units; `actions[0]` was returned."""
    trajectory: np.ndarray
    """(T, S) the trace the objective scored for that plan (history, current state, predictions)."""
    robustness: float
    """The objective's value of that trace."""
    best_per_generation: tuple[float, ...]
    """The best robustness in each generation (convergence plots)."""


class MPCPlanner:
    """Sampling-based MPC: `iterations` generations of `samples` plans per control step.

    Every setting comes from one `PlanConfig` (`[plan]` of a run's config; the defaults
    without one): `horizon`, `iterations`, `samples`, `history` (`include_history`), the
    `optimizer` (a name of `mbrl.optim.OPTIMIZERS`: ``"cma"`` = pycma, ``"cma-vec"``,
    ``"cem"``) with its `options` (`[plan.options]`, checked against the optimiser's declared
    options), and the quality options below. `seed` is this planner's seed (default: the
    config's `plan_seed`; `mbrl.planning.make_planner` adds the episode's). `init_std` is
    the initial step size in the normalised action box (0.5 = a quarter of its width, pycma's
    usual advice).
    `action_map` (e.g. an adapter's `model_action`), if given, maps a whole generation's
    actions (H, N, A) in one call before the rollout, and `dynamics` receives them mapped: the
    same trace as mapping inside `dynamics`, for 1/H of the calls. The plan and the returned
    action stay in env units, unmapped.
    The optimiser of control step k is seeded from ``SeedSequence([seed, k])``, so an episode is
    reproducible for a fixed seed (>= 0) and `reset()` restarts the sequence.

    Quality options (off by default): `elitism` injects the previous step's best plan, shifted,
    as the first sample of the first generation; `refine_std` > 0 makes the last
    `refine_generations` generations (never the first) a local search around the best plan so
    far (the best plan itself first, then Gaussian steps of that size in the normalised box,
    clipped); `gradient_steps` Adam steps of
    size `gradient_lr` (normalised box) on the best plan follow the generations, through
    `action_map` and `dynamics`, and replace it only where the robustness rises.

    Examples:
        >>> import numpy as np
        >>> from mbrl.config import PlanConfig
        >>> from mbrl.planner import MPCPlanner
        >>> # a 1-D integrator x' = x + 0.1 a; the objective: where x ends after the horizon
        >>> planner = MPCPlanner(lambda s, a: s + 0.1 * a, lambda trace: trace[:, -1, 0], -1.0, 1.0,
        ...                      PlanConfig(horizon=5, iterations=3, samples=32, optimizer="cem"))
        >>> action = planner.act(np.zeros(1))
        >>> action.shape, planner.last_plan.robustness > 0    # better than standing still
        ((1,), True)
    """

    def __init__(
        self,
        dynamics: Dynamics,
        objective: Objective,
        action_low: float | Sequence[float] | np.ndarray,
        action_high: float | Sequence[float] | np.ndarray,
        config: PlanConfig | None = None,
        *,
        seed: int | None = None,
        action_map: Callable[[Tensor], Tensor] | None = None,
        device: str | torch.device = "cpu",
        dtype: torch.dtype = torch.float32,
    ) -> None:
        config = PlanConfig() if config is None else config
        horizon, iterations, samples = config.horizon, config.iterations, config.samples
        seed = config.plan_seed if seed is None else seed
        refine_std, refine_generations = config.refine_std, config.refine_generations
        gradient_steps, gradient_lr = config.gradient_steps, config.gradient_lr
        low = np.atleast_1d(np.asarray(action_low, dtype=np.float64))
        high = np.atleast_1d(np.asarray(action_high, dtype=np.float64))
        if low.shape != high.shape or low.ndim != 1:
            raise ValueError(f"action bounds disagree: low {low.shape}, high {high.shape}")
        if not np.all(np.isfinite(low) & np.isfinite(high) & (low < high)):
            raise ValueError("action bounds must be finite with low < high")
        for name, value in (("horizon", horizon), ("iterations", iterations)):
            if value < 1:
                raise ValueError(f"{name} must be at least 1, got {value}")
        if samples < 2:
            raise ValueError(f"samples must be at least 2, got {samples}")
        if seed < 0:
            raise ValueError(f"seed must be non-negative, got {seed}")
        if gradient_steps < 0:
            raise ValueError(f"gradient_steps must be non-negative, got {gradient_steps}")
        if not (math.isfinite(gradient_lr) and gradient_lr > 0):
            raise ValueError(f"gradient_lr must be positive, got {gradient_lr}")
        if refine_generations < 1:
            raise ValueError(f"refine_generations must be at least 1, got {refine_generations}")
        if not (math.isfinite(refine_std) and refine_std >= 0):
            raise ValueError(f"refine_std must be non-negative, got {refine_std}")
        self.config = config
        self.dynamics, self.objective, self.action_map = dynamics, objective, action_map
        self.action_low, self.action_high = low, high
        self.action_dim = low.size
        self.horizon, self.iterations, self.samples = int(horizon), int(iterations), int(samples)
        self.optimizer, self.optimizer_options = config.optimizer, dict(config.options)
        self.seed, self.include_history = int(seed), config.history
        self.init_std = config.init_std
        self.device, self.dtype = torch.device(device), dtype
        self.elitism, self.refine_std = config.elitism, float(refine_std)
        self.refine_generations = int(refine_generations)
        self.gradient_steps, self.gradient_lr = int(gradient_steps), float(gradient_lr)
        if config.particles < 0:
            raise ValueError(f"particles must be non-negative, got {config.particles}")
        self.particles = max(1, int(config.particles))  # 0 (the model's choice) means 1 here
        self._scale = torch.as_tensor((high - low) / 2, dtype=dtype, device=self.device)
        self._centre = torch.as_tensor((high + low) / 2, dtype=dtype, device=self.device)
        check_optimizer(config.optimizer, config.options)  # fail now, not at the first step
        self.last_plan: PlanInfo | None = None
        self._buffers: dict[str, Tensor] = {}
        self.reset()

    def reset(self) -> None:
        """Forget the warm start and restart the seed sequence (call at each episode start)."""
        self._warm = np.zeros(self.horizon * self.action_dim)  # the box centre
        self._elite: np.ndarray | None = None  # the last best plan, shifted (`elitism`)
        self._step = 0
        self.last_plan = None

    @torch.inference_mode()
    def act(self, state: np.ndarray, history: np.ndarray | None = None) -> np.ndarray:
        """Plan from `state` (S,) and return the first action (A,) of the best plan.

        `history` (K, S): the executed states before `state`, oldest first (not `state` itself);
        used only with `include_history=True`.
        """
        s0 = torch.as_tensor(np.asarray(state), dtype=self.dtype, device=self.device).flatten()
        prefix = self._prefix(history, s0.numel())
        H, A, N = self.horizon, self.action_dim, self.samples
        opt = make_optimizer(
            self.optimizer, self._warm, self.init_std, N, lower=-1.0, upper=1.0,
            seed=self._step_seed(), options=self.optimizer_options,
        )
        best_score, best_u, best_trace = -np.inf, np.zeros(H * A), None
        per_generation = []
        K = 0 if prefix is None else prefix.shape[0]
        P = self.particles
        trace = self._buffer("trace", (P * N, K + H + 1, s0.numel()))
        actions = self._buffer("actions", (H, N, A))
        for generation in range(self.iterations):
            u = opt.ask()
            if generation == 0 and self.elitism and self._elite is not None:
                # the candidate stays the tensor `ask` returned, as `tell` needs
                u[0] = torch.from_numpy(self._elite)
            if self.refine_std > 0 and generation >= max(
                    1, self.iterations - self.refine_generations):
                u.copy_(torch.from_numpy(self._around(best_u, N, generation)))
            self._to_actions(u.to(self.device, self.dtype).view(N, H, A).transpose(0, 1),
                             out=actions)
            fed = actions if self.action_map is None else self.action_map(actions)
            if P > 1:  # particle-major: row p * N + n is candidate n's particle p
                fed = fed.repeat(1, P, 1)
            self._rollout(s0, fed, prefix, trace)
            score = self.objective(trace)
            if score.shape != (P * N,):
                raise ValueError(f"objective returned shape {tuple(score.shape)}, expected "
                                 f"({P * N},)")
            # A diverging rollout (NaN) must lose; +-inf are real robustness values (a satisfied
            # or violated bool spec) and keep their order.
            score = score.to(torch.float64)
            score = torch.where(torch.isnan(score), -math.inf, score)
            if P > 1:  # the mean over a candidate's particles (+inf and -inf: it loses)
                score = score.view(P, N).mean(0)
                score = torch.where(torch.isnan(score), -math.inf, score)
            i = int(torch.argmax(score))
            per_generation.append(float(score[i]))
            # the first generation always sets a plan, even when every score is -inf (a
            # violated bool spec) or NaN (a diverging model): there is always an action
            if best_trace is None or per_generation[-1] > best_score:
                best_score, best_u = per_generation[-1], u[i].numpy().copy()
                best_trace = trace[i].clone()  # not a view that keeps all N traces alive
            opt.tell(u, -score.cpu())
        if best_trace is None:  # unreachable: iterations >= 1 is checked in __init__
            raise RuntimeError("the planner ran no generation")
        if self.gradient_steps:
            refined = self._gradient_refine(s0, prefix, best_u)
            if refined is not None and refined[1] > best_score:
                best_u, best_score, best_trace = refined
        if self.elitism:
            self._elite = self._shifted(best_u)
        self._warm = self._shifted(opt.mean)
        self._step += 1
        plan = self._to_actions(torch.as_tensor(best_u, dtype=self.dtype).view(H, A))
        plan_np: np.ndarray = plan.cpu().numpy().astype(np.float64)
        self.last_plan = PlanInfo(plan_np, best_trace.cpu().numpy(), best_score,
                                  tuple(per_generation))
        return np.array(plan_np[0])

    def _step_seed(self) -> int:
        # Independent, reproducible streams per (seed, step); fits numpy's 32-bit legacy seeds.
        return int(np.random.SeedSequence([self.seed, self._step]).generate_state(1)[0])

    def _around(self, centre: np.ndarray, n: int, generation: int) -> np.ndarray:
        """`n` normalised plans around `centre` (`refine_std`), clipped into the box; the first
        is `centre` itself. Seeded by the control step and generation, like the optimiser."""
        rng = np.random.default_rng(
            np.random.SeedSequence([self.seed, self._step, 1, generation]))
        samples = centre + self.refine_std * rng.standard_normal((n, centre.size))
        samples[0] = centre
        around: np.ndarray = np.clip(samples, -1.0, 1.0)
        return around

    def _gradient_refine(self, s0: Tensor, prefix: Tensor | None,
                         start: np.ndarray) -> tuple[np.ndarray, float, Tensor] | None:
        """`gradient_steps` Adam steps (`gradient_lr`, in the normalised box) from the plan
        `start` (H*A,), ascending the objective's gradient through `action_map` and the model,
        each step clamped into [-1, 1]. Returns the best plan scored after `start` with its
        robustness and trace, or None (no step taken: a zero or non-finite gradient, as behind
        a sign-mapped discrete action)."""
        H, A = self.horizon, self.action_dim
        K = 0 if prefix is None else prefix.shape[0]
        best: tuple[np.ndarray, float, Tensor] | None = None
        # `act` runs in inference mode, whose tensors autograd cannot record: copies here
        with torch.inference_mode(False), torch.enable_grad():
            s0 = s0.clone()
            prefix = None if prefix is None else prefix.clone()
            u = torch.tensor(start, dtype=self.dtype, device=self.device).view(H, 1, A)
            u.requires_grad_(True)
            adam = torch.optim.Adam([u], lr=self.gradient_lr)
            for step in range(self.gradient_steps + 1):
                actions = self._centre + self._scale * u
                fed = actions if self.action_map is None else self.action_map(actions)
                trace = self._rollout(s0, fed, prefix, torch.empty(
                    (1, K + H + 1, s0.numel()), dtype=self.dtype, device=self.device))
                score = self.objective(trace)
                value = float(score.detach().to(torch.float64).reshape(-1)[0])
                if step > 0 and not math.isnan(value) and (best is None or value > best[1]):
                    best = (u.detach().cpu().numpy().astype(np.float64).ravel(), value,
                            trace[0].detach().clone())
                if step == self.gradient_steps or not score.requires_grad:
                    break
                (grad,) = torch.autograd.grad(score.sum(), u, allow_unused=True)
                if grad is None or not bool(torch.isfinite(grad).all()) or not bool(grad.any()):
                    break
                u.grad = -grad  # Adam minimises
                adam.step()
                with torch.no_grad():
                    u.clamp_(-1.0, 1.0)
        return best

    def _prefix(self, history: np.ndarray | None, state_dim: int) -> Tensor | None:
        if not self.include_history or history is None or len(history) == 0:
            return None
        h = torch.as_tensor(np.asarray(history), dtype=self.dtype, device=self.device)
        if h.ndim != 2 or h.shape[1] != state_dim:
            raise ValueError(f"history must be (K, {state_dim}), got {tuple(h.shape)}")
        return h

    def _to_actions(self, u: Tensor, out: Tensor | None = None) -> Tensor:
        u = u.to(self._scale.device)
        if out is None:
            return self._centre + self._scale * u
        return torch.mul(u, self._scale, out=out).add_(self._centre)

    def _buffer(self, name: str, shape: tuple[int, ...]) -> Tensor:
        """A tensor kept across generations and control steps (reallocated when the shape
        changes: the history grows). The objective reads the trace during its call only."""
        buffer = self._buffers.get(name)
        if buffer is None or buffer.shape != shape:
            buffer = self._buffers[name] = torch.empty(shape, dtype=self.dtype,
                                                       device=self.device)
        return buffer

    def _rollout(self, s0: Tensor, actions: Tensor, prefix: Tensor | None,
                 trace: Tensor) -> Tensor:
        """Fill `trace` (N, K + H + 1, S): prefix, current state, then one batched model call
        per step on `actions` (H, N, A), time-major so that each step's actions are one
        contiguous block."""
        H, N, _ = actions.shape
        K = 0 if prefix is None else prefix.shape[0]
        if prefix is not None:
            trace[:, :K] = prefix
        state = s0.expand(N, -1)
        trace[:, K] = state
        for t in range(H):
            state = self.dynamics(state, actions[t])
            if state.shape != (N, s0.numel()):
                raise ValueError(
                    f"dynamics returned shape {tuple(state.shape)}, expected ({N}, {s0.numel()})")
            trace[:, K + t + 1] = state
        return trace

    def _shifted(self, mean: np.ndarray) -> np.ndarray:
        plan = mean.reshape(self.horizon, self.action_dim)
        shifted: np.ndarray = np.concatenate([plan[1:], plan[-1:]]).ravel()
        return shifted
