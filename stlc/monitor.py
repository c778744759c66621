"""Streaming monitors: a spec's robustness signal, step by step, as samples arrive (numpy).

What goes in: a checked `Spec`, then chunks of samples: `(n, S)` arrays in schema column order
(or `(B, n, S)` with `batch=B` parallel streams), or a mapping `name -> (n,)` / `(B, n)`.
What comes out: from each `push`, the values of the steps that became final with it; from
`close`, the rest, with windows clipped at the end of the trace. Everything `push` and `close`
return, concatenated, is `stlc.compile(spec).signal(trace)` of the whole trace
(docs/monitor.md says exactly how equal, and which operators are not yet supported).

The spec is lowered once (`stlc.lower`) and the IR evaluated node by node, each node a small
stream that turns the new final values of its arguments into its own new final values:

* pointwise nodes use the numpy op table itself (`NumpyOps`), on arguments aligned by FIFOs;
* a bounded future window over [t, t + w] is van Herk/Gil-Werman over blocks of w + 1 steps
  (`_Sliding`): a running prefix extreme of the current block, the suffix extremes of the
  previous one, O(1) amortised a sample whatever w, O(w) memory; its value at t is final
  w steps after t;
* `shift` (a window's lower bound, `next`) drops or delays samples;
* past operators are lowered as time reversals (`rev(winmin(rev f))`): under a `rev` the
  monitor evaluates the reversed graph forwards, where a future window becomes a past one
  (the same `_Sliding`, delay 0), a shift becomes a delay line, and `until` becomes `since`
  (`_Since`: a running recurrence, or for a bounded window a two-stack queue of composed
  maps).

The monitor's `delay` is the spec's future horizon, from the IR intervals: the sum of future
window widths and shifts along the worst path, less what past shifts absorb (`_PastShift`).
Memory is O(the spec's windows) whatever the length of the stream (`buffered` counts what
is held).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

from stlc import ir
from stlc.backends.numpy_backend import NumpyOps
from stlc.ir import Op
from stlc.lower import lower_spec
from stlc.program import Spec

__all__ = ["Monitor", "monitor"]

Array: TypeAlias = npt.NDArray[Any]
INF = math.inf


class _Fifo:
    """A queue of steps, `(B, k)` chunks; pushing and popping cost O(the steps moved)."""

    def __init__(self) -> None:
        self.chunks: deque[Array] = deque()
        self.size = 0

    def push(self, values: Array) -> None:
        if values.shape[-1]:
            self.chunks.append(values)
            self.size += values.shape[-1]

    def pop(self, n: int, empty: Array) -> Array:
        pieces: list[Array] = []
        while n:
            head = self.chunks[0]
            if head.shape[-1] <= n:
                pieces.append(self.chunks.popleft())
            else:
                pieces.append(head[:, :n])
                self.chunks[0] = head[:, n:]
            n -= pieces[-1].shape[-1]
            self.size -= pieces[-1].shape[-1]
        if not pieces:
            return empty
        return pieces[0] if len(pieces) == 1 else np.concatenate(pieces, axis=-1)


class _Node:
    """One IR node as a stream: `feed` takes its arguments' new final values `(B, n_i)` and
    returns its own; `finish` does the same at the end of the trace (`steps` long in all)."""

    args: tuple[int, ...] = ()
    delay = 0

    def __init__(self, batch: int, dtype: Any) -> None:
        self.batch, self.dtype = batch, dtype
        self.empty: Array = np.empty((batch, 0), dtype=dtype)

    def feed(self, inputs: list[Array], samples: int) -> Array:
        raise NotImplementedError

    def finish(self, inputs: list[Array], steps: int) -> Array:
        return self.feed(inputs, 0)

    def held(self) -> int:
        """How many steps' values this node holds (per stream)."""
        return 0


class _Column(_Node):
    def __init__(self, batch: int, dtype: Any, index: int) -> None:
        super().__init__(batch, dtype)
        self.index = index

    def feed(self, inputs: list[Array], samples: int) -> Array:
        return inputs[self.index]


class _Const(_Node):
    def __init__(self, batch: int, dtype: Any, value: float) -> None:
        super().__init__(batch, dtype)
        self.value = value

    def feed(self, inputs: list[Array], samples: int) -> Array:
        return np.full((self.batch, samples), self.value, dtype=self.dtype)


class _Pointwise(_Node):
    """A pointwise op of the numpy op table; constant operands stay Python floats, as in the
    offline kernels (`stlc.codegen`), and the others are aligned step by step."""

    def __init__(self, batch: int, dtype: Any, ops: NumpyOps, kind: str,
                 operands: list[int | float], delay: int) -> None:
        super().__init__(batch, dtype)
        self.function = getattr(ops, kind)
        self.operands = operands
        self.args = tuple(a for a in operands if isinstance(a, int))
        self.queues = [_Fifo() for _ in self.args]
        self.delay = delay

    def feed(self, inputs: list[Array], samples: int) -> Array:
        for queue, values in zip(self.queues, inputs, strict=True):
            queue.push(values)
        ready = min(q.size for q in self.queues)
        if not ready:
            return self.empty
        popped = iter([q.pop(ready, self.empty) for q in self.queues])
        operands = [next(popped) if isinstance(a, int) else a for a in self.operands]
        out: Array = np.asarray(self.function(*operands))
        return out

    def held(self) -> int:
        return sum(q.size for q in self.queues)


class _Sliding:
    """min or max of the last `length` values pushed (clipped at the first one), for every
    value pushed: van Herk/Gil-Werman over blocks of `length` steps, so each value costs O(1)
    amortised and the state is two blocks. The window ending at step j, in block k + 1, is the
    suffix extreme of block k from j - length + 1 combined with the prefix extreme of block
    k + 1 up to j: exactly the window's values, so NaN propagates as in `np.minimum`."""

    def __init__(self, batch: int, dtype: Any, length: int, kind: str) -> None:
        self.length = length
        self.ufunc: Any = np.minimum if kind == "min" else np.maximum
        self.identity = INF if kind == "min" else -INF
        self.block: Array = np.empty((batch, length), dtype=dtype)  # the current block
        self.pos = 0  # how many of its values have arrived
        self.prefix: Array = np.empty((batch,), dtype=dtype)
        # Suffix extremes of the previous whole block, and the identity after its end (the
        # window of the block's last step is the block itself); all identity before the
        # first block is whole, which clips the windows at step 0.
        self.suffix: Array = np.full((batch, length + 1), self.identity, dtype=dtype)
        self.whole_blocks = 0

    def push(self, x: Array) -> Array:
        n, length = x.shape[-1], self.length
        if not n:
            return x
        pieces: list[Array] = []
        i = 0
        if self.pos:
            i = min(n, length - self.pos)
            pieces.append(self._partial(x[:, :i]))
        whole = (n - i) // length
        if whole:
            pieces.append(self._whole(x[:, i: i + whole * length]))
            i += whole * length
        if i < n:
            pieces.append(self._partial(x[:, i:]))
        if not pieces:
            return x[:, :0]
        return pieces[0] if len(pieces) == 1 else np.concatenate(pieces, axis=-1)

    def _partial(self, seg: Array) -> Array:
        p, h = self.pos, seg.shape[-1]
        self.block[:, p: p + h] = seg
        run = self.ufunc.accumulate(seg, axis=-1)
        if p:
            run = self.ufunc(self.prefix[:, None], run)
        out: Array = self.ufunc(self.suffix[:, p + 1: p + h + 1], run)
        self.prefix = run[:, -1].copy()
        self.pos = p + h
        if self.pos == self.length:
            self.suffix[:, :-1] = self.ufunc.accumulate(self.block[:, ::-1], axis=-1)[:, ::-1]
            self.pos = 0
            self.whole_blocks += 1
        return out

    def _whole(self, seg: Array) -> Array:
        batch, length = seg.shape[0], self.length
        blocks = seg.reshape(batch, -1, length)
        run = self.ufunc.accumulate(blocks, axis=-1)
        suffix = self.ufunc.accumulate(blocks[..., ::-1], axis=-1)[..., ::-1]
        tail = np.full((batch, blocks.shape[1] - 1, 1), self.identity, dtype=seg.dtype)
        previous = np.concatenate(
            [self.suffix[:, None, 1:], np.concatenate([suffix[:, :-1, 1:], tail], axis=-1)],
            axis=1)
        out: Array = self.ufunc(previous, run).reshape(batch, -1)
        self.suffix[:, :-1] = suffix[:, -1]
        self.whole_blocks += blocks.shape[1]
        return out

    def tail(self, count: int) -> Array:
        """The extremes over [t, last] for the last `count` (< length) steps pushed."""
        current: Array = self.ufunc.accumulate(self.block[:, : self.pos][:, ::-1],
                                               axis=-1)[:, ::-1]
        if self.whole_blocks:
            previous = self.suffix[:, :-1]
            if self.pos:
                previous = self.ufunc(previous, self.prefix[:, None])
            current = np.concatenate([previous, current], axis=-1)
        return current[:, current.shape[-1] - count:]

    def held(self) -> int:
        return 2 * self.length + 1


class _FutureWindow(_Node):
    """winmin/winmax over [t, min(t + w, T - 1)], w finite: final w steps after t."""

    def __init__(self, batch: int, dtype: Any, arg: int, kind: str, w: int,
                 delay: int) -> None:
        super().__init__(batch, dtype)
        self.args, self.delay = (arg,), delay
        self.width = w
        self.window = _Sliding(batch, dtype, w + 1, kind)
        self.seen = 0

    def feed(self, inputs: list[Array], samples: int) -> Array:
        out = self.window.push(inputs[0])
        skip = max(0, self.width - self.seen)  # steps j < w end no whole window
        self.seen += inputs[0].shape[-1]
        return out[:, skip:]

    def finish(self, inputs: list[Array], steps: int) -> Array:
        done = self.feed(inputs, 0)
        return np.concatenate([done, self.window.tail(min(self.width, steps))], axis=-1)

    def held(self) -> int:
        return self.window.held()


class _PastWindow(_Node):
    """winmin/winmax under a time reversal: the extreme over [max(t - w, 0), t], final at t."""

    def __init__(self, batch: int, dtype: Any, arg: int, kind: str, w: float,
                 delay: int) -> None:
        super().__init__(batch, dtype)
        self.args, self.delay = (arg,), delay
        self.ufunc: Any = np.minimum if kind == "min" else np.maximum
        self.window = None if w == INF else _Sliding(batch, dtype, int(w) + 1, kind)
        self.running: Array | None = None

    def feed(self, inputs: list[Array], samples: int) -> Array:
        x = inputs[0]
        if self.window is not None:
            return self.window.push(x)
        if not x.shape[-1]:
            return x
        run: Array = self.ufunc.accumulate(x, axis=-1)
        if self.running is not None:
            run = self.ufunc(self.running[:, None], run)
        self.running = run[:, -1].copy()
        return run

    def held(self) -> int:
        return 1 if self.window is None else self.window.held()


class _FutureShift(_Node):
    """x(t + k), and `fill` for the last k steps: final k steps after t."""

    def __init__(self, batch: int, dtype: Any, arg: int, k: int, fill: float,
                 delay: int) -> None:
        super().__init__(batch, dtype)
        self.args, self.delay = (arg,), delay
        self.k, self.fill = k, fill
        self.seen = self.emitted = 0

    def feed(self, inputs: list[Array], samples: int) -> Array:
        skip = max(0, self.k - self.seen)
        self.seen += inputs[0].shape[-1]
        out = inputs[0][:, skip:]
        self.emitted += out.shape[-1]
        return out

    def finish(self, inputs: list[Array], steps: int) -> Array:
        done = self.feed(inputs, 0)
        rest = np.full((self.batch, steps - self.emitted), self.fill, dtype=self.dtype)
        return np.concatenate([done, rest], axis=-1)


class _PastShift(_Node):
    """A shift under a time reversal: `fill` for t < k, then x(t - k): a delay line.

    x(t - k) is final d steps after t - k (d: x's delay), so the value at t is final
    max(0, d - k) steps after t: a past shift absorbs the delay of what it shifts (this is
    what gives `since[a, b]`, whose lowering looks a steps ahead of t' = t - a, delay 0).
    """

    def __init__(self, batch: int, dtype: Any, arg: int, k: int, fill: float,
                 delay: int) -> None:
        super().__init__(batch, dtype)
        self.args, self.delay = (arg,), delay
        self.line = _Fifo()  # the k fills, then x's values not yet emitted
        self.line.push(np.full((batch, k), fill, dtype=dtype))
        self.samples = self.emitted = 0

    def feed(self, inputs: list[Array], samples: int) -> Array:
        self.samples += samples
        # The first k values (fills) could go at once; every node keeps to its delay instead,
        # so that after N samples exactly N - delay values have come out.
        return self._emit(inputs[0], max(0, self.samples - self.delay))

    def finish(self, inputs: list[Array], steps: int) -> Array:
        return self._emit(inputs[0], steps)

    def _emit(self, x: Array, upto: int) -> Array:
        self.line.push(x)
        ready = upto - self.emitted  # x(t - k) has arrived for every t < upto
        self.emitted += ready
        return self.line.pop(ready, self.empty)

    def held(self) -> int:
        return self.line.size


class _Since(_Node):
    """`until` under a time reversal: f since[0, w] g,
    max over t' in [t - w, t] of min(g(t'), min of f over [t' + 1, t]), final at t.

    A step s is the map x -> max(g(s), min(f(s), x)); the value at t is the G part of the
    composite of the window's maps, (F1, G1) then (F2, G2) = (min(F1, F2), max(G2, min(F2,
    G1))), which reads g over the whole window and f over all of it but its first step, as
    the definition does. Unbounded: one running composite. Bounded: a two-stack queue of
    composites (O(1) amortised a step, O(w) memory).

    Where the window is clipped at step 0 (t < w) the offline kernel also reads f(0): its
    `until`, in reversed time, pads the trace with identity steps and the composite then reads
    the last real f. The monitor does the same (`_clipped`), so NaN in f(0) gives the same NaNs;
    see docs/monitor.md for the one step where the two differ.
    """

    def __init__(self, batch: int, dtype: Any, f: int, g: int, w: float, delay: int) -> None:
        super().__init__(batch, dtype)
        self.args, self.delay = (f, g), delay
        self.queues = (_Fifo(), _Fifo())
        self.length = None if w == INF else int(w) + 1
        self.steps = 0
        self.running: tuple[Array, Array] | None = None
        # Two stacks: `front` holds (F, G) composites from each old step to the front's end,
        # `back` the steps after it, and `back_all` their composite.
        self.front: list[tuple[Array, Array]] = []
        self.back: list[tuple[Array, Array]] = []
        self.back_all: tuple[Array, Array] | None = None

    @staticmethod
    def _clipped(composite: tuple[Array, Array]) -> Array:
        """A window clipped at step 0: the composite applied to -inf, which also reads f(0)
        (NaN there if f(0) is), as the offline `until` reads the f it pads after the end."""
        out: Array = np.maximum(composite[1], np.minimum(composite[0], -INF))
        return out

    @staticmethod
    def _then(a: tuple[Array, Array], b: tuple[Array, Array]) -> tuple[Array, Array]:
        return np.minimum(a[0], b[0]), np.maximum(b[1], np.minimum(b[0], a[1]))

    def feed(self, inputs: list[Array], samples: int) -> Array:
        for queue, values in zip(self.queues, inputs, strict=True):
            queue.push(values)
        ready = min(q.size for q in self.queues)
        f, g = (q.pop(ready, self.empty) for q in self.queues)
        out: Array = np.empty((self.batch, ready), dtype=self.dtype)
        for j in range(ready):
            step = (f[:, j], g[:, j])
            self.steps += 1
            if self.length is None:
                self.running = step if self.running is None else self._then(self.running, step)
                out[:, j] = self._clipped(self.running)
                continue
            self.back.append(step)
            self.back_all = step if self.back_all is None else self._then(self.back_all, step)
            if self.steps < self.length:  # the window is clipped at step 0: all of it
                out[:, j] = self._clipped(self.back_all)
                continue
            if len(self.front) + len(self.back) > self.length:
                if not self.front:
                    composite = self.back.pop()
                    self.front.append(composite)
                    while self.back:
                        composite = self._then(self.back.pop(), composite)
                        self.front.append(composite)
                    self.back_all = None
                self.front.pop()
            if not self.front:
                assert self.back_all is not None
                out[:, j] = self.back_all[1]
            elif self.back_all is None:
                out[:, j] = self.front[-1][1]
            else:
                out[:, j] = self._then(self.front[-1], self.back_all)[1]
        return out

    def held(self) -> int:
        return sum(q.size for q in self.queues) + len(self.front) + len(self.back) + 2


class Monitor:
    """A streaming monitor of one spec's robustness signal (numpy). See the module docstring.

    >>> import numpy as np, stlc
    >>> program = stlc.check(stlc.parse("signal x: float\\nspec s = always[0, 2] (x < 1)"))
    >>> mon = Monitor(program.spec("s"))
    >>> mon.delay
    2
    >>> mon.push(np.array([[0.5], [0.25], [0.75]]))
    array([0.25])
    >>> mon.close()
    array([0.25, 0.25])
    """

    def __init__(self, spec: Spec, *, batch: int | None = None) -> None:
        self.spec = spec
        self.batch = batch
        self.ir = lower_spec(spec)
        self.names = spec.schema.names
        _check_supported(self.ir)
        self.emitted = 0
        self.samples = 0
        self.closed = False
        self._nodes: list[_Node] | None = None
        self.delay = _delay(self.ir)

    def __repr__(self) -> str:
        return f"Monitor({self.spec.name!r}, delay={self.delay})"

    @property
    def buffered(self) -> int:
        """How many step values the monitor holds per stream (bounded by its windows)."""
        return sum(node.held() for node in self._nodes or ())

    def push(self, samples: Any) -> Array:
        """The values of the steps that became final with these samples, `(m,)` or `(B, m)`."""
        columns = self._columns(samples)
        nodes = self._build(columns[0].dtype)
        n = columns[0].shape[-1]
        self.samples += n
        out = self._run(nodes, columns, n, None)
        return self._emit(out)

    def close(self) -> Array:
        """The end of the trace: the values of the remaining steps, windows clipped."""
        if self.closed:
            raise ValueError("the monitor is already closed")
        if self._nodes is None or not self.samples:
            raise ValueError("a trace needs at least one sample before `close`")
        self.closed = True
        empty = np.empty((self._batch_size(), 0), dtype=self._dtype)
        columns = [empty] * len(self.names)
        return self._emit(self._run(self._nodes, columns, 0, self.samples))

    # ----------------------------------------------------------------------------------------

    def _emit(self, out: Array) -> Array:
        self.emitted += out.shape[-1]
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
            self._nodes = _Builder(self._batch_size(), dtype).build(self.ir)
        return self._nodes

    def _run(self, nodes: list[_Node], columns: list[Array], n: int,
             steps: int | None) -> Array:
        values: list[Array] = []
        for node in nodes:
            inputs = columns if isinstance(node, _Column) else [values[a] for a in node.args]
            values.append(node.feed(inputs, n) if steps is None else node.finish(inputs, steps))
        return values[-1]


def monitor(spec: Spec, *, batch: int | None = None) -> Monitor:
    """A streaming monitor of `spec` (numpy); see `Monitor`."""
    return Monitor(spec, batch=batch)


def _check_supported(root: Op) -> None:
    """Refuse, naming the operator, what the monitor cannot (yet) compute exactly."""
    def walk(node: Op, reversed_: bool, seen: set[tuple[int, bool]]) -> None:
        if (id(node), reversed_) in seen:
            return
        seen.add((id(node), reversed_))
        if node.kind == "until" and not reversed_:
            raise NotImplementedError(
                "the streaming monitor does not support `until`/`release` yet")
        if node.kind in ("winmin", "winmax") and not reversed_ and node.arg[0] == INF:
            name = "always" if node.kind == "winmin" else "eventually"
            raise NotImplementedError(
                f"the streaming monitor does not support unbounded future `{name}` yet "
                "(its values are final only at the end of the trace)")
        if node.kind == "signal" and reversed_:
            raise NotImplementedError("the streaming monitor cannot reverse a whole signal")
        for a in node.args:
            walk(a, reversed_ != (node.kind == "rev"), seen)

    walk(root, False, set())


def _delay(root: Op) -> int:
    """Steps between a sample and the value of its step: the future horizon of `root`."""
    memo: dict[tuple[int, bool], int] = {}

    def delay(node: Op, reversed_: bool) -> int:
        key = (id(node), reversed_)
        if key not in memo:
            inner = reversed_ != (node.kind == "rev")
            d = max((delay(a, inner) for a in node.args), default=0)
            if not reversed_ and node.kind in ("winmin", "winmax", "shift"):
                d += int(node.arg[0])  # a window's width, or a shift's steps
            elif reversed_ and node.kind == "shift":
                d = max(0, d - int(node.arg[0]))  # see `_PastShift`
            memo[key] = d
        return memo[key]

    return delay(root, False)


class _Builder:
    """The IR as a list of stream nodes, arguments first; `rev` flips the direction of time."""

    def __init__(self, batch: int, dtype: Any) -> None:
        self.batch, self.dtype = batch, dtype
        self.ops = NumpyOps()
        self.nodes: list[_Node] = []
        self.index: dict[tuple[int, bool], int] = {}

    def build(self, root: Op) -> list[_Node]:
        self.stream(root, False)
        return self.nodes

    def operand(self, node: Op, reversed_: bool) -> int | float:
        # rev of a constant is the constant; lowering folds it, but a const stays a number.
        return node.value if node.kind == "const" else self.stream(node, reversed_)

    def stream(self, node: Op, reversed_: bool) -> int:
        key = (id(node), reversed_)
        if key in self.index:
            return self.index[key]
        made = self.make(node, reversed_)
        self.nodes.append(made)
        self.index[key] = len(self.nodes) - 1
        return self.index[key]

    def make(self, node: Op, reversed_: bool) -> _Node:
        b, dt = self.batch, self.dtype
        if node.kind == "rev":
            return _Alias(b, dt, self.stream(node.args[0], not reversed_), self)
        if node.kind == "const":
            return _Const(b, dt, node.value)
        if node.kind == "signal":
            return _Column(b, dt, int(node.arg[0]))
        args = [self.operand(a, reversed_) for a in node.args]
        delay = max((self.nodes[a].delay for a in args if isinstance(a, int)), default=0)
        if node.kind in ir.POINTWISE:
            return _Pointwise(b, dt, self.ops, node.kind, args, delay)
        # Temporal nodes read streams, a constant argument (`always[2, 3] true`) included.
        streams = [a if isinstance(a, int) else self.stream(op, reversed_)
                   for a, op in zip(args, node.args, strict=True)]
        x = streams[0]
        if node.kind in ("winmin", "winmax"):
            w = float(node.arg[0])
            if reversed_:
                return _PastWindow(b, dt, x, node.kind[3:], w, delay)
            return _FutureWindow(b, dt, x, node.kind[3:], int(w), delay + int(w))
        if node.kind == "shift":
            k, fill = int(node.arg[0]), float(node.arg[1])
            if reversed_:
                return _PastShift(b, dt, x, k, fill, max(0, delay - k))
            return _FutureShift(b, dt, x, k, fill, delay + k)
        if node.kind == "until" and reversed_:
            return _Since(b, dt, streams[0], streams[1], float(node.arg[0]), delay)
        raise NotImplementedError(f"the streaming monitor does not support `{node.kind}`")


class _Alias(_Node):
    """`rev`: the argument, evaluated in the other direction of time, is this node's value."""

    def __init__(self, batch: int, dtype: Any, arg: int, builder: _Builder) -> None:
        super().__init__(batch, dtype)
        self.args = (arg,)
        self.delay = builder.nodes[arg].delay

    def feed(self, inputs: list[Array], samples: int) -> Array:
        return inputs[0]

    def finish(self, inputs: list[Array], steps: int) -> Array:
        return inputs[0]
