"""Streaming monitors: a spec's robustness signal, step by step, as samples arrive.

What goes in: a checked `Spec`, then chunks of samples: `(n, S)` arrays in schema column order
(or `(B, n, S)` with `batch=B` parallel streams), or a mapping `name -> (n,)` / `(B, n)`.
What comes out: from each `push`, the values of the steps that became final with it; from
`close`, the rest, with windows clipped at the end of the trace. Everything `push` and `close`
return, concatenated, is `stlc.compile(spec).signal(trace)` of the whole trace
(docs/monitor.md says exactly how equal). With `first_only=True` the monitor tracks only the
value at step 0 (`stlc.compile(spec)(trace)`, the trace's robustness), in memory bounded by
the spec's windows even when it has unbounded future operators. Before a value is final,
`provisional()` gives what `close()` would give now, and `bounds()` sound bounds on it.
With `interpolation="constant"|"linear"` the samples are timestamped (`push(samples,
time=ts)`) and the values are `stlc.dense.signal`'s, computed by `stlc.monitor_dense`
(docs/monitor.md, "Dense time"); everything below is the discrete monitor.

The spec is lowered once (`stlc.lower`) and the IR evaluated node by node (the nodes are
`stlc.stream`), each node a small stream that turns the new final values of its arguments into
its own new final values (in numpy; one float64 stream with `batch=None` runs the same nodes
as generated Python, `stlc.monitor_scalar`, ~2 µs a one-sample push instead of ~70):

* pointwise nodes use the numpy op table itself (`NumpyOps`), on arguments aligned by FIFOs;
* a bounded window is van Herk/Gil-Werman over blocks of w + 1 steps (`_Sliding`): a running
  prefix of the current block, the suffixes of the previous one, O(1) amortised a sample for
  min and max whatever w, O(w) memory; a future window's value at t is final w steps after t;
* `until` is the same sliding window over a monoid of maps (`_Maps`): a step s is the map
  x -> max(g(s), min(f(s), x)), and the until at t composes its window's maps;
* `shift` (a window's lower bound, `next`) drops or delays samples;
* past operators are lowered as time reversals (`rev(winmin(rev f))`): under a `rev` the
  monitor evaluates the reversed graph forwards, where a future window becomes a past one
  (the same `_Sliding`, delay 0), a shift becomes a delay line, and `until` becomes `since`
  (the maps composed in the other order);
* an unbounded future window or until (`_Unbounded`) is final only at the end of the trace:
  it keeps the inputs of the steps whose values are wanted, and folds the rest into one
  running extreme or map.

The monitor's `delay` is the spec's future horizon, from the IR intervals: the sum of future
window widths and shifts along the worst path, less what past shifts absorb (`_PastShift`);
inf with an unbounded future operator. Each node keeps only the steps some consumer wants
(`need`): all of them by default, step 0 alone at the root with `first_only`.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from stlc import ast, ir
from stlc.backends.numpy_backend import NumpyOps
from stlc.diagnostics import Diagnostic, StlError
from stlc.ir import Op
from stlc.lower import lower_spec
from stlc.program import Spec
from stlc.stream import (
    EXACT,
    INF,
    LOWER,
    UPPER,
    Array,
    Direction,
    _Builder,
    _check_supported,
    _Column,
    _delay,
    _Node,
)

if TYPE_CHECKING:
    from stlc.monitor_dense import DenseStream
    from stlc.monitor_scalar import ScalarEngine

__all__ = ["MAX_MONITOR_WINDOW", "Monitor", "monitor"]

MAX_MONITOR_WINDOW = 1 << 20
"""Most steps one window (or past delay line) of a discrete monitor may span: 1,048,576. A
window of w steps holds two blocks of w values from the start (`_Sliding`, 16 MiB a stream
at this limit, twice that for `until`), and `once[a, b]` a line of a values, so a longer one
is refused (E0701) before anything is allocated; `stlc eval` evaluates such a spec on a
recorded trace, clipping the window there. Dense-time monitors hold samples, not steps, and
have no such limit."""

_FLOAT64 = np.dtype(np.float64)
_empty, _ndarray = np.empty, np.ndarray  # a global lookup less in the one-sample push
_SLICE = 4096  # rows of a chunk made Python lists at a time, on the per-sample engine


class Monitor:
    """A streaming monitor of one spec's robustness signal. See the module docstring.

    >>> import numpy as np, stlc
    >>> program = stlc.check(stlc.parse("signal x: float\\nspec s = always[0, 2] (x < 1)"))
    >>> mon = Monitor(program.spec("s"))
    >>> mon.delay
    2
    >>> mon.push(np.array([[0.5], [0.25], [0.75]]))
    array([0.25])
    >>> mon.close()
    array([0.25, 0.25])

    Args:
        spec: a checked spec.
        batch: `B` parallel streams: pushes take `(B, n, S)` and return `(B, m)`, on the
            numpy engine (`batch=1` too: the fast one for big chunks of one stream). None:
            one stream, on the per-sample engine when its samples are float64.
        first_only: track only the value at step 0 (the trace's robustness): `push` returns
            it once final, `close` if not before. Unbounded future operators then keep
            O(1) state instead of every step's input.
        interpolation: "constant" or "linear": timestamped samples in dense time,
            `push(samples, time=ts)`, the values of `stlc.dense.signal` out
            (`stlc.monitor_dense`; `delay` is then the horizon in seconds). None: steps.
        tolerance: with `interpolation`, the width in seconds within which two instants
            are one, used by every evaluation (None: each evaluation's own, see
            docs/monitor.md "Dense time").
    """

    def __init__(self, spec: Spec, *, batch: int | None = None, first_only: bool = False,
                 interpolation: str | None = None, tolerance: float | None = None) -> None:
        self.spec = spec
        self.batch = batch
        self.first_only = first_only
        self.interpolation = interpolation
        self.names = spec.schema.names
        self.emitted = 0
        self.samples = 0
        self.closed = False
        self._dense: DenseStream | None = None
        # One float64 stream runs on the per-sample engine (`stlc.monitor_scalar`), whose
        # graph is `_nodes`; everything else on the numpy nodes themselves.
        self._scalar: ScalarEngine | None = None
        self._open: ScalarEngine | None = None  # `_scalar` until `close`
        if interpolation is not None:
            from stlc.monitor_dense import DenseStream

            self._dense = DenseStream(spec, batch=batch, first_only=first_only,
                                      interpolation=interpolation, tolerance=tolerance)
            self.delay: float = self._dense.horizon
            return
        if tolerance is not None:
            raise ValueError("`tolerance` is for dense time: give `interpolation` too")
        self.ir = lower_spec(spec)
        self._width = len(self.names)
        self._row = (1, self._width)  # the shape of a one-sample push
        _check_supported(self.ir)
        _check_windows(spec, self.ir)
        self._nodes: list[_Node] | None = None
        self.delay = _delay(self.ir)

    def __repr__(self) -> str:
        first = ", first_only=True" if self.first_only else ""
        dense = "" if self.interpolation is None else f", interpolation={self.interpolation!r}"
        return f"Monitor({self.spec.name!r}, delay={self.delay}{first}{dense})"

    @property
    def buffered(self) -> int:
        """How many step values the monitor holds per stream (bounded by its windows, unless
        an unbounded future operator must keep every step until `close`)."""
        if self._dense is not None:
            return self._dense.buffered
        if self._scalar is not None:
            return self._scalar.held()
        return sum(node.held() for node in self._nodes or ())

    def push(self, samples: Any, time: Any = None) -> Array:
        """The values of the steps that became final with these samples, `(m,)` or `(B, m)`;
        `time`: their times in seconds, for a monitor built with `interpolation`."""
        scalar = self._open
        if scalar is not None and time is None and type(samples) is _ndarray \
                and samples.dtype is _FLOAT64:
            # The per-sample engine's fast path: an (n, S) float64 array, one sample inline.
            if samples.shape == self._row:
                n = self.samples
                if n >= scalar.end:
                    scalar.enter()
                self.samples = scalar.samples = n + 1
                value = scalar.step(samples.tolist()[0])
                if value is None:
                    return _empty(0)
                self.emitted += 1
                one = _empty(1)
                one[0] = value
                return one
            if len(samples.shape) == 2 and samples.shape[1] == self._width:
                return self._push_rows(scalar, samples)
        if self._dense is not None or time is not None:
            return self._push_dense(samples, time)
        columns = self._columns(samples)
        first = self._nodes is None
        nodes = self._build(columns[0].dtype)
        if first and self.batch is None and self._dtype == np.float64:
            from stlc.monitor_scalar import ScalarEngine

            scalar = self._scalar = self._open = ScalarEngine(nodes, self._width)
        if scalar is not None:
            return self._push_rows(scalar, np.stack(columns, axis=-1)[0])
        n = columns[0].shape[-1]
        self.samples += n
        return self._emit(self._run(nodes, columns, n, None))

    def _push_rows(self, scalar: ScalarEngine, samples: Array) -> Array:
        """An (n, S) chunk through the per-sample engine, in slices, so that the rows as
        Python lists take O(a slice) memory, not O(the chunk)."""
        pieces: list[Array] = []
        for start in range(0, samples.shape[0], _SLICE):
            rows = samples[start: start + _SLICE].tolist()
            self.samples += len(rows)
            out = scalar.push(rows)
            self.emitted += len(out)
            if out:
                pieces.append(np.array(out, dtype=np.float64))
        if not pieces:
            return _empty(0)
        return pieces[0] if len(pieces) == 1 else np.concatenate(pieces)

    def _push_dense(self, samples: Any, time: Any) -> Array:
        if self._dense is None:
            raise ValueError("`time=` needs a dense-time monitor: build it with "
                             "`interpolation=\"constant\"` or `\"linear\"`")
        if self.closed:
            raise ValueError("the monitor is closed")
        out = self._dense.push(samples, time)
        self.samples = self._dense.samples
        return self._emit(out)

    def _dense_finish(self, what: str, closing: bool) -> Array:
        assert self._dense is not None
        if self.closed:
            raise ValueError("the monitor is already closed")
        if not self.samples:
            raise ValueError(f"a trace needs at least one sample before `{what}`")
        out = self._dense.finish(closing=closing)
        if not closing:
            return self._shaped(out)
        self.closed = True
        return self._emit(out)

    def close(self) -> Array:
        """The end of the trace: the values of the remaining steps, windows clipped."""
        if self._dense is not None:
            return self._dense_finish("close", closing=True)
        nodes = self._pending("close")
        self.closed = True
        self._open = None
        if self._scalar is not None:
            return self._emit(np.array(self._scalar.finish(), dtype=np.float64)[None])
        return self._emit(self._finish(nodes))

    def provisional(self) -> Array:
        """What `close()` would return if the trace ended now, without ending it: the values
        of the steps not yet final, each computed on the samples so far (for step 0, the
        robustness of the trace so far). On the numpy engine it costs a copy of the nodes'
        state; the per-sample engine finishes without changing its state."""
        if self._dense is not None:
            return self._dense_finish("provisional", closing=False)
        if self._scalar is not None:
            self._pending("provisional")
            return np.array(self._scalar.finish(), dtype=np.float64)
        return self._shaped(self._finish(copy.deepcopy(self._pending("provisional"))))

    def bounds(self) -> tuple[Array, Array]:
        """Sound bounds `(lower, upper)` on the final values of the steps not yet final, from
        the samples so far, whatever samples follow (NaN samples aside: those make values
        NaN). Where the spec's operators say the value can only fall (a clipped `always`, an
        `until` that may yet find its witness rises...), `provisional()` is the upper (or
        lower) bound; the other side, and both where they do not say, is infinite."""
        values = self.provisional()
        direction = self._direction()
        if direction == EXACT:
            return values, values
        lower = np.full_like(values, -INF)
        upper = np.full_like(values, INF)
        if direction == UPPER:
            upper = np.where(np.isnan(values), INF, values)
        elif direction == LOWER:
            lower = np.where(np.isnan(values), -INF, values)
        return lower, upper

    # ----------------------------------------------------------------------------------------

    def _pending(self, what: str) -> list[_Node]:
        if self.closed:
            raise ValueError("the monitor is already closed")
        if self._nodes is None or not self.samples:
            raise ValueError(f"a trace needs at least one sample before `{what}`")
        return self._nodes

    def _finish(self, nodes: list[_Node]) -> Array:
        empty = np.empty((self._batch_size(), 0), dtype=self._dtype)
        return self._run(nodes, [empty] * len(self.names), 0, self.samples)

    def _direction(self) -> Direction:
        if self._dense is not None:
            from stlc.monitor_dense import direction

            return direction(self.spec.formula)
        nodes = self._build(self._dtype)
        directions: list[Direction] = []
        for node in nodes:
            directions.append(node.direction([directions[a] for a in node.args]))
        return directions[-1]

    def _emit(self, out: Array) -> Array:
        self.emitted += out.shape[-1]
        return self._shaped(out)

    def _shaped(self, out: Array) -> Array:
        return out if self.batch is not None else out[0]

    def _batch_size(self) -> int:
        return 1 if self.batch is None else self.batch

    def _columns(self, samples: Any) -> list[Array]:
        if self.closed:
            raise ValueError("the monitor is closed")
        ops = NumpyOps()
        want = 1 if self.batch is None else 2
        if isinstance(samples, Mapping):
            columns = []
            for name in self.names:
                if name not in samples:
                    raise ValueError(f"signal `{name}` missing from the samples")
                a = ops.asarray(samples[name])
                if a.ndim != want:
                    raise ValueError(f"signal `{name}` needs {want} dimension(s), not {a.ndim}")
                columns.append(a.reshape(self._batch_size(), -1))
        else:
            a = ops.asarray(samples)
            if a.ndim != want + 1 or a.shape[-1] != len(self.names) \
                    or (self.batch is not None and a.shape[0] != self.batch):
                shape = ("(n, " if self.batch is None else f"({self.batch}, n, ") \
                    + f"{len(self.names)})"
                raise ValueError(f"samples need shape {shape}, not {a.shape}")
            a = a.reshape(self._batch_size(), a.shape[-2], a.shape[-1])
            columns = [a[..., i] for i in range(a.shape[-1])]
        if self._nodes is not None and columns[0].dtype != self._dtype:
            raise ValueError(f"samples changed dtype from {self._dtype} to {columns[0].dtype}")
        return columns

    def _build(self, dtype: Any) -> list[_Node]:
        if self._nodes is None:
            self._dtype = dtype
            nodes = _Builder(self._batch_size(), dtype).build(self.ir)
            nodes[-1].need = 0 if self.first_only else INF
            for node in reversed(nodes):  # consumers come after their arguments
                for a, need in zip(node.args, node.arg_needs(), strict=True):
                    nodes[a].need = max(nodes[a].need, need)
            self._nodes = nodes
        return self._nodes

    @staticmethod
    def _run(nodes: list[_Node], columns: list[Array], n: int, steps: int | None) -> Array:
        values: list[Array] = []
        for node in nodes:
            inputs = columns if isinstance(node, _Column) else [values[a] for a in node.args]
            out = node.feed(inputs, n) if steps is None else node.finish(inputs, steps)
            wanted = node.need + 1 - node.produced
            node.produced += out.shape[-1]
            if wanted < out.shape[-1]:
                out = out[..., : max(0, int(wanted))]
            values.append(out)
        return values[-1]


def monitor(spec: Spec, *, batch: int | None = None, first_only: bool = False,
            interpolation: str | None = None, tolerance: float | None = None) -> Monitor:
    """A streaming monitor of `spec` (numpy); see `Monitor`.

    Examples:
        >>> import numpy as np, stlc
        >>> program = stlc.check(stlc.parse("signal x: float\\nspec s = always[0, 1] (x < 1)"))
        >>> mon = stlc.monitor(program.spec("s"))
        >>> mon.push(np.array([[0.5], [0.25], [0.75]]))
        array([0.5 , 0.25])
    """
    return Monitor(spec, batch=batch, first_only=first_only, interpolation=interpolation,
                   tolerance=tolerance)


def _held_steps(root: Op) -> float:
    """The most steps a stream node of `root` allocates for one window: w + 1 for a finite
    window or until (forwards or under a `rev`), k for a shift under a `rev` (a delay line
    that starts full); future shifts and unbounded windows hold what arrives."""
    most = 0.0
    seen: set[tuple[int, bool]] = set()
    stack = [(root, False)]
    while stack:
        node, reversed_ = stack.pop()
        if (id(node), reversed_) in seen:
            continue
        seen.add((id(node), reversed_))
        if node.kind in ("winmin", "winmax", "until") and float(node.arg[0]) != INF:
            most = max(most, float(node.arg[0]) + 1)
        elif node.kind == "shift" and reversed_:
            most = max(most, float(node.arg[0]))
        inner = reversed_ != ir.ROWS[node.kind].reverses_time
        stack.extend((a, inner) for a in node.args)
    return most


def _widest(formula: ast.Node) -> ast.Interval | None:
    """The written interval that spans the most steps (what a diagnostic points at)."""
    best: tuple[float, ast.Interval] | None = None
    stack = [formula]
    while stack:
        node = stack.pop()
        interval = getattr(node, "interval", None)
        if isinstance(interval, ast.Interval):
            width = max(interval.hi - interval.lo if interval.hi != INF else 0, interval.lo)
            if best is None or width > best[0]:
                best = (width, interval)
        stack.extend(reversed(ast.children(node)))
    return None if best is None else best[1]


def _check_windows(spec: Spec, root: Op) -> None:
    """Raise E0701 when a window of `root` spans more than `MAX_MONITOR_WINDOW` steps."""
    steps = _held_steps(root)
    if steps <= MAX_MONITOR_WINDOW:
        return
    interval = _widest(spec.formula)
    span = interval.span if interval is not None else spec.formula.span
    source = spec.source
    raise StlError([Diagnostic(
        "E0701", f"spec `{spec.name}` cannot be monitored: a window spans {steps:,.0f} steps",
        span, label=f"{steps:,.0f} steps", path=source.path if source is not None else "",
        help=f"the streaming monitor holds each window in memory, at most "
             f"{MAX_MONITOR_WINDOW:,} steps; `stlc eval` evaluates the spec on a recorded "
             "trace, where windows are clipped at its end")], [source] if source else [])
