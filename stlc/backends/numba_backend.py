"""The `numba` backend: numpy semantics, with the hot paths compiled by numba.

What goes in: the same plans (`stlc.plan.schedule`) and traces as the numpy backend.
What comes out: the same values, from fewer passes over memory where it counts:

* **Fused value at t = 0.** When a spec's t = 0 plan is pointwise work on the trace columns,
  reductions over a time prefix (future min/max windows from t = 0, incl. an unbounded window
  of an unbounded window, which is one step's value) and pointwise work on those reductions
  (the shape of every box constraint and reach spec a planner scores), the whole plan becomes
  one compiled loop: each trace is read one time, every step's robustness is computed in
  registers, and the reductions run as it goes. No `(B, T)` intermediate is ever written. This
  is what an MPC planner calls per generation.

* **Fused whole signal** (`stlc.backends.numba_signal`): windows (of windows), `until` (and its
  dual under `neg`), past windows (a reversal flips the time a value is read in: past windows
  over mirrored ranges), shifts, over pointwise work on the columns, combined pointwise, tile
  by tile in one loop with van Herk/Gil-Werman windows; unbounded windows are scans carried
  from tile to tile. Extra memory is the tile buffers, whatever T is.

* **Staged whole signal** (`stlc.backends.numba_staged`): the plans the tiled loop leaves,
  those with unbounded windows in both time directions (an unbounded future min beside an
  unbounded past max), one trace row at a time, each temporal instruction a compiled pass into
  a buffer `T` long (van Herk for windows and for the `until` monoid of maps), pointwise work
  computed where it is read. So every plan of the language runs compiled for the whole signal.

The loops take every input form (`stlc.backends.loop_input`): a C-ordered array in place,
and a mapping's signals or a strided array's columns as they are, through a second build of
the loop over the plan remapped onto the columns it reads. Everything else (t = 0 plans with
`until`, shifts, reversal, or windows inside a reduction; signals of mixed dtypes) runs the
numpy op table unchanged.

NaN propagates exactly as in numpy (`np.minimum`/`np.maximum` semantics: a NaN operand gives
NaN; the t = 0 loop's fast lanes flag a NaN operand and redo their block, `fused_source`);
division by zero gives inf/NaN as in numpy (`error_model="numpy"`). Arithmetic stays in the
trace's dtype: constants are passed in as an array of that dtype, so float32 traces are
computed in float32 as numpy does.

numba compiles each spec's loop on first use per dtype (a fraction of a second); it is an
optional dependency (`pip install 'stlc[numba]'`), and `stlc compile` modules never use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stlc import ir
from stlc.backends.loop_input import FLOATS, constant_tables, loop_input
from stlc.backends.numba_signal import FusedSignal, signal_source
from stlc.backends.numba_staged import StagedSignal, staged_source
from stlc.backends.numba_template import HEAD, block, constants, lanes, render, source
from stlc.backends.numpy_backend import NumpyOps
from stlc.backends.scalar import JIT, column_index, helpers, require, template
from stlc.plan import Instr, Plan, plan_reads, reduction_levels, remap_columns

LANES = 4  # traces per pass of the fast loop: independent min/max chains the CPU overlaps

_FAST = {"min": "_fmn({}, {})", "max": "_fmx({}, {})"}
"""min/max in the fast lanes: one plain compare (`minsd`), NaN not propagated; a NaN operand
is flagged instead (`fused_source`)."""

_FUSED = """\
steps = {shape}[1]
last = steps - 1
rows = {shape}[0]
b = 0
while b < rows:
    end = rows
    if b + {lanes} <= rows:
        {flags}
        {fast_before}
        for t in range(steps):
            {fast}
        if not ({any_bad}):
            {fast_after}
            {fast_stores}
            b += {lanes}
            continue
        end = b + {lanes}
    while b < end:  # one trace at a time, numpy's min/max
        {before}
        for t in range(steps):
            {inside}
        {after}
        {stores}
        b += 1
"""
"""The t = 0 loop after `HEAD`: blocks of `LANES` traces, then one trace at a time."""


@dataclass
class _Statements:
    """The t = 0 loop's statements, as lane templates (`lanes`: `@` is the lane's suffix and
    `ROW` its trace index): per trace `before` the time loop (reduction accumulators), per
    step `inside` it (exact) and `fast` (the fast lanes: plain min/max and NaN flags), and
    per trace `after` it (exact in both blocks)."""

    by_column: bool
    name: dict[int, str] = field(default_factory=dict)
    consts: list[float] = field(default_factory=list)
    before: list[str] = field(default_factory=list)
    inside: list[str] = field(default_factory=list)
    fast: list[str] = field(default_factory=list)
    after: list[str] = field(default_factory=list)
    known: set[int] = field(default_factory=set)
    """values that are not NaN in a fast block that sets no flag"""

    def flag(self, args: list[int]) -> list[str]:
        checks = [f"({self.name[a]} != {self.name[a]})" for a in args if a not in self.known]
        return [f"bad@ = bad@ | {' | '.join(checks)}"] if checks else []

    def add(self, ins: Instr, level: str, n_signals: int) -> bool:
        """Append instruction `ins` (computed `level`: per step, "T", or per trace); False
        where its column is out of range."""
        d, args = ins.dest, [self.name.get(a, "") for a in ins.args]
        self.name[d] = f"v{d}@"
        if ins.kind == "const":
            self.name[d] = f"c{len(self.consts)}"
            self.consts.append(float(ins.params[0]))
            if not math.isnan(self.consts[-1]):
                self.known.add(d)
        elif ins.kind == "signal":
            column = column_index(ins, n_signals)
            if column is None:
                return False
            load = (f"v{d}@ = x{column}[ROW, t]" if self.by_column
                    else f"v{d}@ = tr[ROW, t, {column}]")
            self.inside.append(load)
            self.fast.append(load)
        elif ins.kind in ir.POINTWISE:
            text = f"v{d}@ = {template(ins.kind).format(*args)}"
            if level != "T":
                self.after.append(text)
            elif ins.kind in _FAST:
                self.inside.append(text)
                self.fast += [*self.flag(list(ins.args)),
                              f"v{d}@ = {_FAST[ins.kind].format(*args)}"]
                self.known.add(d)
            else:
                self.inside.append(text)
                self.fast.append(text)
                if ins.kind in ("neg", "abs", "truth") and ins.args[0] in self.known:
                    self.known.add(d)
        else:  # headmin, headmax, first, last (reduction_levels admits nothing else)
            self.reduction(ins, args[0])
        return True

    def reduction(self, ins: Instr, src: str) -> None:
        d = ins.dest
        if ins.kind in ("first", "last"):
            self.before.append(f"v{d}@ = NAN")
            self.inside.append(f"if {'t == 0' if ins.kind == 'first' else 't == last'}:\n"
                               f"    v{d}@ = {src}")
            self.fast.append(self.inside[-1])
            return
        w = float(ins.params[0])
        kind = "min" if ins.kind == "headmin" else "max"
        self.before.append(f"v{d}@ = {'PINF' if kind == 'min' else 'NINF'}")
        exact = f"v{d}@ = {template(kind).format(f'v{d}@', src)}"
        # the accumulator starts at +-inf and in a fast block only ever takes `src` values
        # that were flagged if NaN: only `src` is checked
        plain = "\n".join([*self.flag([ins.args[0]]),
                           f"v{d}@ = {_FAST[kind].format(f'v{d}@', src)}"])
        if not math.isinf(w):  # a prefix [0, w] of the trace
            exact, plain = (f"if t <= {int(w)}:\n" + "\n".join(block([text], "    "))
                            for text in (exact, plain))
        self.inside.append(exact)
        self.fast.append(plain)


def fused_source(plan: Plan, n_signals: int, *,
                 by_column: bool = False) -> tuple[str, list[float]] | None:
    """Python source of `fused(tr, k, out)` computing `plan` (at t = 0) in one loop, and the
    constants `k` it reads (after +inf, -inf and NaN); None where the plan does not fit.

    `tr` is the trace `(B, T, n_signals)`, or (`by_column`) a tuple of `n_signals` arrays
    `(B, T)`, column j of the plan in `tr[j]` (`stlc.backends.loop_input`).

    The plans taken are those `stlc.plan.reduction_levels` admits: `T` values are computed
    inside the time loop, reductions run as it goes, `B` values come after it. The loop is
    the template `_FUSED`; its statements (`_Statements`) are lane templates
    (`numba_template.lanes`: `@` is the lane's suffix and `ROW` its trace index).

    Two blocks. The fast one runs `LANES` traces side by side (their reductions are
    independent dependency chains) with every min/max inside the time loop a plain compare
    (`_fmn`/`_fmx`: one `minsd`/`maxsd`, against numpy's NaN-propagating min, which is two
    compares and two blends on the chain); it sets `bad` where an operand of one of them is
    NaN (`_FAST`). The exact one (numpy's `_mn`/`_mx`) runs one trace at a time: the
    remainder of the batch, and again every lane of a fast block that set `bad`. Why that
    is numpy's value: every other op rounds the same in both blocks, and min/max over
    non-NaN operands is the same number whichever compare picks it (a tie of -0.0 and 0.0
    may keep the other zero, equal under `==`, as in the tiled windows), so a block that
    saw no NaN operand computed exactly the exact block's values. Measured
    (`benchmarks/bench_kernels.py --split`, docs/benchmarks.md run F, load ~10): W1's loop
    12.6 us against 17.9 us with numpy's min/max in the lanes (1.42x), W4's 2.9 against 3.1
    (three steps a trace: short chains).
    """
    level = reduction_levels(plan)
    if level is None:
        return None
    made = _Statements(by_column)
    for ins in plan.instrs:
        if not made.add(ins, level[ins.dest], n_signals):
            return None
    result = made.name[plan.result]
    body = render(_FUSED, shape="x0.shape" if by_column else "tr.shape", lanes=LANES,
                  flags=[f"bad_{lane} = False" for lane in range(LANES)],
                  fast_before=lanes(made.before, LANES), fast=lanes(made.fast, LANES),
                  any_bad=" or ".join(f"bad_{lane}" for lane in range(LANES)),
                  fast_after=lanes(made.after, LANES),
                  fast_stores=lanes([f"out[ROW] = {result}"], LANES),
                  before=lanes(made.before, 1), inside=lanes(made.inside, 1),
                  after=lanes(made.after, 1), stores=lanes([f"out[ROW] = {result}"], 1))
    columns = [f"x{j} = tr[{j}]" for j in range(n_signals)] if by_column else []
    return source(render(HEAD, entry="fused", params="tr, k, out",
                         body=[*constants(len(made.consts)), *columns, *body])), made.consts


class FusedValue:
    """The fused t = 0 kernel of a plan, compiled for both layouts of
    `stlc.backends.loop_input` (the whole C-ordered trace; the plan's columns apart, for
    mappings and strided arrays), with the numpy kernel for whatever neither takes (mixed
    dtypes, inputs the generic path should diagnose)."""

    def __init__(self, source: str, consts: list[float], n_signals: int, generic: Any, *,
                 by_column: str | None = None, reads: tuple[tuple[int, str], ...] = ()) -> None:
        nb = require()
        self.source = source
        self.by_column_source = by_column
        self._fn = self._compile(nb, source)
        self._by_column: Any = None if by_column is None else self._compile(nb, by_column)
        self._k = constant_tables(consts)
        self._entry: dict[Any, tuple[Any, np.ndarray]] = {}  # the planner's call: `__call__`
        self._s = n_signals
        self._reads = reads
        self._generic = generic
        self._asarray = NumpyOps().asarray  # the generic kernel's conversion, exactly

    @staticmethod
    def _compile(nb: Any, source: str) -> Any:
        namespace: dict[str, Any] = dict(helpers())
        exec(compile(source, "<stlc fused kernel>", "exec"), namespace)
        return nb.njit(**JIT)(namespace["fused"])

    def __call__(self, trace: Any) -> Any:
        # The planner's call, a `(B, T, S)` C-ordered, aligned, writeable float array, skips
        # everything it can (each check is ~0.1 us against a 2-10 us loop; numbers in
        # docs/benchmarks.md): one dict lookup by dtype gives the compiled loop's entry point
        # for exactly that array type (numba's dispatcher, which types every argument on
        # every call, is bypassed) and its constants. Every other form: `_call`.
        entry = self._entry.get(trace.dtype) if type(trace) is np.ndarray else None
        if entry is not None and trace.ndim == 3 and trace.shape[2] == self._s:
            flags = trace.flags
            if flags.c_contiguous and flags.aligned and flags.writeable and trace.shape[1]:
                out = np.empty(trace.shape[0], trace.dtype)
                entry[0](trace, entry[1], out)
                return out
        return self._call(trace)

    def _call(self, trace: Any) -> Any:
        if (type(trace) is np.ndarray and trace.ndim >= 2 and trace.shape[-1] == self._s
                and trace.dtype.type in FLOATS and trace.dtype.isnative
                and trace.flags.c_contiguous and trace.shape[-2] >= 1):
            lead = trace.shape[:-2]
            tr: Any = trace.reshape(-1, trace.shape[-2], self._s)
            dtype, fn, rows = trace.dtype.type, self._fn, tr.shape[0]
        else:
            got = loop_input(trace, self._asarray, self._s, self._reads)
            if got is None or (got.array is None and self._by_column is None):
                return self._generic(trace)
            lead, dtype, rows = got.lead, got.dtype, got.rows
            tr, fn = (got.array, self._fn) if got.array is not None else (
                got.columns, self._by_column)
        out = np.empty(rows, dtype=dtype)
        k = self._k[dtype]
        fn(tr, k, out)
        if fn is self._fn and tr.dtype not in self._entry:
            self._remember(tr, k, out)
        return out.reshape(lead) if lead else out[0]

    def _remember(self, tr: np.ndarray, k: np.ndarray, out: np.ndarray) -> None:
        """Keep the entry point numba compiled for a C-ordered, aligned, writeable
        `(B, T, S)` array of `tr`'s dtype (what `__call__` checks before calling it)."""
        flags = tr.flags
        if not (flags.c_contiguous and flags.aligned and flags.writeable
                and tr.dtype.isnative):
            return
        nb = require()
        types = tuple(nb.typeof(a) for a in (tr, k, out))
        compiled = self._fn.overloads.get(types)
        if compiled is not None:
            self._entry[tr.dtype] = (compiled.entry_point, k)


class NumbaOps(NumpyOps):
    """The numpy op table, for every plan the fused loop does not take."""

    name = "numba"

    def __init__(self, smooth: float | None = None) -> None:
        require()
        super().__init__(smooth)


def fast_paths(value_plan: Plan, signal_plan: Plan, n_signals: int, value: Any,
               signal: Any) -> tuple[Any, Any]:
    """The registry's hook (`stlc.backends`): the fused t = 0 loop where `value_plan` fits it,
    the tiled whole-signal loop where `signal_plan` fits that; the generic functions elsewhere."""
    fused = fused_source(value_plan, n_signals)
    if fused is not None:  # one compiled loop, for each layout (stlc.backends.loop_input)
        reads = plan_reads(value_plan)
        by_column = fused_source(remap_columns(value_plan), len(reads), by_column=True)
        value = FusedValue(*fused, n_signals, value, reads=reads,
                           by_column=None if by_column is None or not reads else by_column[0])
    whole = signal_source(signal_plan, n_signals)
    if whole is not None:  # windows (of windows) over pointwise work: tiles, one loop
        reads = plan_reads(signal_plan)
        columns = signal_source(remap_columns(signal_plan), len(reads), by_column=True)
        signal = FusedSignal(whole, n_signals, signal, reads=reads,
                             by_column=None if columns is None or not reads else columns)
        return value, signal
    staged = staged_source(signal_plan, n_signals)
    if staged is not None:  # until, reversal (past operators), shifts with finite fills
        reads = plan_reads(signal_plan)
        rows = staged_source(remap_columns(signal_plan), len(reads), by_column=True)
        signal = StagedSignal(staged, n_signals, signal, reads=reads,
                              by_column=None if rows is None or not reads else rows)
    return value, signal


__all__ = ["LANES", "FusedValue", "NumbaOps", "fast_paths", "fused_source"]
