"""The FLOP floor of a control step: the model's matrix work over the machine's measured rate.

What goes in: a dynamics model whose network is an `nn.Sequential` with `nn.Linear` layers
(`mbrl.model.DynamicsModel`), and the planner's settings (samples a generation, horizon H,
generations).
What comes out: the FLOPs of one control step's rollouts, the (M, K, N) of the matmul that sets
the rate, the single-thread rate of that matmul measured now, and the floor in milliseconds:
the time the step would take if every FLOP ran at that rate and nothing else cost anything.

The floor counts 2 x in x out per layer, sample, step and generation (the bias adds, the
activations and the state add are left out: they are memory passes, not FLOPs), and the rate
is `torch.mm` on the rollout's own widest hidden-to-hidden shape (samples x h @ h x h), timed
as one control step's worth of calls. `benchmarks/bench_planner.py` interleaves that timing
with the rows it compares; `mbrl reproduce` measures it once per task, beside its episodes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import torch

CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter, "cpu": time.process_time}
"""``wall``: elapsed time; ``cpu``: this process's CPU time (on a shared box, the time on a core
of its own, less the caches and memory bandwidth other jobs take)."""


def _linears(model: Any) -> list[torch.nn.Linear]:
    layers = [m for m in model.net if isinstance(m, torch.nn.Linear)]
    if not layers:
        raise ValueError("the model's network has no nn.Linear layer: no FLOP floor")
    return layers


def model_flops(model: Any, samples: int, H: int, iterations: int) -> int:
    """The matrix work of one control step: 2 x in x out per layer, sample, step, generation."""
    per_row = sum(2 * m.in_features * m.out_features for m in _linears(model))
    return int(per_row * samples * H * iterations)


def sgemm_shape(model: Any, samples: int) -> tuple[int, int, int]:
    """(M, K, N) of the rollout's matmul that sets the rate: the widest hidden-to-hidden layer
    (the first layer if there is none), `samples` rows."""
    layers = _linears(model)
    inner = layers[1:-1] or layers[:1]
    widest = max(inner, key=lambda m: m.in_features * m.out_features)
    return samples, widest.in_features, widest.out_features


def sgemm_step(shape: tuple[int, int, int], calls: int) -> Callable[..., None]:
    """One control step's worth (`calls` = H x iterations) of the rate-setting matmul."""
    M, K, N = shape
    generator = torch.Generator().manual_seed(0)
    a = torch.rand(M, K, generator=generator)
    b = torch.rand(K, N, generator=generator)
    out = torch.empty(M, N)

    def step(_: Any = None) -> None:
        for _ in range(calls):
            torch.mm(a, b, out=out)

    return step


def sgemm_rate(shape: tuple[int, int, int], calls: int, repeats: int = 5,
               clock: str = "cpu") -> float:
    """FLOP/s of `torch.mm` on `shape`: the median over `repeats` timings of `calls` calls
    (after one untimed warm-up), on the current torch thread setting."""
    now = CLOCKS[clock]
    step = sgemm_step(shape, calls)
    step()
    times = []
    for _ in range(max(repeats, 1)):
        t = now()
        step()
        times.append(now() - t)
    times.sort()
    median = times[len(times) // 2]
    M, K, N = shape
    return 2 * M * K * N * calls / max(median, 1e-12)


def floor_ms(model: Any, samples: int, H: int, iterations: int,
             rate: float | None = None, clock: str = "cpu") -> dict[str, float]:
    """The floor of one control step, with what it is made of: ``flops``, ``gflops_per_s``
    (measured now unless `rate` is given, in FLOP/s) and ``floor_ms``."""
    flops = model_flops(model, samples, H, iterations)
    if rate is None:
        rate = sgemm_rate(sgemm_shape(model, samples), H * iterations, clock=clock)
    return {"flops": float(flops), "gflops_per_s": rate / 1e9, "floor_ms": flops / rate * 1e3}
