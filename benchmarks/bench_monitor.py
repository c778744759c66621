"""Benchmark of stlc's streaming monitor against rtamt's discrete-time online monitor (issue 14).

What goes in: command-line options (`--quick` for tiny sizes, `--json OUT`, `--rounds N`,
`--profile KEY`). What comes out: a markdown report on stdout: the machine, its load and the
versions, then one table row per workload x monitor x way of pushing, with µs per sample,
samples per second and the ratio rtamt / stlc, whether the values agree, and the issue's goals
met or missed. `--json` writes every row.

Workloads (two signals x, y: slow waves plus noise, seeded; every monitor gets the same rows):

- `past w`   historically[0, w] (x < 0.5) and once[0, w/2] (y > 0.2), w = 10, 100, 1000
             (the issue's formula; delay 0);
- `since w`  (x < 0.5) since[0, w] (y > 0.2), w = 10, 100;
- `until w`  (x < 0.5) until[0, w] (y > 0.2), w = 10, 100 (bounded future: delay w);
- `always w` always[0, w] (x < 0.5), w = 10, 100, 1000 (bounded future: delay w).

Ways of pushing (stlc): one stream one sample a push (`1 x 1`), one stream in chunks of 100
(`1 x 100`; both `stlc.monitor(spec)`, which runs one float64 stream on its per-sample
engine), the same chunks through the numpy engine (`1 x 100, batch=1`, what docs/monitor.md
advises for big chunks of one stream), and B = 1000 streams (`stlc.monitor(spec,
batch=1000)`) in chunks of 1 and 100 (`1000 x 1`, `1000 x 100`). rtamt's online monitor
takes one sample of one stream per `update`, so B streams cost B times one stream: its µs
per sample is the same for every way of pushing, and each ratio divides it by stlc's µs per
sample in that way.

rtamt's online monitor has no future operator of its own; a bounded future spec is first
rewritten to past operators (`spec.pastify()`), so its value for step t comes with sample
t + w, the same delay as stlc's. The formulas are translated from stlc's AST
(`rtamt_online_text`), never hand-copied; tests/test_monitor_rtamt.py checks the translation
against rtamt on random formulas and records where rtamt's online monitor is wrong.

Run:  OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/bench_monitor.py
"""

from __future__ import annotations

import os

# One thread, as in bench_kernels.py; must precede the numpy import.
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from dataclasses import asdict, dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

if __package__ in (None, ""):  # run as a script: make `benchmarks.*` importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import stlc  # noqa: E402
from benchmarks import peers  # noqa: E402
from benchmarks.bench_kernels import inline_spec, stlc_revision  # noqa: E402
from stlc import ast, operators  # noqa: E402
from stlc.program import Spec  # noqa: E402

SEED = 20261217
NAMES = ("x", "y")

# --------------------------------------------------------------------------------------------
# rtamt's discrete-time online monitor, from stlc's AST
# --------------------------------------------------------------------------------------------


def _window(interval: ast.Interval | None, node: ast.Node) -> str:
    if interval is None or (interval.lo == 0 and math.isinf(interval.hi)):
        return ""
    if math.isinf(interval.hi):
        raise peers.Unsupported(f"rtamt's online monitor has no `[{int(interval.lo)}, inf]` "
                                f"interval (`{peers.kind(node)}`)")
    return f"[{int(interval.lo)}:{int(interval.hi)}]"


def rtamt_online_text(node: ast.Node) -> str:
    """The formula in rtamt's STL syntax, for its discrete-time online monitor.

    Expressions and predicates as in `peers.rtamt_text`; past operators over any bounded or
    unbounded `[0, inf]` interval; bounded future `always`, `eventually`, `until`, and
    `release` as `not ((not f) until (not g))` (stlc's definition), which rtamt runs only
    after `pastify()`. Raises `peers.Unsupported` for the rest: unbounded future operators
    (rtamt cannot pastify them), `[a, inf]` with a > 0, `next` (rtamt's pastifier does not
    count its step in the horizon), `iff` (rtamt's is -|a - b|) and boolean constants.
    """
    match node:
        case ast.Compare():
            return peers.rtamt_text(node)
        case ast.Not(operand=o):
            return f"(not {rtamt_online_text(o)})"
        case ast.And(left=a, right=b):
            return f"({rtamt_online_text(a)} and {rtamt_online_text(b)})"
        case ast.Or(left=a, right=b):
            return f"({rtamt_online_text(a)} or {rtamt_online_text(b)})"
        case ast.Implies(left=a, right=b):
            return f"({rtamt_online_text(a)} implies {rtamt_online_text(b)})"
        case ast.Temporal(op=op, interval=i, operand=o) if op.direction == "past":
            return f"({op.keyword}{_window(i, node)} {rtamt_online_text(o)})"
        case ast.BinaryTemporal(op=operators.SINCE, interval=i, left=a, right=b):
            return f"({rtamt_online_text(a)} since{_window(i, node)} {rtamt_online_text(b)})"
        case ast.Temporal(op=operators.ALWAYS | operators.EVENTUALLY as op, interval=i,
                          operand=o):
            _future_window(i, node)
            return f"({op.keyword}{_window(i, node)} {rtamt_online_text(o)})"
        case ast.BinaryTemporal(op=operators.UNTIL, interval=i, left=a, right=b):
            _future_window(i, node)
            return f"({rtamt_online_text(a)} until{_window(i, node)} {rtamt_online_text(b)})"
        case ast.BinaryTemporal(op=operators.RELEASE, interval=i, left=a, right=b):
            _future_window(i, node)
            return (f"(not ((not {rtamt_online_text(a)}) until{_window(i, node)} "
                    f"(not {rtamt_online_text(b)})))")
    raise peers.Unsupported(f"rtamt's online monitor has no `{peers.kind(node)}`")


def _future_window(interval: ast.Interval | None, node: ast.Node) -> None:
    if interval is None or math.isinf(interval.hi):
        raise peers.Unsupported(f"rtamt's online monitor cannot pastify an unbounded "
                                f"`{peers.kind(node)}`")


def rtamt_horizon(node: ast.Node) -> int:
    """rtamt's pastification horizon: the steps between a sample and the value it completes
    (future upper bounds add up along a path; past operators add nothing)."""
    match node:
        case ast.Temporal(op=operators.ALWAYS | operators.EVENTUALLY, interval=i, operand=o):
            assert i is not None
            return int(i.hi) + rtamt_horizon(o)
        case ast.BinaryTemporal(op=operators.UNTIL | operators.RELEASE, interval=i, left=a,
                                right=b):
            assert i is not None
            return int(i.hi) + max(rtamt_horizon(a), rtamt_horizon(b))
    return max((rtamt_horizon(c) for c in ast.children(node)), default=0)


def rtamt_online_spec(formula: ast.Node, names: Sequence[str] = NAMES) -> tuple[Any, int]:
    """A parsed rtamt `StlDiscreteTimeSpecification` for `formula` (pastified when it looks
    ahead), ready for `update(t, [(name, value), ...])`, and its horizon: the `update` of
    sample t returns the value of step t - horizon."""
    import rtamt

    spec = rtamt.StlDiscreteTimeSpecification()
    for name in names:
        spec.declare_var(name, "float")
    spec.spec = rtamt_online_text(formula)
    spec.parse()
    horizon = rtamt_horizon(formula)
    if horizon:
        spec.pastify()
    return spec, horizon


# --------------------------------------------------------------------------------------------
# Workloads and ways of pushing
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Workload:
    key: str
    family: str
    """Workloads of one family differ only in the window width `w`."""
    window: int
    text: str
    """The spec in stlc's syntax; rtamt gets its translation (`rtamt_online_text`)."""

    @property
    def spec(self) -> Spec:
        return inline_spec(self.key.replace(" ", "_").replace("=", ""), self.text, NAMES)


FAMILIES = {
    "past": "historically[0, {w}] (x < 0.5) and once[0, {h}] (y > 0.2)",
    "since": "(x < 0.5) since[0, {w}] (y > 0.2)",
    "until": "(x < 0.5) until[0, {w}] (y > 0.2)",
    "always": "always[0, {w}] (x < 0.5)",
}
WINDOWS = {"past": (10, 100, 1000), "since": (10, 100), "until": (10, 100),
           "always": (10, 100, 1000)}
"""rtamt's `since` and pastified `until` cost O(w^2) a sample (0.6 ms at w = 100), so they
stop at w = 100."""


def workloads(quick: bool) -> list[Workload]:
    out = []
    for family, text in FAMILIES.items():
        for w in (5, 20) if quick else WINDOWS[family]:
            out.append(Workload(f"{family} w={w}", family, w, text.format(w=w, h=w // 2)))
    return out


@dataclass(frozen=True)
class Mode:
    label: str
    streams: int
    chunk: int
    """Samples (of each stream) a push delivers."""
    steps: int
    """Steps timed (of each stream), after an untimed warm-up that fills the windows."""
    batched: bool = True
    """True: `stlc.monitor(spec, batch=streams)`, pushed `(streams, chunk, S)` (the numpy
    engine); False: `stlc.monitor(spec)`, one stream pushed `(chunk, S)` (for float64, the
    per-sample engine)."""


@dataclass(frozen=True)
class Sizes:
    rtamt_steps: int
    modes: tuple[Mode, ...]


def sizes(quick: bool) -> Sizes:
    b = 8 if quick else 1000
    if quick:
        return Sizes(40, (Mode("1 x 1", 1, 1, 40, False), Mode("1 x 100", 1, 100, 200, False),
                          Mode("1 x 100, batch=1", 1, 100, 200),
                          Mode(f"{b} x 1", b, 1, 40), Mode(f"{b} x 100", b, 100, 200)))
    return Sizes(2_000, (Mode("1 x 1", 1, 1, 4_000, False),
                         Mode("1 x 100", 1, 100, 20_000, False),
                         Mode("1 x 100, batch=1", 1, 100, 20_000),
                         Mode(f"{b} x 1", b, 1, 1_000), Mode(f"{b} x 100", b, 100, 2_000)))


def waves(rng: np.random.Generator, streams: int, steps: int) -> np.ndarray:
    """`(streams, steps, 2)`: slow waves plus noise, so both predicates change sign and the
    windows' extremes move along the trace."""
    t = np.arange(steps)
    x = 0.5 + 0.4 * np.sin(t / 157.0) + 0.1 * rng.standard_normal((streams, steps))
    y = 0.2 + 0.4 * np.cos(t / 211.0) + 0.1 * rng.standard_normal((streams, steps))
    return np.stack([x, y], axis=-1)


def warm_steps(work: Workload, chunk: int) -> int:
    """Untimed steps before timing: every window full once, in whole chunks."""
    return -(-(work.window + 1) // chunk) * chunk


# --------------------------------------------------------------------------------------------
# Timing
# --------------------------------------------------------------------------------------------


@dataclass
class Row:
    workload: str
    family: str
    window: int
    monitor: str
    mode: str
    streams: int
    chunk: int
    samples: int
    """Samples timed, all streams together."""
    seconds: float
    """Best of the rounds: wall time of the timed pushes (or updates)."""
    cpu_seconds: float
    """The CPU time of that round (less than `seconds` when other processes took the core)."""
    values: str = ""
    ratio: float | None = None
    """rtamt's µs a sample over this row's (rtamt rows: None)."""
    cpu_ratio: float | None = None
    """The same from CPU times."""

    @property
    def disturbed(self) -> bool:
        """Wall time well above CPU time: another process had the core during the round."""
        return self.seconds > DISTURBED * self.cpu_seconds

    @property
    def us_per_sample(self) -> float:
        return self.seconds / self.samples * 1e6

    @property
    def cpu_us_per_sample(self) -> float:
        return self.cpu_seconds / self.samples * 1e6

    @property
    def us_per_push(self) -> float:
        return self.seconds / (self.samples / (self.streams * self.chunk)) * 1e6


def _now() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _since(start: tuple[float, float]) -> tuple[float, float]:
    wall, cpu = _now()
    return wall - start[0], cpu - start[1]


Seconds = tuple[float, float]
"""(wall, CPU) seconds of one timed run: `time.perf_counter`, `time.process_time`."""


def time_rtamt(work: Workload, trace: np.ndarray, steps: int,
               rounds: int) -> tuple[Seconds, list[float], int]:
    """Best (by wall time) seconds for `steps` updates of rtamt's online monitor after a
    warm-up, its outputs (warm-up included) and its horizon. Inputs are made rtamt's `(name, value)`
    pairs untimed, the favourable choice for it."""
    warm = warm_steps(work, 1)
    rows = [[("x", x), ("y", y)] for x, y in trace[: warm + steps].tolist()]
    best, outputs, horizon = (math.inf, math.inf), [], 0
    for _ in range(rounds):
        spec, horizon = rtamt_online_spec(work.spec.formula)
        outputs = [float(spec.update(t, rows[t])) for t in range(warm)]
        start = _now()
        timed = [spec.update(t, rows[t]) for t in range(warm, warm + steps)]
        best = min(best, _since(start))
        outputs += [float(v) for v in timed]
    return best, outputs, horizon


def time_stlc(work: Workload, trace: np.ndarray, mode: Mode, rounds: int,
              profiler: Any = None) -> tuple[Seconds, np.ndarray, int]:
    """Best (by wall time) seconds for `mode.steps` steps pushed in `mode.chunk`s after a
    warm-up, the values returned `(streams, m)` (warm-up included) and the steps pushed.
    The chunks are made contiguous arrays untimed (what a producer hands over); `profiler`
    (a `cProfile.Profile`), when given, runs during the timed pushes only."""
    warm = warm_steps(work, mode.chunk)
    total = warm + mode.steps
    data = trace[: mode.streams, :total]
    chunks = [np.ascontiguousarray(data[:, i: i + mode.chunk]) for i in range(0, total,
                                                                            mode.chunk)]
    if not mode.batched:
        chunks = [c[0] for c in chunks]
    spec = work.spec
    batch = mode.streams if mode.batched else None
    first = warm // mode.chunk
    best, values = (math.inf, math.inf), np.empty((mode.streams, 0))
    for _ in range(rounds):
        mon = stlc.monitor(spec, batch=batch)
        out = [mon.push(c) for c in chunks[:first]]
        if profiler is not None:
            profiler.enable()
        start = _now()
        timed = [mon.push(c) for c in chunks[first:]]
        best = min(best, _since(start))
        if profiler is not None:
            profiler.disable()
        values = np.concatenate([np.atleast_2d(v) for v in out + timed], axis=-1)
    return best, values, total


def compare(ours: np.ndarray, theirs: np.ndarray) -> str:
    if ours.shape != theirs.shape:
        return f"MISMATCH: {ours.shape} values against {theirs.shape}"
    differ = int(np.sum(~((ours == theirs) | (np.isnan(ours) & np.isnan(theirs)))))
    if differ:
        return f"MISMATCH: {differ} of {ours.size} values differ"
    return f"ok ({ours.size:,} values)"


def run_workload(work: Workload, size: Sizes, rounds: int) -> list[Row]:
    longest = max(warm_steps(work, m.chunk) + m.steps for m in size.modes)
    streams = max(m.streams for m in size.modes)
    trace = waves(np.random.default_rng([SEED, work.window, len(work.family)]), streams,
                  max(longest, warm_steps(work, 1) + size.rtamt_steps))
    (wall, cpu), theirs, horizon = time_rtamt(work, trace[0], size.rtamt_steps, rounds)
    reference = Row(work.key, work.family, work.window, "rtamt", "1 x 1 (update)", 1, 1,
                    size.rtamt_steps, wall, cpu, f"horizon {horizon}")
    rows = [reference]
    kernel = stlc.compile(work.spec)
    for mode in size.modes:
        (wall, cpu), ours, total = time_stlc(work, trace, mode, rounds)
        offline = kernel.signal(trace[: mode.streams, :total])[:, : ours.shape[1]]
        check = "= Kernel.signal " + compare(ours, offline)
        if mode.streams == 1:
            # stlc's value of step s and rtamt's update of sample s + horizon
            n = min(ours.shape[1], len(theirs) - horizon)
            check = "= rtamt " + compare(ours[0, :n], np.array(theirs[horizon: horizon + n])) \
                + "; " + check
        row = Row(work.key, work.family, work.window, "stlc", mode.label, mode.streams,
                  mode.chunk, mode.streams * mode.steps, wall, cpu, check)
        row.ratio = reference.us_per_sample / row.us_per_sample
        row.cpu_ratio = reference.cpu_us_per_sample / row.cpu_us_per_sample
        row.values += " (disturbed: wall > 1.2 × CPU)" if reference.disturbed or row.disturbed \
            else ""
        rows.append(row)
    return rows


# --------------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------------

GOALS = {"1 x 1": 10.0}
"""The issue's goals as rtamt / stlc: one-sample pushes at least 10x faster than rtamt's
update; every chunked or batched way at least 100x rtamt's throughput; flat in w."""
FLAT = 1.5
DISTURBED = 1.2
"""`flat in w`: stlc's slowest µs a sample over its µs a sample at the family's smallest
window (a cost that falls as w grows is flat enough; one that grows is not)."""


def goal(mode: str) -> float:
    return GOALS.get(mode, 100.0)


def format_us(us: float) -> str:
    return f"{us:.3g}" if us < 1000 else f"{us:,.0f}"


def format_rate(per_s: float) -> str:
    for unit, size in (("M", 1e6), ("k", 1e3)):
        if per_s >= size:
            return f"{per_s / size:.3g} {unit}"
    return f"{per_s:.3g}"


def table(rows: Sequence[Row]) -> str:
    lines = ["| workload | monitor | streams x samples a push | µs / sample | (CPU) "
             "| samples / s | µs / push | rtamt / stlc | values |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ratio = "1" if r.ratio is None else f"{r.ratio:,.1f}"
        lines.append(f"| {r.workload} | {r.monitor} | {r.mode} | {format_us(r.us_per_sample)} "
                     f"| {format_us(r.cpu_us_per_sample)} "
                     f"| {format_rate(1e6 / r.us_per_sample)} | {format_us(r.us_per_push)} "
                     f"| {ratio} | {r.values} |")
    return "\n".join(lines)


def goals(rows: Sequence[Row]) -> str:
    modes = list(dict.fromkeys(r.mode for r in rows if r.monitor == "stlc"))
    lines = ["| family | w | " + " | ".join(f"{m} (goal ≥ {goal(m):g}×)" for m in modes)
             + " |", "|---|---|" + "---|" * len(modes)]
    for family in dict.fromkeys(r.family for r in rows):
        mine = [r for r in rows if r.family == family and r.monitor == "stlc"]
        for w in dict.fromkeys(r.window for r in mine):
            cells = []
            for m in modes:
                (r,) = [r for r in mine if r.window == w and r.mode == m]
                assert r.ratio is not None and r.cpu_ratio is not None
                verdict = "met" if r.ratio >= goal(m) else "**missed**"
                cpu = f" (CPU: {r.cpu_ratio:,.1f}×)" if "disturbed" in r.values else ""
                cells.append(f"{r.ratio:,.1f}× {verdict}{cpu}")
            lines.append(f"| {family} | {w} | " + " | ".join(cells) + " |")
        if len({r.window for r in mine}) > 1:
            cells = []
            for m in modes:
                ordered = [r for r in sorted(mine, key=lambda r: r.window) if r.mode == m]
                us = [r.us_per_sample for r in ordered]
                growth = max(us) / us[0]
                cpu_us = [r.cpu_us_per_sample for r in ordered]
                cpu = f" (CPU: {max(cpu_us) / cpu_us[0]:.2f})" \
                    if any("disturbed" in r.values for r in ordered) else ""
                cells.append(f"{growth:.2f} " + ("met" if growth <= FLAT else "**missed**")
                             + cpu)
            lines.append(f"| {family} | flat in w: slowest / smallest w (≤ {FLAT:g}) | "
                         + " | ".join(cells) + " |")
    return "\n".join(lines)


def machine() -> dict[str, str]:
    from importlib.metadata import version

    cpu = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": str(os.cpu_count()), "platform": platform.platform(),
            "stlc": stlc_revision(),
            "versions": f"python {platform.python_version()}, numpy {np.__version__}, "
                        f"rtamt {version('rtamt')}"}


def profile(key: str, quick: bool) -> str:
    """cProfile (CPU time) of stlc's pushes on one workload, for each way of pushing."""
    import cProfile
    import io
    import pstats

    (work,) = [w for w in workloads(quick) if w.key == key]
    size = sizes(quick)
    out = io.StringIO()
    for mode in size.modes:
        trace = waves(np.random.default_rng(SEED), mode.streams,
                      warm_steps(work, mode.chunk) + mode.steps)
        profiler = cProfile.Profile(time.process_time)
        (_, cpu), _, _ = time_stlc(work, trace, mode, 1, profiler)
        out.write(f"## {key}, stlc {mode.label}: {mode.steps // mode.chunk:,} pushes timed "
                  f"({cpu / (mode.streams * mode.steps) * 1e6:.3g} µs a sample under the "
                  "profiler), CPU time\n\n")
        pstats.Stats(profiler, stream=out).strip_dirs().sort_stats("tottime").print_stats(12)
    return out.getvalue()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="tiny sizes (seconds; for tests)")
    parser.add_argument("--rounds", type=int, default=3,
                        help="time every row this many times and keep the fastest")
    parser.add_argument("--only", action="append", metavar="PREFIX",
                        help="run only workloads whose key starts with PREFIX (repeatable)")
    parser.add_argument("--json", type=Path, help="write every row to this JSON file")
    parser.add_argument("--profile", metavar="WORKLOAD",
                        help="instead of the benchmark, profile stlc's pushes on one "
                             "workload, e.g. 'past w=100'")
    args = parser.parse_args(argv)
    works = workloads(args.quick)
    if args.profile is not None:
        if args.profile not in [w.key for w in works]:
            parser.error(f"--profile: unknown workload {args.profile!r}; one of "
                         + ", ".join(repr(w.key) for w in works))
        print(profile(args.profile, args.quick))
        return 0
    if args.only:
        works = [w for w in works if any(w.key.startswith(p) for p in args.only)]
        if not works:
            parser.error("--only matched no workload")
    load_before = os.getloadavg()
    started = time.perf_counter()
    size = sizes(args.quick)
    rows: list[Row] = []
    for work in works:
        rows += run_workload(work, size, max(1, args.rounds))
    elapsed = time.perf_counter() - started
    load_after = os.getloadavg()
    info = machine()
    loads = ", ".join(f"{a:.2f}" for a in load_before) + " at the start; " \
        + ", ".join(f"{a:.2f}" for a in load_after) + " at the end"
    print(f"# stlc streaming monitor against rtamt's online monitor"
          f"{' (--quick sizes)' if args.quick else ''}\n")
    print(f"- machine: {info['cpu']}, {info['cores']} cores; {info['platform']}")
    print(f"- {info['stlc']}; {info['versions']}")
    print(f"- load average (1, 5, 15 min): {loads}; the run took {elapsed:.0f} s")
    print(f"- one thread; each row the best of {max(1, args.rounds)} rounds by wall time "
          "(time.perf_counter), which the ratios use; (CPU): that round's time.process_time")
    print(f"- rtamt: one stream, `update` a sample, {size.rtamt_steps:,} timed samples; "
          "B streams cost B times as much. stlc: "
          + ", ".join(f"{m.label} ({m.steps:,} steps a stream)" for m in size.modes)
          + "; after a warm-up of w + 1 steps (whole chunks)\n")
    print(table(rows))
    print("\n## Goals (issue 14): rtamt's µs a sample over stlc's\n")
    print(goals(rows))
    if args.json is not None:
        stlc.publish_text(args.json, json.dumps(
            {"quick": args.quick, "rounds": args.rounds, "machine": info,
             "load": [load_before, load_after], "seconds": elapsed,
             "rows": [asdict(r) | {"us_per_sample": r.us_per_sample,
                                   "cpu_us_per_sample": r.cpu_us_per_sample} for r in rows]},
            indent=1), overwrite=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
