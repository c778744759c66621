"""Benchmark of stlc's robustness kernels against rtamt, argus and stlcg++ (issue 3).

What goes in: command-line options (`--quick` for tiny sizes, `--json OUT`, `--rounds N`).
What comes out: a markdown report on stdout: machine and versions, then a table of every
library x workload with its median time and ratio to the floor (a bare numpy `min` over the
same trace array), and a check that every library's values match stlc's, comparing like with
like (see benchmarks/README.md). `--json` writes every measured cell.

Workloads (same seeded data for every library):

- W1  MPC batch: B=1000, T=11, the shipped cartpole spec G(|x| < 0.1 and |theta| < 12 deg),
      robustness at t = 0.
- W2  long trace: T=1e6, G[0,w](x < 0.5) and F[0,w/2](y > 0.2), the whole robustness
      signal, for w = 10, 100, 1000 (w = 100 is the issue's formula).
- W3  until: T=1e5, (x > 0) U[0,20] (y > 0.5), whole signal.
- W4  ACC batch: B=500, T=3, the shipped acc spec F(G(d_rel > 15 and d_rel < 50)), at t = 0.
- W1 backward: torch gradient of the summed W1 robustness w.r.t. the trace.

Input forms (issue 17; `--only forms`): W1 and W2 w=100 at T = 1e5 and 1e6 again, each stlc
backend given the same data as every form a kernel takes (`FORMS`: the float64 array, a
mapping of separate arrays, both in float32, a strided view, one trace without a batch axis),
so that no form can fall off the compiled path unnoticed. Each form's values are checked
against the array's.

Cost linear in T (issue 17; `--only scaling`, not part of a plain run): W2 w=100 and W3 at
T = 1e5, 1e6, 1e7 (B = 1) for the three stlc backends, each cell in a fresh process: ns per
step, its ratio to the smallest T's, and the peak resident memory beyond input and output.

The W1 backward is timed as a planner runs it (`measure_backward`) and printed for every
round beside its own forward, W1's forward and a do-nothing `autograd.Function`'s backward.

Run:  nice -n 10 .venv/bin/python benchmarks/bench_kernels.py --rounds 2 --json bench.json
"""

from __future__ import annotations

import os

# Every library runs on one thread, so they are compared core for core and a second core
# (busy with other users on the shared machine) cannot help one of them. Must precede the
# numpy/torch imports, which read these once.
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from dataclasses import asdict, dataclass, field, replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

if __package__ in (None, ""):  # run as a script: make `benchmarks.peers` importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import stlc  # noqa: E402
from benchmarks import peers  # noqa: E402
from stlc import ast, operators  # noqa: E402
from stlc.kernel import Backend  # noqa: E402
from stlc.program import Spec  # noqa: E402
from stlc.schema import shipped_specs_dir  # noqa: E402

THREADS = 1
SEED = 20240607
LIBRARIES = ("floor", "stlc-numpy", "stlc-torch", "stlc-numba", *(p.name for p in peers.PEERS))


# --------------------------------------------------------------------------------------------
# Workloads
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Workload:
    key: str
    title: str
    spec: Spec
    batch: int
    steps: int
    whole_signal: bool
    """True: the answer is the robustness signal (B, T); False: robustness at t = 0 (B,)."""
    make_trace: Callable[[np.random.Generator, int, int], np.ndarray]
    """(rng, B, T) -> trace (B, T, S) in schema order, float64."""
    backward: bool = False
    """Time the torch gradient of the summed robustness instead of the forward pass."""


def _cartpole_states(rng: np.random.Generator, b: int, t: int) -> np.ndarray:
    # Spreads chosen so that roughly half the traces satisfy the spec.
    scale = np.array([0.04, 0.3, 0.05, 0.5])
    return np.asarray(rng.standard_normal((b, t, 4)) * scale)


def _acc_states(rng: np.random.Generator, b: int, t: int) -> np.ndarray:
    trace = rng.standard_normal((b, t, 6))
    trace[..., 3] = rng.uniform(5.0, 60.0, (b, t))  # d_rel, around the [15, 50] band
    return trace


def _long_waves(rng: np.random.Generator, b: int, t: int) -> np.ndarray:
    # Slow waves plus noise: the windowed min/max move along the trace instead of sitting at
    # the global extreme, so the value check sees varied numbers.
    steps = np.arange(t)
    x = 0.5 + 0.4 * np.sin(steps / 157.0) + 0.1 * rng.standard_normal((b, t))
    y = 0.2 + 0.4 * np.cos(steps / 211.0) + 0.1 * rng.standard_normal((b, t))
    return np.stack([x, y], axis=-1)


def _until_waves(rng: np.random.Generator, b: int, t: int) -> np.ndarray:
    steps = np.arange(t)
    x = np.sin(steps / 7.0) + 0.3 * rng.standard_normal((b, t))
    y = np.cos(steps / 11.0) + 0.3 * rng.standard_normal((b, t))
    return np.stack([x, y], axis=-1)


def shipped_spec(task: str, name: str) -> Spec:
    return stlc.load(shipped_specs_dir() / f"{task}.stl").spec(name)


def inline_spec(name: str, text: str, signals: Sequence[str]) -> Spec:
    source = "".join(f"signal {s}: float\n" for s in signals) + f"spec {name} = {text}\n"
    return stlc.check(stlc.parse(source, f"<{name}>")).spec(name)


def workloads(quick: bool) -> list[Workload]:
    """The issue's workloads; `quick` shrinks every size so the whole run takes seconds."""
    b1, b4, t2, t3 = (16, 8, 1_500, 300) if quick else (1000, 500, 1_000_000, 100_000)
    balance = shipped_spec("cartpole", "balance")
    out = [Workload("W1", "MPC batch, G(|x|<0.1 and |theta|<12deg) at t=0", balance,
                    b1, 11, False, _cartpole_states)]
    for w in (10, 100, 1000):
        spec = inline_spec(f"w2_{w}", f"G[0,{w}](x < 0.5) and F[0,{w // 2}](y > 0.2)",
                           ("x", "y"))
        out.append(Workload(f"W2 w={w}", f"long trace, G[0,{w}] and F[0,{w // 2}], signal",
                            spec, 1, t2, True, _long_waves))
    out.append(Workload("W3", "until, (x>0) U[0,20] (y>0.5), signal",
                        inline_spec("w3", "(x > 0) U[0,20] (y > 0.5)", ("x", "y")),
                        1, t3, True, _until_waves))
    out.append(Workload("W4", "ACC batch, F(G(d_rel>15 and d_rel<50)) at t=0",
                        shipped_spec("acc", "follow"), b4, 3, False, _acc_states))
    out.append(Workload("W1 backward", "torch gradient of W1", balance, b1, 11, False,
                        _cartpole_states, backward=True))
    return out


# --------------------------------------------------------------------------------------------
# Timing
# --------------------------------------------------------------------------------------------


@dataclass
class Timing:
    median_s: float
    samples: int
    """Timed samples after the warm-up; 0 means the warm-up call itself is the only run."""
    number: int
    """Calls per sample (the sample time is divided by it)."""


@dataclass(frozen=True)
class Budget:
    min_sample_s: float
    """Each sample loops the call until it lasts at least this long (timer resolution)."""
    repeats: int
    """Timed samples per cell, when the budget allows."""
    budget_s: float
    """At most this much time per cell after the warm-up; slow peers get fewer samples."""
    clock: str = "cpu"
    """"cpu": this process's CPU time (`time.process_time`), which time spent waiting for a
    core on a shared machine does not inflate; "wall": `time.perf_counter`."""

    @property
    def now(self) -> Callable[[], float]:
        return time.process_time if self.clock == "cpu" else time.perf_counter


FULL = Budget(min_sample_s=0.05, repeats=7, budget_s=30.0)
QUICK = Budget(min_sample_s=0.001, repeats=3, budget_s=0.2)


def measure(call: Callable[[], Any], budget: Budget) -> Timing:
    """Median seconds per call: a warm-up call (first-use costs such as a JIT compile), one
    timed call to size the samples, then timeit-style looped samples."""
    now = budget.now
    call()
    start = now()
    call()
    warm = now() - start
    number = max(1, min(100_000, math.ceil(budget.min_sample_s / max(warm, 1e-9))))
    samples = min(budget.repeats, int(budget.budget_s // (warm * number)))
    if samples == 0:
        return Timing(warm, 0, 1)
    times = []
    for _ in range(samples):
        start = now()
        for _ in range(number):
            call()
        times.append((now() - start) / number)
    return Timing(float(np.median(times)), samples, number)


def measure_backward(forward: Callable[[], Any], budget: Budget) -> Timing:
    """Median seconds of `.backward()` alone, in the order a planner runs it: each call
    builds its graph (untimed), runs the backward (timed on its own) and drops the graph and
    the gradient before the next, so gradient memory is recycled as it is in a loop of
    gradient steps. The cost of reading the clock twice, measured in the same sample, is
    taken off. (Keeping every sample's graphs alive instead makes each gradient fresh memory
    that the kernel has to fault in: that measures the allocator, not the backward.)"""
    now = budget.now
    forward().backward()  # first-use costs (a JIT compile of the reverse pass)
    out = forward()
    start = now()
    out.backward()
    warm = now() - start
    del out
    number = max(1, min(10_000, math.ceil(budget.min_sample_s / max(warm, 1e-9))))
    samples = max(1, min(budget.repeats, int(budget.budget_s // (3 * warm * number))))
    times = []
    for _ in range(samples):
        spent = clock = 0.0
        for _ in range(number):
            out = forward()
            start = now()
            out.backward()
            spent += now() - start
            del out
            start = now()
            clock += now() - start
        times.append(max(spent - clock, 0.0) / number)
    return Timing(float(np.median(times)), samples, number)


# --------------------------------------------------------------------------------------------
# Comparing values like with like
# --------------------------------------------------------------------------------------------


def nonstrict_until(node: ast.Node) -> ast.Node:
    """`f U g` rewritten so stlc's strict until computes the non-strict one.

    Non-strict: max over t' of min(g(t'), min f over [t, t']). That is the strict until of
    `f` and `f and g`, so a peer with non-strict until is compared with stlc on this formula.
    """
    match node:
        case ast.BinaryTemporal(op=operators.UNTIL, interval=iv, left=f, right=g):
            f2, g2 = nonstrict_until(f), nonstrict_until(g)
            return ast.BinaryTemporal(operators.UNTIL, iv, f2, ast.And(f2, g2))
        case ast.Not(operand=o):
            return ast.Not(nonstrict_until(o))
        case ast.Temporal(op=operators.ALWAYS | operators.EVENTUALLY as op, interval=iv,
                          operand=o):
            return ast.Temporal(op, iv, nonstrict_until(o))
        case ast.And(left=a, right=b):
            return ast.And(nonstrict_until(a), nonstrict_until(b))
        case ast.Or(left=a, right=b):
            return ast.Or(nonstrict_until(a), nonstrict_until(b))
        case ast.Implies(left=a, right=b):
            return ast.Implies(nonstrict_until(a), nonstrict_until(b))
    return node


def drop_upper_bounds(node: ast.Node) -> ast.Node:
    """The formula with every interval `[a, b]` widened to `[a, inf]`."""
    def widen(iv: ast.Interval | None) -> ast.Interval | None:
        return None if iv is None else ast.Interval(iv.lo, math.inf)

    match node:
        case ast.BinaryTemporal(op=operators.UNTIL, interval=iv, left=f, right=g):
            return ast.BinaryTemporal(operators.UNTIL, widen(iv), drop_upper_bounds(f),
                                      drop_upper_bounds(g))
        case ast.Temporal(op=operators.ALWAYS | operators.EVENTUALLY as op, interval=iv,
                          operand=o):
            return ast.Temporal(op, widen(iv), drop_upper_bounds(o))
        case ast.Not(operand=o):
            return ast.Not(drop_upper_bounds(o))
        case ast.And(left=a, right=b):
            return ast.And(drop_upper_bounds(a), drop_upper_bounds(b))
        case ast.Or(left=a, right=b):
            return ast.Or(drop_upper_bounds(a), drop_upper_bounds(b))
        case ast.Implies(left=a, right=b):
            return ast.Implies(drop_upper_bounds(a), drop_upper_bounds(b))
    return node


def bounded_horizon(node: ast.Node) -> int:
    """Steps past t that the formula's bounded windows reach (0 when none is bounded)."""
    own = 0
    if (isinstance(node, ast.Temporal | ast.BinaryTemporal)
            and node.op in (operators.ALWAYS, operators.EVENTUALLY, operators.UNTIL)
            and node.interval is not None and not math.isinf(node.interval.hi)):
        own = int(node.interval.hi)
    return own + max((bounded_horizon(c) for c in ast.children(node)), default=0)


@dataclass
class Match:
    status: str
    """"ok", "MISMATCH", "reference" or "n/a"."""
    detail: str = ""


def compare(got: np.ndarray, want: np.ndarray, dtype: type[np.floating[Any]]) -> Match:
    """Elementwise agreement, to the tolerance of the coarser precision (infinities exact)."""
    tol = 1e-5 if dtype == np.float32 else 1e-9
    if got.shape != want.shape:
        return Match("MISMATCH", f"shape {got.shape} != {want.shape}")
    close = np.isclose(got, want, rtol=tol, atol=tol)
    finite = np.isfinite(got) & np.isfinite(want)
    delta = float(np.max(np.abs(got - want)[finite], initial=0.0))
    if close.all():
        return Match("ok", f"{close.size} values, max |Δ| {delta:.1e}")
    bad = np.argwhere(~close)[0]
    return Match("MISMATCH", f"{(~close).sum()} of {close.size} values differ (max |Δ| "
                 f"{delta:.3g}; first at index {tuple(int(i) for i in bad)}: "
                 f"{got[tuple(bad)]:.6g} vs stlc {want[tuple(bad)]:.6g})")


# --------------------------------------------------------------------------------------------
# One cell: a library on a workload
# --------------------------------------------------------------------------------------------


@dataclass
class Cell:
    workload: str
    library: str
    median_s: float | None = None
    samples: int = 0
    number: int = 0
    ratio_floor: float | None = None
    ratio_forward: float | None = None
    """Backward cells: backward time over the same library's W1 forward time (no graph)."""
    graph_forward_s: float | None = None
    """Backward cells: median of the forward that builds the graph (leaf, kernel, sum)."""
    ratio_graph: float | None = None
    """Backward cells: backward time over `graph_forward_s`, its own forward."""
    engine_floor_s: float | None = None
    """Backward cells: the backward of a do-nothing `autograd.Function` of the same shapes
    (`autograd_floor`), timed the same way: what any single-node backward costs."""
    rounds: list[dict[str, float | None]] = field(default_factory=list)
    """Backward cells: every round's backward, forwards and ratios (`run`)."""
    match: Match = field(default_factory=lambda: Match("n/a"))
    note: str = ""
    """Why the cell has no time ("n/a: ..."), or how the comparison was restricted."""


def stlc_cell(work: Workload, trace: np.ndarray, backend: Backend, budget: Budget,
              reference: np.ndarray | None) -> tuple[Cell, np.ndarray]:
    """Time stlc on `work`; return the cell and stlc's whole signal (B, T) as float64."""
    kernel = stlc.compile(work.spec, backend=backend)
    cell = Cell(work.key, f"stlc-{backend}")
    if backend == "torch":
        import torch

        data: Any = torch.from_numpy(trace)
        as_numpy: Callable[[Any], np.ndarray] = lambda r: r.detach().cpu().numpy()  # noqa: E731
    else:
        data, as_numpy = trace, np.asarray
    if work.backward:
        def forward() -> Any:
            return kernel(data.detach().requires_grad_(True)).sum()
        timing = measure_backward(forward, budget)
        cell.graph_forward_s = measure(forward, budget).median_s
    else:
        call = kernel.signal if work.whole_signal else kernel
        timing = measure(lambda: call(data), budget)
    cell.median_s, cell.samples, cell.number = timing.median_s, timing.samples, timing.number
    signal = np.asarray(as_numpy(kernel.signal(data)), dtype=np.float64)
    if reference is None:
        cell.match = Match("reference")
    else:
        cell.match = compare(signal, reference, np.float64)
        if cell.match.status == "ok" and not work.whole_signal:
            # the t = 0 value has its own plan (numba: a fused loop): checked too
            at_zero = np.asarray(as_numpy(kernel(data)), dtype=np.float64)
            cell.match = compare(at_zero[..., None], reference[..., :1], np.float64)
    return cell, signal


def peer_cell(peer: peers.Peer, work: Workload, trace: np.ndarray, budget: Budget,
              memory_cap: float) -> tuple[Cell, np.ndarray | None]:
    """Time `peer` on `work`; return the cell and the peer's (B, T) values (None if n/a)."""
    cell = Cell(work.key, peer.name)
    missing = peers.import_error(peer)
    if missing is not None:
        cell.note = f"n/a: {missing}"
        return cell, None
    try:
        prepared = peer.prepare(work.spec.formula, work.spec.schema.names, trace,
                                memory_cap=memory_cap)
        timing = measure(prepared.run, budget)
        values = prepared.values(prepared.run())
    except peers.Unsupported as exc:
        cell.note = f"n/a: unsupported: {exc}"
        return cell, None
    except peers.NotRunnable as exc:
        cell.note = f"n/a: {exc}"
        return cell, None
    except MemoryError:
        cell.note = "n/a: out of memory"
        return cell, None
    cell.median_s, cell.samples, cell.number = timing.median_s, timing.samples, timing.number
    return cell, values


def check_peer(cell: Cell, peer: peers.Peer, work: Workload, values: np.ndarray,
               stlc_signal: Callable[[ast.Node], np.ndarray]) -> None:
    """Compare a peer's values with stlc's on the same semantics and the comparable steps."""
    formula = work.spec.formula
    notes = []
    if not peer.semantics.strict_until and nonstrict_until(formula) != formula:
        formula = nonstrict_until(formula)
        notes.append("non-strict until: checked against stlc on `f U (f and g)`")
    want = stlc_signal(formula)
    got = values
    if not work.whole_signal:
        got, want = got[:, :1], want[:, :1]
    elif not peer.semantics.clips_bounded_always and bounded_horizon(formula) > 0:
        keep = work.steps - bounded_horizon(formula)
        got, want = got[:, :keep], want[:, :keep]
        notes.append(f"pads windows past the end: checked on t < T-{bounded_horizon(formula)}")
    cell.match = compare(got, want, peer.semantics.dtype)
    if cell.match.status == "MISMATCH" and drop_upper_bounds(formula) != formula:
        # One bug explains argus 0.1.4 completely; say so when the data shows it.
        explained = stlc_signal(drop_upper_bounds(formula))
        if not work.whole_signal:
            explained = explained[:, :1]
        if compare(got, explained[:, :got.shape[1]], peer.semantics.dtype).status == "ok":
            notes.append("its values equal stlc's for the same formula with every upper "
                         "bound set to inf: the peer ignores bounded windows")
    cell.note = "; ".join(notes)


def stlcg_backward_cell(work: Workload, trace: np.ndarray, budget: Budget,
                        stlc_grad: np.ndarray) -> Cell:
    """stlcg++'s gradient of W1 (vmap over the batch), timed and checked against stlc's."""
    import torch

    cell = Cell(work.key, "stlcg++")
    batched = peers.Stlcg.batched(work.spec.formula, work.spec.schema.names)
    data = torch.from_numpy(trace.astype(np.float32))

    def forward() -> Any:
        return batched(data.detach().requires_grad_(True)).sum()

    timing = measure_backward(forward, budget)
    cell.median_s, cell.samples, cell.number = timing.median_s, timing.samples, timing.number
    cell.graph_forward_s = measure(forward, budget).median_s
    x = data.detach().requires_grad_(True)
    batched(x).sum().backward()
    assert x.grad is not None
    cell.match = compare(x.grad.numpy().astype(np.float64), stlc_grad, np.float32)
    cell.note = "gradient w.r.t. the trace checked against stlc-torch's"
    return cell


def autograd_floor(trace: np.ndarray, budget: Budget) -> float:
    """Median `.backward()` of `Function.apply(leaf).sum()` for an `autograd.Function` whose
    backward returns an uninitialised gradient of the trace's shape (which autograd keeps
    without a copy): the engine's fixed cost for a one-node graph, the least any backward of
    a `(B,)` output over this trace can take."""
    import torch

    data = torch.from_numpy(trace)

    class Nothing(torch.autograd.Function):
        @staticmethod
        def forward(ctx: Any, x: torch.Tensor) -> torch.Tensor:
            return x.new_zeros(x.shape[:-2])

        @staticmethod
        def backward(ctx: Any, g: torch.Tensor) -> torch.Tensor:
            return torch.empty(data.shape, dtype=data.dtype)

    def forward() -> Any:
        return Nothing.apply(data.detach().requires_grad_(True)).sum()  # type: ignore[no-untyped-call]

    return measure_backward(forward, budget).median_s


def stlc_gradient(work: Workload, trace: np.ndarray) -> np.ndarray:
    import torch

    x = torch.from_numpy(trace).requires_grad_(True)
    stlc.compile(work.spec, backend="torch")(x).sum().backward()
    assert x.grad is not None
    return x.grad.numpy()


def run_workload(work: Workload, budget: Budget, memory_cap: float,
                 forward_times: dict[str, float],
                 libraries: Sequence[str] = LIBRARIES) -> list[Cell]:
    rng = np.random.default_rng([SEED, zlib_crc(work.key.removesuffix(" backward"))])
    trace = work.make_trace(rng, work.batch, work.steps)
    floor = Cell(work.key, "floor", match=Match("n/a"), note="np.min over the trace array")
    timing = measure(lambda: np.min(trace), budget)
    floor.median_s, floor.samples, floor.number = timing.median_s, timing.samples, timing.number
    cells = [floor]

    numpy_kernel = stlc.compile(work.spec, backend="numpy")
    signals: dict[ast.Node, np.ndarray] = {}

    def stlc_signal(formula: ast.Node) -> np.ndarray:
        # stlc-numpy on the formula (or its non-strict rewrite), the value check's reference.
        if formula not in signals:
            spec = Spec(work.spec.name, formula, work.spec.schema)
            kernel = numpy_kernel if formula == work.spec.formula else stlc.compile(spec)
            signals[formula] = np.asarray(kernel.signal(trace), dtype=np.float64)
        return signals[formula]

    if work.backward:
        grad = stlc_gradient(work, trace)
        if "stlc-torch" in libraries:
            cell, _ = stlc_cell(work, trace, "torch", budget, None)
            cell.match = Match("reference", "gradient")
            cell.engine_floor_s = autograd_floor(trace, budget)
            cells.append(cell)
        stlcg = next(p for p in peers.PEERS if p.name == "stlcg++")
        if stlcg.name in libraries and peers.import_error(stlcg) is None:
            cells.append(stlcg_backward_cell(work, trace, budget, grad))
        for c in cells[1:]:
            forward = forward_times.get(c.library)
            c.ratio_forward = None if forward is None or c.median_s is None else (
                c.median_s / forward)
            c.ratio_graph = None if not c.graph_forward_s or c.median_s is None else (
                c.median_s / c.graph_forward_s)
        cells += [Cell(work.key, name, note="n/a: not differentiable")
                  for name in ("stlc-numpy", "stlc-numba", "rtamt", "argus") if name in libraries]
    else:
        reference = stlc_signal(work.spec.formula)
        for backend in ("numpy", "torch", "numba"):
            if f"stlc-{backend}" not in libraries:
                continue
            cell, _ = stlc_cell(work, trace, backend, budget,
                                None if backend == "numpy" else reference)
            cells.append(cell)
        for peer in peers.PEERS:
            if peer.name not in libraries:
                continue
            cell, values = peer_cell(peer, work, trace, budget, memory_cap)
            if values is not None:
                check_peer(cell, peer, work, values, stlc_signal)
            cells.append(cell)
    for c in cells:
        if c.median_s is not None and floor.median_s:
            c.ratio_floor = c.median_s / floor.median_s
    order = {name: i for i, name in enumerate(LIBRARIES)}
    return sorted(cells, key=lambda c: order[c.library])


def zlib_crc(text: str) -> int:
    """A stable per-workload seed component (`hash` is salted per process)."""
    import zlib

    return zlib.crc32(text.encode())


# --------------------------------------------------------------------------------------------
# Input forms (issue 17)
# --------------------------------------------------------------------------------------------


def _mapping(trace: np.ndarray, names: Sequence[str]) -> dict[str, np.ndarray]:
    # separate arrays, one a signal, as a user holding signals by name has them
    return {n: np.ascontiguousarray(trace[..., i]) for i, n in enumerate(names)}


FORMS: tuple[tuple[str, Callable[[np.ndarray, Sequence[str]], Any]], ...] = (
    ("array", lambda trace, names: trace),
    ("mapping", _mapping),
    ("float32 array", lambda trace, names: trace.astype(np.float32)),
    ("float32 mapping", lambda trace, names: _mapping(trace.astype(np.float32), names)),
    # every other step of a recording twice as long: a view, strided along the steps
    ("strided view", lambda trace, names: np.repeat(trace, 2, axis=-2)[..., ::2, :]),
    ("one trace, no batch axis", lambda trace, names: trace[0]),
)
"""(name, make): `make(trace (B, T, S) float64, schema names)` is the same data in that form."""


def form_workloads(quick: bool) -> list[Workload]:
    """W1 and W2 w=100 at T = 1e5 and 1e6 (`quick`: small), for the per-form rows."""
    by_key = {w.key: w for w in workloads(quick)}
    w2 = by_key["W2 w=100"]
    steps = (300, 1_500) if quick else (100_000, 1_000_000)
    out = [replace(by_key["W1"], key="forms W1")]
    out += [replace(w2, key=f"forms W2 w=100 T={t:,}", steps=t) for t in steps]
    return out


@dataclass
class FormCell:
    workload: str
    form: str
    library: str
    median_s: float | None = None
    samples: int = 0
    number: int = 0
    ratio_floor: float | None = None
    ratio_array: float | None = None
    """Over the same library's time on the float64 array."""
    match: Match = field(default_factory=lambda: Match("n/a"))


def run_forms(work: Workload, budget: Budget,
              libraries: Sequence[str] = LIBRARIES) -> list[FormCell]:
    """Every stlc backend on every form of `work`'s data; ratios to the floor (np.min over
    the float64 array) and to the backend's own array time; values against the array's."""
    rng = np.random.default_rng([SEED, zlib_crc(work.key.removeprefix("forms "))])
    trace = work.make_trace(rng, work.batch, work.steps)
    floor = measure(lambda: np.min(trace), budget).median_s
    names = work.spec.schema.names
    cells = []
    for backend in ("numpy", "torch", "numba"):
        if f"stlc-{backend}" not in libraries:
            continue
        kernel = stlc.compile(work.spec, backend=backend)
        call: Callable[[Any], Any] = kernel.signal if work.whole_signal else kernel
        convert: Callable[[Any], Any] = lambda a: a  # noqa: E731
        if backend == "torch":
            import torch

            convert = torch.as_tensor  # shares the array's memory and strides
        want: np.ndarray | None = None
        array_s: float | None = None
        for form, make in FORMS:
            data = make(trace, names)
            data = ({n: convert(v) for n, v in data.items()} if isinstance(data, dict)
                    else convert(data))
            def once(data: Any = data, call: Callable[[Any], Any] = call) -> Any:
                return call(data)

            timing = measure(once, budget)
            out = call(data)
            got = np.asarray(out.numpy() if hasattr(out, "numpy") else out, dtype=np.float64)
            cell = FormCell(work.key, form, f"stlc-{backend}", timing.median_s, timing.samples,
                            timing.number, timing.median_s / floor if floor else None)
            if want is None:
                want, array_s = got, timing.median_s
                cell.match = Match("reference")
            else:
                ref = want
                if form.startswith("one trace"):  # the batch's first trace alone
                    got, ref = got[None], want[:1]
                cell.match = compare(got, ref,
                                     np.float32 if form.startswith("float32") else np.float64)
            cell.ratio_array = timing.median_s / array_s if array_s else None
            cells.append(cell)
    return cells


def forms_markdown(cells: list[FormCell]) -> str:
    """One row per workload and form, one column per backend: time (× floor, × array)."""
    libraries = [lib for lib in LIBRARIES if any(c.library == lib for c in cells)]
    lines = ["| workload | form | " + " | ".join(libraries) + " |",
             "|---|---|" + "---|" * len(libraries)]
    by = {(c.workload, c.form, c.library): c for c in cells}
    for work in dict.fromkeys(c.workload for c in cells):
        for form, _ in FORMS:
            row = []
            for lib in libraries:
                c = by.get((work, form, lib))
                if c is None or c.median_s is None:
                    row.append("n/a")
                    continue
                text = f"{format_seconds(c.median_s)}"
                if c.ratio_floor is not None:
                    text += f" ({format_ratio(c.ratio_floor)}×"
                    text += ")" if form == "array" else f"; {c.ratio_array:.2f}× array)"
                if c.match.status == "MISMATCH":
                    text += " **MISMATCH**"
                row.append(text)
            lines.append(f"| {work.removeprefix('forms ')} | {form} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def best_forms(rounds: list[list[FormCell]]) -> list[FormCell]:
    """Per cell, the round with the smallest median (ratios kept from that round)."""
    best = list(rounds[0])
    for cells in rounds[1:]:
        for i, c in enumerate(cells):
            held = best[i].median_s
            if c.median_s is not None and (held is None or c.median_s < held):
                best[i] = c
    return best


# --------------------------------------------------------------------------------------------
# Cost linear in T (issue 17; `--only scaling`)
# --------------------------------------------------------------------------------------------

SCALING_STEPS = (100_000, 1_000_000, 10_000_000)
SCALING_QUICK = (1_000, 10_000, 100_000)
SCALING_BUDGET = Budget(min_sample_s=0.05, repeats=5, budget_s=10.0)
LINEAR = 1.5
"""ns per step counts as linear in T when every T is within this of the smallest T's."""


def scaling_workloads(steps: int, quick: bool = False) -> list[Workload]:
    """W2 w=100 and W3 with `steps` steps, one trace."""
    by_key = {w.key: w for w in workloads(quick)}
    return [replace(by_key[k], steps=steps, batch=1) for k in ("W2 w=100", "W3")]


def _memory_kib() -> dict[str, int]:
    """VmRSS and VmHWM (peak resident set since the last reset) of this process, in KiB."""
    out = {}
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(("VmRSS:", "VmHWM:")):
            out[line.split(":")[0]] = int(line.split()[1])
    return out


def scaling_cell(key: str, backend: str, steps: int, quick: bool) -> dict[str, Any]:
    """One library on one workload at one T, meant to run in a fresh process (`main
    --scaling-cell`): time per call, and the peak resident memory the calls add beyond the
    input trace and one output.

    Memory: after the kernel is compiled and warmed up on a short trace, the input is built,
    the peak resident set is reset (Linux: `5` into /proc/self/clear_refs) and the RSS read
    as the base; after every timed call, the peak (VmHWM) less the base less one output is
    what the kernel needed besides its input and output (results are dropped between calls).
    This sees every allocation that becomes resident: numpy's, torch's and numba's alike,
    which tracemalloc does not."""
    import gc

    import torch

    torch.set_num_threads(THREADS)
    (work,) = [w for w in scaling_workloads(steps, quick) if w.key == key]
    kernel = stlc.compile(work.spec, backend=backend)  # type: ignore[arg-type]
    convert: Callable[[Any], Any] = torch.from_numpy if backend == "torch" else np.asarray
    rng = np.random.default_rng([SEED, zlib_crc(key)])
    kernel.signal(convert(work.make_trace(rng, 1, 2_000)))  # compile, first-use buffers
    data = convert(work.make_trace(rng, 1, steps))
    gc.collect()
    reset = Path("/proc/self/clear_refs")
    try:
        reset.write_text("5")
    except OSError:
        return {"error": "cannot reset the peak RSS (/proc/self/clear_refs)"}
    base = _memory_kib()["VmRSS"]
    kernel.signal(data)
    first_peak = _memory_kib()["VmHWM"]
    timing = measure(lambda: kernel.signal(data), SCALING_BUDGET)
    peak = _memory_kib()["VmHWM"]
    output = 8 * steps  # (1, T) float64
    return {"median_s": timing.median_s, "samples": timing.samples, "number": timing.number,
            "extra_first_bytes": (first_peak - base) * 1024 - output,
            "extra_bytes": (peak - base) * 1024 - output, "output_bytes": output,
            "input_bytes": int(np.asarray(data).nbytes)}


@dataclass
class ScalingCell:
    workload: str
    library: str
    steps: int
    median_s: float | None = None
    ns_per_step: float | None = None
    ratio_smallest: float | None = None
    """ns per step over the same library's at the smallest T."""
    extra_bytes: int | None = None
    """Peak resident memory beyond the input and one output, over every timed call."""
    output_bytes: int = 0
    note: str = ""


def run_scaling(quick: bool, libraries: Sequence[str]) -> list[ScalingCell]:
    """Every (workload, stlc backend, T) in a fresh subprocess (`scaling_cell`)."""
    import subprocess

    steps_all = SCALING_QUICK if quick else SCALING_STEPS
    cells = []
    for key in ("W2 w=100", "W3"):
        for backend in ("numpy", "numba", "torch"):
            if f"stlc-{backend}" not in libraries:
                continue
            first: float | None = None
            for steps in steps_all:
                cell = ScalingCell(key, f"stlc-{backend}", steps)
                argv = [sys.executable, str(Path(__file__).resolve()), "--scaling-cell",
                        json.dumps([key, backend, steps, quick])]
                done = subprocess.run(argv, capture_output=True, text=True, check=False)
                try:
                    got = json.loads(done.stdout.strip().splitlines()[-1])
                except (IndexError, json.JSONDecodeError):
                    tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
                    got = {"error": f"the cell's process failed: {tail}"}
                if "error" in got:
                    cell.note = got["error"]
                else:
                    cell.median_s = got["median_s"]
                    cell.ns_per_step = got["median_s"] / steps * 1e9
                    first = cell.ns_per_step if first is None else first
                    cell.ratio_smallest = cell.ns_per_step / first
                    cell.extra_bytes = got["extra_bytes"]
                    cell.output_bytes = got["output_bytes"]
                cells.append(cell)
    return cells


def _mib(n: int) -> str:
    return f"{n / 2**20:,.1f} MiB"


def scaling_markdown(cells: list[ScalingCell]) -> str:
    lines = ["| workload | library | T | median | ns / step | × ns/step at the smallest T | "
             "peak extra memory (beyond input + output) | × output size |",
             "|---|---|---|---|---|---|---|---|"]
    for c in cells:
        if c.median_s is None:
            lines.append(f"| {c.workload} | {c.library} | {c.steps:,} | {c.note} | | | | |")
            continue
        extra = c.extra_bytes or 0
        lines.append(f"| {c.workload} | {c.library} | {c.steps:,} | "
                     f"{format_seconds(c.median_s)} | {c.ns_per_step:.3g} | "
                     f"{c.ratio_smallest:.2f} | {_mib(max(extra, 0))} | "
                     f"{max(extra, 0) / c.output_bytes:.2f} |")
    return "\n".join(lines)


def scaling_verdicts(cells: list[ScalingCell]) -> dict[tuple[str, str], str]:
    """Per (workload, library): linear in T (ns/step within `LINEAR` of the smallest T's at
    every T) and memory independent of T (the largest T's extra within 1.5× the smallest's,
    plus 1 MiB for page granularity)."""
    out = {}
    for key in dict.fromkeys((c.workload, c.library) for c in cells):
        mine = [c for c in cells if (c.workload, c.library) == key and c.median_s is not None]
        if len(mine) < 2:
            out[key] = "n/a"
            continue
        worst = max(c.ratio_smallest or 0.0 for c in mine)
        small, large = max(mine[0].extra_bytes or 0, 0), max(mine[-1].extra_bytes or 0, 0)
        flat = large <= 1.5 * small + 2**20
        out[key] = (f"time {worst:.2f}× {'met' if worst <= LINEAR else '**missed**'}; "
                    f"memory {_mib(small)} → {_mib(large)} "
                    f"{'met' if flat else '**missed** (grows with T)'}")
    return out


def backward_rounds_markdown(cells: list[Cell]) -> str:
    """Every round of each backward cell: the backward, its own forward (the one building the
    graph) and the forward without a graph (W1), and the ratios."""
    lines = ["| library | round | backward | its forward (builds the graph) | × its forward | "
             "W1 forward (no graph) | × W1 forward | do-nothing autograd.Function's backward |",
             "|---|---|---|---|---|---|---|---|"]
    for c in cells:
        if c.workload != "W1 backward" or not c.rounds:
            continue
        for i, r in enumerate(c.rounds, 1):
            def text(v: float | None, ratio: bool = False) -> str:
                return "—" if v is None else (f"{v:.2f}" if ratio else format_seconds(v))
            forward = None if r["backward_s"] is None or not r["ratio_forward"] else (
                r["backward_s"] / r["ratio_forward"])
            lines.append(f"| {c.library} | {i} | {text(r['backward_s'])} | "
                         f"{text(r['graph_forward_s'])} | {text(r['ratio_graph'], True)} | "
                         f"{text(forward)} | {text(r['ratio_forward'], True)} | "
                         f"{text(r.get('engine_floor_s'))} |")
    return "\n".join(lines)


def targets_17(cells: list[Cell], scaling: list[ScalingCell]) -> str:
    """Issue 17's goals beside what this run measured (cells missing from the run: n/a)."""
    by = {(c.workload, c.library): c for c in cells}

    def ratio(work: str, lib: str, limit: float) -> str:
        c = by.get((work, lib))
        if c is None or c.ratio_floor is None:
            return "n/a"
        return f"{format_ratio(c.ratio_floor)}× {'met' if c.ratio_floor <= limit else '**missed**'}"

    lines = ["| goal | stlc-numpy | stlc-torch | stlc-numba |", "|---|---|---|---|"]
    rows = [("numba W1 ≤ 1.2×", "W1", 1.2, "numba"), ("numba W4 ≤ 1.5×", "W4", 1.5, "numba")]
    rows += [(f"numba {k} ≤ 4×", k, 4.0, "numba") for k in ("W2 w=10", "W2 w=100", "W2 w=1000")]
    rows += [("numba W3 ≤ 10×", "W3", 10.0, "numba"), ("torch W1 ≤ 3×", "W1", 3.0, "torch"),
             ("torch W4 ≤ 3×", "W4", 3.0, "torch")]
    for label, work, limit, lib in rows:
        row = {b: (ratio(work, f"stlc-{b}", limit) if b == lib else
                   (ratio(work, f"stlc-{b}", limit).replace(" met", "").replace(
                       " **missed**", "") + " (goal not set)" if by.get(
                           (work, f"stlc-{b}")) else "n/a"))
               for b in ("numpy", "torch", "numba")}
        lines.append(f"| {label} | {row['numpy']} | {row['torch']} | {row['numba']} |")
    back = by.get(("W1 backward", "stlc-torch"))
    if back is not None and back.rounds:
        own = [r["ratio_graph"] for r in back.rounds if r["ratio_graph"] is not None]
        plain = [r["ratio_forward"] for r in back.rounds if r["ratio_forward"] is not None]
        text = (f"× its forward {', '.join(f'{v:.2f}' for v in own)} "
                f"{'met' if own and max(own) <= 1.5 else '**missed**'}; × W1 forward (no "
                f"graph) {', '.join(f'{v:.2f}' for v in plain)} "
                f"{'met' if plain and max(plain) <= 1.5 else '**missed**'}")
        lines.append(f"| torch backward ≤ 1.5× its forward, every round | n/a | {text} | n/a |")
    verdicts = scaling_verdicts(scaling)
    for key in ("W2 w=100", "W3"):
        row = {b: verdicts.get((key, f"stlc-{b}"), "n/a") for b in ("numpy", "torch", "numba")}
        lines.append(f"| {key}: ns/step within {LINEAR}× from the smallest to the largest T, "
                     f"extra memory independent of T | {row['numpy']} | {row['torch']} | "
                     f"{row['numba']} |")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------------


def format_seconds(s: float) -> str:
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6)):
        if s >= scale:
            v = s / scale
            return f"{v:.0f} {unit}" if v >= 100 else f"{v:.3g} {unit}"
    return f"{s / 1e-9:.3g} ns"


def format_ratio(r: float) -> str:
    return f"{r:,.0f}" if r >= 100 else f"{r:.3g}"


def _cell_text(c: Cell) -> str:
    if c.median_s is None:
        return c.note or "n/a"
    runs = " (1 run)" if c.samples == 0 else ""
    ratio = "" if c.library == "floor" or c.ratio_floor is None else (
        f" ({format_ratio(c.ratio_floor)}×)")
    flag = " **MISMATCH**" if c.match.status == "MISMATCH" else ""
    return f"{format_seconds(c.median_s)}{ratio}{runs}{flag}"


def _values_summary(library: str, cells: list[Cell]) -> str:
    if library == "stlc-numpy":
        return "reference"
    statuses = {c.match.status for c in cells}
    bad = [c.workload for c in cells if c.match.status == "MISMATCH"]
    if bad:
        return "MISMATCH on " + ", ".join(bad)
    return "ok" if "ok" in statuses else "n/a"


def markdown(cells: list[Cell], keys: list[str]) -> str:
    """The library x workload table, then one detail row per cell."""
    lines = ["| library | " + " | ".join(keys) + " | values match stlc |",
             "|---" * (len(keys) + 2) + "|"]
    for lib in [name for name in LIBRARIES if any(c.library == name for c in cells)]:
        mine = {c.workload: c for c in cells if c.library == lib}
        row = [_cell_text(mine[k]) if k in mine else "" for k in keys]
        summary = "—" if lib == "floor" else _values_summary(lib, list(mine.values()))
        lines.append(f"| {lib} | " + " | ".join(row) + f" | {summary} |")
    lines += ["", "| workload | library | median | × floor | × forward | samples × calls | "
              "values | note |", "|---|---|---|---|---|---|---|---|"]
    for c in cells:
        if c.library == "floor":
            continue
        median = "—" if c.median_s is None else format_seconds(c.median_s)
        floor = "—" if c.ratio_floor is None else format_ratio(c.ratio_floor)
        fwd = "—" if c.ratio_forward is None else f"{c.ratio_forward:.3g}"
        runs = "—" if c.median_s is None else (
            "1 (warm-up only)" if c.samples == 0 else f"{c.samples} × {c.number}")
        match = c.match.status + (f": {c.match.detail}" if c.match.detail else "")
        lines.append(f"| {c.workload} | {c.library} | {median} | {floor} | {fwd} | {runs} | "
                     f"{match} | {c.note} |")
    return "\n".join(lines)


FLAT_SPREAD = 1.5
"""W2 counts as flat in window width when its slowest median is within this of its fastest."""


def targets(cells: list[Cell]) -> str:
    """Issue 3's targets beside what stlc measured, one row per target and backend."""
    by = {(c.workload, c.library): c for c in cells}
    lines = ["| target | stlc-numpy | stlc-torch | stlc-numba |", "|---|---|---|---|"]

    def ratio(work: str, lib: str, limit: float, attr: str = "ratio_floor") -> str:
        c = by.get((work, lib))
        value = None if c is None else getattr(c, attr)
        if value is None:
            return "n/a"
        return f"{format_ratio(value)}× {'met' if value <= limit else '**missed**'}"

    def flat(lib: str) -> str:
        times = [by[k].median_s for k in by if k[0].startswith("W2") and k[1] == lib]
        if not times or None in times:
            return "n/a"
        spread = max(t for t in times if t) / min(t for t in times if t)
        return f"spread {spread:.2f}× {'met' if spread <= FLAT_SPREAD else '**missed**'}"

    rows = [("W1 ≤ 3× floor", "W1", 3.0), ("W4 ≤ 3× floor", "W4", 3.0)]
    rows += [(f"{k} ≤ 15× floor", k, 15.0) for k in ("W2 w=10", "W2 w=100", "W2 w=1000")]
    rows += [("W3 ≤ 30× floor", "W3", 30.0)]
    for label, work, limit in rows:
        lines.append(f"| {label} | {ratio(work, 'stlc-numpy', limit)} | "
                     f"{ratio(work, 'stlc-torch', limit)} | "
                     f"{ratio(work, 'stlc-numba', limit)} |")
    lines.append(f"| W2 flat in window width (slowest/fastest ≤ {FLAT_SPREAD}) | "
                 f"{flat('stlc-numpy')} | {flat('stlc-torch')} | {flat('stlc-numba')} |")
    lines.append(f"| backward ≤ 2× its forward (W1; the forward that builds the graph) | n/a | "
                 f"{ratio('W1 backward', 'stlc-torch', 2.0, 'ratio_graph')} | n/a |")
    return "\n".join(lines)


def stlc_revision() -> str:
    """The git commit the measured stlc came from, flagged when stlc/ has local edits."""
    import subprocess

    root = Path(stlc.__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, text=True,
                              capture_output=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "-uno", "--", "stlc"], cwd=root,
                               text=True, capture_output=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return f"stlc {stlc.__version__} (not a git checkout)"
    return f"stlc {stlc.__version__} at {head}" + (" with uncommitted edits in stlc/" if dirty
                                                 else "")


def machine() -> dict[str, str]:
    import torch

    cpu = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {"python": platform.python_version(), "numpy": np.__version__,
                "torch": torch.__version__}
    from importlib.metadata import PackageNotFoundError, version

    for dist in ("rtamt", "argus-temporal-logic", "stlcgpp"):
        try:
            versions[dist] = version(dist)
        except PackageNotFoundError:
            versions[dist] = "not installed"
    return {"cpu": cpu, "cores": str(os.cpu_count()), "threads": str(THREADS),
            "stlc": stlc_revision(),
            "platform": platform.platform(),
            "versions": ", ".join(f"{k} {v}" for k, v in versions.items())}


def best_of(rounds: list[list[Cell]]) -> list[Cell]:
    """Per cell, the round with the smallest median; ratios recomputed from the best cells."""
    best = list(rounds[0])
    for cells in rounds[1:]:
        for i, c in enumerate(cells):
            held = best[i].median_s
            if c.median_s is not None and (held is None or c.median_s < held):
                best[i] = c
    floors = {c.workload: c.median_s for c in best if c.library == "floor"}
    for c in best:
        floor = floors.get(c.workload)
        c.ratio_floor = None if c.median_s is None or not floor else c.median_s / floor
    return best


def run(quick: bool, rounds: int, memory_cap: float, progress: bool = False,
        clock: str = "cpu", only: Sequence[str] = (), libraries: Sequence[str] = LIBRARIES,
        ) -> tuple[list[Cell], list[str]]:
    import torch

    torch.set_num_threads(THREADS)
    budget = replace(QUICK if quick else FULL, clock=clock)
    works = [w for w in workloads(quick)
             if not only or any(w.key.startswith(prefix) for prefix in only)]
    all_rounds = []
    for _ in range(rounds):
        cells: list[Cell] = []
        forward: dict[str, float] = {}
        for work in works:
            got = run_workload(work, budget, memory_cap, forward, libraries)
            if progress:
                print(f"{work.key}: " + ", ".join(
                    f"{c.library} {format_seconds(c.median_s) if c.median_s else c.note}"
                    for c in got), file=sys.stderr, flush=True)
            if work.key == "W1":
                forward = {c.library: c.median_s for c in got if c.median_s is not None}
            cells += got
        all_rounds.append(cells)
    history = {(c.workload, c.library): [{"backward_s": r.median_s,
                                          "graph_forward_s": r.graph_forward_s,
                                          "ratio_graph": r.ratio_graph,
                                          "ratio_forward": r.ratio_forward,
                                          "engine_floor_s": r.engine_floor_s}
                                         for cells in all_rounds for r in cells
                                         if (r.workload, r.library) == (c.workload, c.library)]
               for c in all_rounds[0] if c.workload == "W1 backward" and c.library != "floor"}
    cells = best_of(all_rounds)
    forward = {c.library: c.median_s for c in cells if c.workload == "W1" and c.median_s}
    for c in cells:
        if c.workload == "W1 backward" and c.median_s is not None and c.library != "floor":
            c.rounds = history[c.workload, c.library]
            if c.library in forward:
                c.ratio_forward = c.median_s / forward[c.library]
    return cells, [w.key for w in works]


def profile(key: str, quick: bool, seconds: float = 1.0) -> str:
    """cProfile of stlc-numpy and stlc-torch on one workload: where a kernel call's time goes.

    Uses the public API only (`stlc.compile`, `kernel(...)`), so it survives changes to the
    kernel's internals; the CPU-time profile lists the op-table and window functions.
    """
    import cProfile
    import io
    import pstats

    import torch

    torch.set_num_threads(THREADS)
    (work,) = [w for w in workloads(quick) if w.key == key]
    rng = np.random.default_rng([SEED, zlib_crc(work.key.removesuffix(" backward"))])
    trace = work.make_trace(rng, work.batch, work.steps)
    out = io.StringIO()
    for backend in ("numpy", "torch"):
        kernel = stlc.compile(work.spec, backend=backend)
        data: Any = torch.from_numpy(trace) if backend == "torch" else trace

        def call(kernel: Any = kernel, data: Any = data) -> None:
            if work.backward:
                kernel(data.detach().requires_grad_(True)).sum().backward()
            elif work.whole_signal:
                kernel.signal(data)
            else:
                kernel(data)

        if work.backward and backend == "numpy":
            continue
        start = time.process_time()
        call()
        calls = max(1, min(100_000, int(seconds / max(time.process_time() - start, 1e-6))))
        profiler = cProfile.Profile(time.process_time)
        profiler.enable()
        for _ in range(calls):
            call()
        profiler.disable()
        out.write(f"## {key}, stlc-{backend}: {calls} calls, CPU time\n\n")
        stats = pstats.Stats(profiler, stream=out)
        stats.strip_dirs().sort_stats("tottime").print_stats(12)
    return out.getvalue()


def numba_split(quick: bool, budget: Budget) -> str:
    """Where stlc-numba's time goes on W1, W4 (the fused t = 0 loop) and W2 (the tiled
    signal loop): a markdown table of the public call, its parts timed alone and the floor.

    W1/W4: the compiled loop alone (its entry point on prepared arrays, as `FusedValue`
    calls it), the same loop with numpy's NaN-propagating min/max in the fast lanes (what
    the lanes ran before they flagged NaN instead), the loop compiled with LLVM's SLP
    vectorizer (off in numba and in stlc: it has miscompiled), numba's dispatcher on a do-nothing
    function of the same three arrays, its entry point, and `np.empty(B)`; the call's
    Python side is the call less the loop alone. W2: the van Herk kernels alone
    (`stlc.backends.numba_windows`, G's min and F's max over one column, tile by tile as
    the tiled loop runs them); the rest is the operand and output passes.
    """
    lines = ["| workload | part | µs | × floor |", "|---|---|---|---|"]
    for work in workloads(quick):
        if work.key in ("W1", "W4", "W2 w=10", "W2 w=100", "W2 w=1000"):
            rng = np.random.default_rng([SEED, zlib_crc(work.key)])
            trace = work.make_trace(rng, work.batch, work.steps)
            rows = _split_rows(work, trace, budget)
            floor = rows[0][1]
            lines += [f"| {work.key} | {part} | {value:.3g} | {value / floor:.2f} |"
                      for part, value in rows]
    return "\n".join(lines)


def _split_rows(work: Workload, trace: np.ndarray, budget: Budget) -> list[tuple[str, float]]:
    import numba

    from stlc.backends.numba_signal import TILE
    from stlc.backends.numba_windows import windows
    from stlc.backends.scalar import JIT, helpers

    def us(call: Callable[[], Any]) -> float:
        return measure(call, budget).median_s * 1e6

    kernel = stlc.compile(work.spec, backend="numba")
    rows = [("floor: np.min over the trace", us(lambda: np.min(trace)))]
    if work.whole_signal:
        w = int(work.key.split("=")[1])
        column = np.ascontiguousarray(trace[0, :, 0])
        steps = column.shape[0]

        def alone(name: str, length: int) -> float:
            size = min(TILE + length - 1, steps)
            out, scratch, run = np.empty(size), np.empty(size), windows()[name]

            def tiles() -> None:
                for s in range(0, steps, TILE):
                    m = min(TILE + length - 1, steps - s)
                    run(column[s:s + m], m, length, out, scratch)

            return us(tiles)

        rows += [("kernel.signal(trace), the public call", us(lambda: kernel.signal(trace))),
                 (f"van Herk min alone, L = {w + 1}", alone("VH_MIN", w + 1)),
                 (f"van Herk max alone, L = {w // 2 + 1}", alone("VH_MAX", w // 2 + 1))]
        return rows
    fused = kernel._value
    k, out = fused._k[np.float64], np.empty(work.batch)
    kernel(trace)  # compiles and keeps the entry point
    entry = fused._entry[trace.dtype][0]
    namespace: dict[str, Any] = dict(helpers())
    exact = fused.source.replace("_fmn(", "_mn(").replace("_fmx(", "_mx(")
    exec(compile(exact, "<exact lanes>", "exec"), namespace)
    jit: Any = numba.njit(**JIT)  # type: ignore[call-overload]
    exact_fn = jit(namespace["fused"])
    # The loop again with LLVM's SLP vectorizer, which numba leaves off (numba#8852: it
    # miscompiled) and stlc does not turn on: what SIMD across the lanes would give.
    exec(compile(fused.source, "<slp lanes>", "exec"), namespace)
    slp_fn = jit(namespace["fused"])
    was = numba.core.config.SLP_VECTORIZE
    numba.core.config.SLP_VECTORIZE = 1
    try:
        slp_fn(trace, k, out)  # compiled now, with the vectorizer
    finally:
        numba.core.config.SLP_VECTORIZE = was

    nothing: Any = jit(lambda a, b, c: None)

    nothing(trace, k, out)
    (compiled,) = nothing.overloads.values()
    rows += [("kernel(trace), the public call", us(lambda: kernel(trace))),
             ("the compiled loop alone (entry point)", us(lambda: entry(trace, k, out))),
             ("the same loop, numpy's min/max in the lanes", us(lambda: exact_fn(trace, k, out))),
             ("the loop compiled with SLP vectorization (not used)",
              us(lambda: slp_fn(trace, k, out))),
             ("numba dispatcher, do-nothing function of the 3 arrays",
              us(lambda: nothing(trace, k, out))),
             ("its entry point", us(lambda: compiled.entry_point(trace, k, out))),
             (f"np.empty({work.batch})", us(lambda: np.empty(work.batch)))]
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="tiny sizes (seconds; for tests)")
    parser.add_argument("--json", type=Path, help="write every cell to this JSON file")
    parser.add_argument("--rounds", type=int, default=1,
                        help="run everything this many times and keep each cell's best median")
    parser.add_argument("--peer-memory-gib", type=float, default=4.0,
                        help="refuse a peer workload whose tensors would exceed this")
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                        help="cpu: process CPU time, robust on a shared machine (default); "
                             "wall: elapsed time")
    parser.add_argument("--progress", action="store_true",
                        help="print each workload's times to stderr as it finishes")
    parser.add_argument("--only", action="append", metavar="PREFIX",
                        help="run only workloads whose key starts with PREFIX (repeatable), "
                             "e.g. --only W2; --only scaling runs the cost-linear-in-T cells")
    parser.add_argument("--libraries", metavar="A,B",
                        help="comma-separated subset of " + ", ".join(LIBRARIES[1:])
                             + " (the floor always runs)")
    parser.add_argument("--split", action="store_true",
                        help="instead of the benchmark, split stlc-numba's time on W1, W4 and "
                             "W2 into its parts (compiled loop, call overhead, window kernels)")
    parser.add_argument("--scaling-cell", metavar="JSON", help=argparse.SUPPRESS)
    parser.add_argument("--profile", metavar="WORKLOAD",
                        help="instead of the benchmark, profile stlc on one workload, e.g. W1")
    args = parser.parse_args(argv)
    if args.scaling_cell is not None:  # one cell of `--only scaling`, in its own process
        key, backend, steps, quick = json.loads(args.scaling_cell)
        print(json.dumps(scaling_cell(key, backend, steps, quick)))
        return 0
    if args.split:
        load_before = os.getloadavg()[0]
        table = numba_split(args.quick, replace(QUICK if args.quick else FULL,
                                                clock=args.clock))
        print(f"# stlc-numba, where the time goes ({stlc_revision()}; 1-minute load "
              f"{load_before:.1f} -> {os.getloadavg()[0]:.1f})\n\n{table}")
        return 0
    if args.profile is not None:
        keys = [w.key for w in workloads(args.quick)]
        if args.profile not in keys:
            parser.error(f"--profile: unknown workload {args.profile!r}; one of "
                         + ", ".join(repr(k) for k in keys))
        print(profile(args.profile, args.quick))
        return 0
    load_before = os.getloadavg()[0]
    libraries = LIBRARIES if args.libraries is None else ("floor", *args.libraries.split(","))
    unknown = sorted(set(libraries) - set(LIBRARIES))
    if unknown:
        parser.error(f"--libraries: unknown {', '.join(unknown)}; choose from "
                     + ", ".join(LIBRARIES[1:]))
    only = [prefix for prefix in args.only or () if prefix != "scaling"]
    with_scaling = "scaling" in (args.only or ())
    if with_scaling and not only:
        only = ["none"]  # `--only scaling` alone: no other workload
    cells, keys = run(args.quick, max(1, args.rounds), args.peer_memory_gib * 2.0**30,
                      progress=args.progress, clock=args.clock, only=only,
                      libraries=libraries)
    budget = replace(QUICK if args.quick else FULL, clock=args.clock)
    form_works = [w for w in form_workloads(args.quick)
                  if not only or any(w.key.startswith(prefix) for prefix in only)]
    form_rounds = []
    for _ in range(max(1, args.rounds) if form_works else 0):
        form_rounds.append([c for w in form_works for c in run_forms(w, budget, libraries)])
        if args.progress:
            print("forms: done", file=sys.stderr, flush=True)
    form_cells = best_forms(form_rounds) if form_rounds else []
    scaling = run_scaling(args.quick, libraries) if with_scaling else []
    if not cells and not form_cells and not scaling:
        parser.error("--only matched no workload")
    info = machine()
    print(f"# stlc kernel benchmark{' (--quick sizes)' if args.quick else ''}\n")
    print(f"- machine: {info['cpu']}, {info['cores']} cores; {info['platform']}")
    print(f"- {info['stlc']}; {info['versions']}")
    print(f"- 1-minute load average {load_before:.1f} at the start, "
          f"{os.getloadavg()[0]:.1f} at the end (other users of the machine)")
    print(f"- threads pinned to {THREADS} (OMP/MKL/OPENBLAS_NUM_THREADS, torch.set_num_threads)")
    print(f"- median of up to {budget.repeats} samples after a warm-up, each sample ≥ "
          f"{budget.min_sample_s * 1e3:g} ms; ≤ {budget.budget_s:g} s per cell"
          + (f"; best of {args.rounds} rounds" if args.rounds > 1 else "")
          + ("; clock: process CPU time (time.process_time)" if args.clock == "cpu"
             else "; clock: wall time (time.perf_counter)"))
    print("- cell: median (ratio to floor = np.min over the same trace array)\n")
    print("| workload | B | T | what |\n|---|---|---|---|")
    for work in workloads(args.quick) + form_workloads(args.quick):
        if work.key in keys or work in form_works:
            print(f"| {work.key} | {work.batch} | {work.steps:,} | {work.title} |")
    if cells:
        print()
        print(markdown(cells, keys))
        print("\n## Targets (issue 3)\n")
        print(targets(cells))
    if any(c.rounds for c in cells):
        print("\n## Backward, every round\n")
        print(backward_rounds_markdown(cells))
    if scaling:
        print("\n## Cost linear in T (issue 17)\n")
        print("One trace (B = 1), each cell in a fresh process; peak extra memory: the peak "
              "resident set (VmHWM, reset through /proc/self/clear_refs after the input is "
              "built) less the RSS before the first call and one output.\n")
        print(scaling_markdown(scaling))
    if cells or scaling:
        print("\n## Goals (issue 17)\n")
        print(targets_17(cells, scaling))
    if form_cells:
        print("\n## Input forms (issue 17)\n")
        print("Cell: median (× floor, np.min over the float64 array; × the same backend on "
              "that array).\n")
        print(forms_markdown(form_cells))
    if args.json is not None:
        args.json.write_text(json.dumps(
            {"quick": args.quick, "rounds": args.rounds, "machine": info,
             "budget": asdict(budget), "cells": [asdict(c) for c in cells],
             "forms": [asdict(c) for c in form_cells],
             "scaling": [asdict(c) for c in scaling]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
