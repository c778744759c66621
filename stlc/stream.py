"""The stream node graph of a streaming monitor: a spec's IR as nodes that turn their
arguments' new final values into their own (numpy), built once per monitor.

What goes in: a lowered spec (`stlc.lower.lower_spec`), a batch size and a dtype (`_Builder`).
What comes out: the nodes, arguments first (`list[_Node]`), each with its `delay`, `need`,
`feed`/`finish` and `direction`; the spec's future horizon (`_delay`). `stlc.monitor.Monitor`
runs them (the numpy engine) and `stlc.monitor_scalar` compiles them to per-sample Python (the
per-sample engine); docs/monitor.md says how each node streams.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

from stlc import ir
from stlc.backends.numpy_backend import NumpyOps
from stlc.ir import Op

Array: TypeAlias = npt.NDArray[Any]
INF = math.inf
# How a provisional value (the trace ending now) relates to the final one: equal, an upper
# bound (the final can only fall: a clipped `always`), a lower bound (a clipped `eventually`
# or `until`), or neither (None).
EXACT, UPPER, LOWER = 0, 1, -1
Direction: TypeAlias = int | None


def _join(directions: list[Direction]) -> Direction:
    """The direction of a value increasing in every argument: a bound only when all agree."""
    if None in directions:
        return None
    sides = {d for d in directions if d != EXACT}
    return EXACT if not sides else sides.pop() if len(sides) == 1 else None


def _flip(direction: Direction) -> Direction:
    return None if direction is None else -direction


class _Fifo:
    """A queue of steps, `(..., k)` chunks; pushing and popping cost O(the steps moved)."""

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
                pieces.append(head[..., :n])
                self.chunks[0] = head[..., n:]
            n -= pieces[-1].shape[-1]
            self.size -= pieces[-1].shape[-1]
        if not pieces:
            return empty
        return pieces[0] if len(pieces) == 1 else np.concatenate(pieces, axis=-1)


class _Align:
    """Operands that become final at different steps, aligned: `take` returns as many steps
    of each as all of them have."""

    def __init__(self, count: int, empty: Array) -> None:
        self.queues = [_Fifo() for _ in range(count)]
        self.empty = empty

    def take(self, inputs: list[Array]) -> list[Array]:
        if len(inputs) == 1:
            return inputs
        for queue, values in zip(self.queues, inputs, strict=True):
            queue.push(values)
        ready = min(q.size for q in self.queues)
        return [q.pop(ready, self.empty) for q in self.queues]

    def held(self) -> int:
        return sum(q.size for q in self.queues)


# ---------------------------------------------------------------------------------------------
# What a window combines: extremes, or the maps of an until.


class _Extremes:
    """min or max; values `(B, n)`. The identity (+inf for min) is exact on either side."""

    def __init__(self, kind: str) -> None:
        self.ufunc: Any = np.minimum if kind == "min" else np.maximum
        identity = ir.ROWS[kind].identity
        assert identity is not None
        self.fill = identity
        self.direction = UPPER if kind == "min" else LOWER  # of a window clipped at the end

    def identity(self, batch: int, n: int, dtype: Any) -> Array:
        return np.full((batch, n), self.fill, dtype=dtype)

    def combine(self, older: Array, newer: Array) -> Array:
        out: Array = self.ufunc(older, newer)
        return out

    def prefix(self, seg: Array) -> Array:
        out: Array = self.ufunc.accumulate(seg, axis=-1)
        return out

    def suffix(self, seg: Array) -> Array:
        out: Array = self.ufunc.accumulate(seg[..., ::-1], axis=-1)[..., ::-1]
        return out

    def total(self, seg: Array) -> Array:
        out: Array = self.ufunc.reduce(seg, axis=-1, keepdims=True)
        return out

    def steps(self, inputs: list[Array]) -> Array:
        return inputs[0]

    def value(self, composite: Array) -> Array:
        return composite

    clipped = value


class _Maps:
    """The maps x -> max(G, min(F, x)) of an until, as `(2, B, n)` arrays `[F, G]`.

    A step s is (f(s), g(s)); a window's value is the G of its maps composed, the oldest step
    outermost for `until` (`oldest_outer`: max over t' of min(g(t'), f before t')) and the
    newest for `since`. Composing reads g over the whole window and f over all of it but the
    innermost step, as the definition does; a window clipped at the trace's edge is composed
    with the identity (+inf, -inf) there too, which reads that last f as the offline
    `window.until` does (`clipped`). Min and max are exact, so any grouping of the composition
    gives the same value, and a scan is doubling (Hillis-Steele, log2(n) vector ops).
    """

    direction = LOWER  # an until clipped at the end: fewer witnesses

    def __init__(self, *, oldest_outer: bool) -> None:
        self.oldest_outer = oldest_outer

    def identity(self, batch: int, n: int, dtype: Any) -> Array:
        out = np.empty((2, batch, n), dtype=dtype)
        out[0], out[1] = INF, -INF
        return out

    def combine(self, older: Array, newer: Array) -> Array:
        outer, inner = (older, newer) if self.oldest_outer else (newer, older)
        # Written in place: `np.stack` of the two halves was a third of a since's push.
        out = np.empty(np.broadcast_shapes(outer.shape, inner.shape),
                       dtype=np.result_type(outer, inner))
        np.minimum(outer[0], inner[0], out=out[0])
        np.minimum(outer[0], inner[1], out=out[1])
        np.maximum(outer[1], out[1], out=out[1])
        return out

    def prefix(self, seg: Array) -> Array:
        span, n = 1, seg.shape[-1]
        while span < n:
            seg = np.concatenate(
                [seg[..., :span], self.combine(seg[..., :-span], seg[..., span:])], axis=-1)
            span *= 2
        return seg

    def suffix(self, seg: Array) -> Array:
        span, n = 1, seg.shape[-1]
        while span < n:
            seg = np.concatenate(
                [self.combine(seg[..., :-span], seg[..., span:]), seg[..., n - span:]], axis=-1)
            span *= 2
        return seg

    def total(self, seg: Array) -> Array:
        return self.prefix(seg)[..., -1:]

    def steps(self, inputs: list[Array]) -> Array:
        return np.stack(inputs)

    def value(self, composite: Array) -> Array:
        out: Array = composite[1]
        return out

    def clipped(self, composite: Array) -> Array:
        out: Array = np.maximum(composite[1], np.minimum(composite[0], -INF))
        return out


Monoid: TypeAlias = _Extremes | _Maps


class _Sliding:
    """The composite of the last `length` values pushed (clipped at the first one), for every
    value pushed: van Herk/Gil-Werman over blocks of `length` steps, so each value costs O(1)
    amortised for min and max, and the state is two blocks. The window ending at step j, in
    block k + 1, is the suffix of block k from j - length + 1 combined with the prefix of block
    k + 1 up to j: exactly the window's values (so NaN propagates as in `np.minimum`); the
    window ending a block is that block's prefix alone. Before the first whole block the
    suffixes are the identity, which clips the windows at step 0."""

    def __init__(self, monoid: Monoid, batch: int, dtype: Any, length: int) -> None:
        self.monoid, self.length = monoid, length
        self.suffix: Array = monoid.identity(batch, length, dtype)  # of the previous block
        self.block: Array = np.empty_like(self.suffix)  # the current block
        self.pos = 0  # how many of its values have arrived
        self.prefix: Array = self.suffix[..., :1].copy()  # of the current block, so far
        self.whole_blocks = 0

    def push(self, x: Array) -> Array:
        n, length = x.shape[-1], self.length
        if not n:
            return x
        pieces: list[Array] = []
        i = 0
        if self.pos:
            i = min(n, length - self.pos)
            pieces.append(self._partial(x[..., :i]))
        whole = (n - i) // length
        if whole:
            pieces.append(self._whole(x[..., i: i + whole * length]))
            i += whole * length
        if i < n:
            pieces.append(self._partial(x[..., i:]))
        return pieces[0] if len(pieces) == 1 else np.concatenate(pieces, axis=-1)

    def _windows(self, previous: Array, run: Array) -> Array:
        """Combine each prefix in `run` with the previous block's suffix in `previous`; the
        positions past the end of `previous` (a block's last step) are the prefix alone."""
        k = previous.shape[-1]
        out = self.monoid.combine(previous, run[..., :k])
        return out if k == run.shape[-1] else np.concatenate([out, run[..., k:]], axis=-1)

    def _partial(self, seg: Array) -> Array:
        p, h = self.pos, seg.shape[-1]
        self.block[..., p: p + h] = seg
        run = self.monoid.prefix(seg)
        if p:
            run = self.monoid.combine(self.prefix, run)
        out = self._windows(self.suffix[..., p + 1: p + h + 1], run)
        self.prefix = run[..., -1:].copy()
        self.pos = p + h
        if self.pos == self.length:
            self.suffix = self.monoid.suffix(self.block).copy()
            self.pos = 0
            self.whole_blocks += 1
        return out

    def _whole(self, seg: Array) -> Array:
        length = self.length
        blocks = seg.reshape(*seg.shape[:-1], -1, length)
        run = self.monoid.prefix(blocks)
        suffix = self.monoid.suffix(blocks)
        previous = np.concatenate([self.suffix[..., None, 1:], suffix[..., :-1, 1:]], axis=-2)
        out = self._windows(previous, run)
        self.suffix = suffix[..., -1, :].copy()
        self.whole_blocks += blocks.shape[-2]
        return out.reshape(*seg.shape)

    def tail(self, count: int) -> Array:
        """The composites over [t, last] for the last `count` (< length) steps pushed."""
        current = self.monoid.suffix(self.block[..., : self.pos])
        if self.whole_blocks:
            previous = self.suffix
            if self.pos:
                previous = self.monoid.combine(previous, self.prefix)
            current = np.concatenate([previous, current], axis=-1)
        return current[..., max(0, current.shape[-1] - count):]

    def held(self) -> int:
        return 2 * self.length + 1


# ---------------------------------------------------------------------------------------------
# The nodes.


class _Node:
    """One IR node as a stream: `feed` takes its arguments' new final values `(B, n_i)` and
    returns its own; `finish` does the same at the end of the trace (`steps` long in all).

    `need` is the last step whose value some consumer wants (inf: every step); the monitor
    passes on only those (`produced` counts what the node returned, before that cut), and
    `arg_needs` says what the node wants of its arguments for it."""

    args: tuple[int, ...] = ()
    delay: float = 0

    def __init__(self, batch: int, dtype: Any) -> None:
        self.batch, self.dtype = batch, dtype
        self.empty: Array = np.empty((batch, 0), dtype=dtype)
        self.need: float = -1
        self.produced = 0

    def feed(self, inputs: list[Array], samples: int) -> Array:
        raise NotImplementedError

    def finish(self, inputs: list[Array], steps: int) -> Array:
        return self.feed(inputs, 0)

    def held(self) -> int:
        """How many steps' values this node holds (per stream)."""
        return 0

    def arg_needs(self) -> list[float]:
        return [self.need] * len(self.args)

    def direction(self, args: list[Direction]) -> Direction:
        """How this node's provisional values bound its final ones, given its arguments'."""
        return _join(args)


class _Column(_Node):
    def __init__(self, batch: int, dtype: Any, index: int) -> None:
        super().__init__(batch, dtype)
        self.index = index

    def feed(self, inputs: list[Array], samples: int) -> Array:
        return inputs[self.index]

    def direction(self, args: list[Direction]) -> Direction:
        return EXACT


class _Const(_Node):
    def __init__(self, batch: int, dtype: Any, value: float) -> None:
        super().__init__(batch, dtype)
        self.value = value

    def feed(self, inputs: list[Array], samples: int) -> Array:
        return np.full((self.batch, samples), self.value, dtype=self.dtype)

    def direction(self, args: list[Direction]) -> Direction:
        return EXACT


class _Pointwise(_Node):
    """A pointwise op of the numpy op table; constant operands stay Python floats, as in the
    offline kernels (`stlc.codegen`), and the others are aligned step by step."""

    def __init__(self, batch: int, dtype: Any, ops: NumpyOps, kind: str,
                 operands: list[int | float], delay: float) -> None:
        super().__init__(batch, dtype)
        self.kind = kind
        self.function = getattr(ops, kind)
        self.operands = operands
        self.args = tuple(a for a in operands if isinstance(a, int))
        self.align = _Align(len(self.args), self.empty)
        self.delay = delay

    def feed(self, inputs: list[Array], samples: int) -> Array:
        aligned = self.align.take(inputs)
        if not aligned[0].shape[-1]:
            return self.empty
        popped = iter(aligned)
        operands = [next(popped) if isinstance(a, int) else a for a in self.operands]
        out: Array = np.asarray(self.function(*operands))
        return out

    def held(self) -> int:
        return self.align.held()

    def direction(self, args: list[Direction]) -> Direction:
        if all(d == EXACT for d in args):
            return EXACT
        # the sign of each operand's effect on a monotone op (`ir.ROWS`); other ops bound
        # nothing unless exact
        signs: tuple[int, ...] | None = ir.ROWS[self.kind].monotone
        if signs is None and self.kind in ("mul", "div") and len(self.args) == 1:
            constant = next(a for a in self.operands if not isinstance(a, int))
            by_constant = self.kind == "mul" or isinstance(self.operands[0], int)
            if by_constant and constant != 0 and not math.isnan(constant):
                signs = (1 if constant > 0 else -1,) * 2
        if signs is None:
            return None
        streams = [s for s, a in zip(signs, self.operands, strict=False) if isinstance(a, int)]
        return _join([d if s > 0 else _flip(d) for d, s in zip(args, streams, strict=True)])


class _FutureWindow(_Node):
    """A window over [t, min(t + w, T - 1)], w finite (extremes, or the maps of an until):
    final w steps after t."""

    def __init__(self, batch: int, dtype: Any, args: tuple[int, ...], monoid: Monoid,
                 w: int, delay: float) -> None:
        super().__init__(batch, dtype)
        self.args, self.delay = args, delay
        self.monoid, self.width = monoid, w
        self.align = _Align(len(args), self.empty)
        self.window = _Sliding(monoid, batch, dtype, w + 1)
        self.seen = 0

    def feed(self, inputs: list[Array], samples: int) -> Array:
        steps = self.monoid.steps(self.align.take(inputs))
        out = self.window.push(steps)
        skip = max(0, self.width - self.seen)  # steps j < w end no whole window
        self.seen += steps.shape[-1]
        return self.monoid.value(out[..., skip:])

    def finish(self, inputs: list[Array], steps: int) -> Array:
        done = self.feed(inputs, 0)
        tail = self.monoid.clipped(self.window.tail(min(self.width, steps)))
        return np.concatenate([done, tail], axis=-1)

    def held(self) -> int:
        return self.window.held() + self.align.held()

    def arg_needs(self) -> list[float]:
        return [self.need + self.width] * len(self.args)

    def direction(self, args: list[Direction]) -> Direction:
        return _join([*args, self.monoid.direction])  # a side: never EXACT


class _Unbounded(_Node):
    """A window over [t, T - 1] (extremes, or the maps of an until): final only at the end.
    It keeps the inputs of the steps up to `need` and folds the later ones into one running
    composite, so with `need` finite its state is bounded; at the end each wanted step's
    value is its suffix composed with that running one, clipped."""

    delay = INF

    def __init__(self, batch: int, dtype: Any, args: tuple[int, ...], monoid: Monoid) -> None:
        super().__init__(batch, dtype)
        self.args, self.monoid = args, monoid
        self.align = _Align(len(args), self.empty)
        self.kept = _Fifo()
        self.running: Array | None = None
        self.seen = 0

    def feed(self, inputs: list[Array], samples: int) -> Array:
        values = self.monoid.steps(self.align.take(inputs))
        n = values.shape[-1]
        room = int(min(n, max(0, self.need + 1 - self.seen)))
        self.kept.push(values[..., :room])
        if room < n:
            total = self.monoid.total(values[..., room:])
            self.running = total if self.running is None \
                else self.monoid.combine(self.running, total)
        self.seen += n
        return self.empty

    def finish(self, inputs: list[Array], steps: int) -> Array:
        self.feed(inputs, 0)
        if not self.kept.size:
            return self.empty
        suffix = self.monoid.suffix(self.kept.pop(self.kept.size, self.empty))
        if self.running is not None:
            suffix = self.monoid.combine(suffix, self.running)
        return self.monoid.clipped(suffix)

    def held(self) -> int:
        return self.kept.size + self.align.held() + (self.running is not None)

    def arg_needs(self) -> list[float]:
        return [INF] * len(self.args)

    def direction(self, args: list[Direction]) -> Direction:
        return _join([*args, self.monoid.direction])  # a side: never EXACT


class _PastWindow(_Node):
    """A window under a time reversal: over [max(t - w, 0), t], final at t (extremes, or the
    maps of a `since`); w = inf is one running composite."""

    def __init__(self, batch: int, dtype: Any, args: tuple[int, ...], monoid: Monoid,
                 w: float, delay: float) -> None:
        super().__init__(batch, dtype)
        self.args, self.delay, self.monoid = args, delay, monoid
        self.align = _Align(len(args), self.empty)
        self.window = None if w == INF else _Sliding(monoid, batch, dtype, int(w) + 1)
        self.running: Array | None = None

    def feed(self, inputs: list[Array], samples: int) -> Array:
        steps = self.monoid.steps(self.align.take(inputs))
        if not steps.shape[-1]:
            return self.empty
        if self.window is not None:
            return self.monoid.value(self.window.push(steps))
        run = self.monoid.prefix(steps)
        if self.running is not None:
            run = self.monoid.combine(self.running, run)
        self.running = run[..., -1:].copy()
        return self.monoid.clipped(run)

    def held(self) -> int:
        return self.align.held() + (1 if self.window is None else self.window.held())


class _FutureShift(_Node):
    """x(t + k), and `fill` for the last k steps: final k steps after t."""

    def __init__(self, batch: int, dtype: Any, arg: int, k: int, fill: float,
                 delay: float) -> None:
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
        rest = np.full((self.batch, max(0, steps - self.emitted)), self.fill, dtype=self.dtype)
        return np.concatenate([done, rest], axis=-1)

    def arg_needs(self) -> list[float]:
        return [self.need + self.k]

    def direction(self, args: list[Direction]) -> Direction:
        side = UPPER if self.fill == INF else LOWER if self.fill == -INF else None
        return _join([args[0], side])


class _PastShift(_Node):
    """A shift under a time reversal: `fill` for t < k, then x(t - k): a delay line.

    x(t - k) is final d steps after t - k (d: x's delay), so the value at t is final
    max(0, d - k) steps after t: a past shift absorbs the delay of what it shifts (this is
    what gives `since[a, b]`, whose lowering looks a steps ahead of t' = t - a, delay 0).
    """

    def __init__(self, batch: int, dtype: Any, arg: int, k: int, fill: float,
                 delay: float) -> None:
        super().__init__(batch, dtype)
        self.args, self.delay = (arg,), delay
        self.k, self.fill = k, fill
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

    def _emit(self, x: Array, upto: float) -> Array:
        self.line.push(x)
        # x(t - k) has arrived for every t < upto (fewer only where x was cut at its `need`)
        ready = int(min(upto - self.emitted, self.line.size))
        self.emitted += ready
        return self.line.pop(ready, self.empty)

    def held(self) -> int:
        return self.line.size

    def arg_needs(self) -> list[float]:
        return [self.need - self.k]


class _Alias(_Node):
    """`rev`: the argument, evaluated in the other direction of time, is this node's value."""

    def __init__(self, batch: int, dtype: Any, arg: int, delay: float) -> None:
        super().__init__(batch, dtype)
        self.args, self.delay = (arg,), delay

    def feed(self, inputs: list[Array], samples: int) -> Array:
        return inputs[0]

    def finish(self, inputs: list[Array], steps: int) -> Array:
        return inputs[0]


def _postorder(root: Op) -> list[tuple[Op, bool]]:
    """Every (node, under a `rev`) pair reachable from `root` once, arguments before their
    users, walked without recursion (a deep spec must not overflow Python's stack here)."""
    order: list[tuple[Op, bool]] = []
    seen: set[tuple[int, bool]] = set()
    stack: list[tuple[Op, bool, bool]] = [(root, False, False)]
    while stack:
        node, reversed_, expanded = stack.pop()
        key = (id(node), reversed_)
        if expanded:
            order.append((node, reversed_))
            continue
        if key in seen:
            continue
        seen.add(key)
        stack.append((node, reversed_, True))
        inner = reversed_ != ir.ROWS[node.kind].reverses_time
        stack.extend((a, inner, False) for a in reversed(node.args))
    return order


def _check_supported(root: Op) -> None:
    """Refuse, naming the problem, what the monitor cannot compute exactly."""
    for node, reversed_ in _postorder(root):
        if node.kind == "signal" and reversed_:
            raise NotImplementedError("the streaming monitor cannot reverse a whole signal")


def _delay(root: Op) -> float:
    """Steps between a sample and the value of its step: the future horizon of `root` (inf
    with an unbounded future window or until)."""
    memo: dict[tuple[int, bool], float] = {}
    for node, reversed_ in _postorder(root):
        row = ir.ROWS[node.kind]
        inner = reversed_ != row.reverses_time
        d = max((memo[(id(a), inner)] for a in node.args), default=0)
        if not reversed_ and row.horizon:
            d += float(node.arg[0])  # a window's width, or a shift's steps
        elif reversed_ and node.kind == "shift":
            d = max(0, d - int(node.arg[0]))  # see `_PastShift`
        memo[(id(node), reversed_)] = d if d == INF else int(d)
    return memo[(id(root), False)]


class _Builder:
    """The IR as a list of stream nodes, arguments first; `rev` flips the direction of time."""

    def __init__(self, batch: int, dtype: Any) -> None:
        self.batch, self.dtype = batch, dtype
        self.ops = NumpyOps()
        self.nodes: list[_Node] = []
        self.index: dict[tuple[int, bool], int] = {}

    def build(self, root: Op) -> list[_Node]:
        for node, reversed_ in _postorder(root):  # arguments first: `stream` never recurses
            if node.kind != "const" or node is root:
                self.stream(node, reversed_)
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
        build = STREAM.get(node.kind)
        if build is None:
            raise NotImplementedError(f"the streaming monitor does not support `{node.kind}`")
        return build(self, node, reversed_)

    def _alias(self, node: Op, reversed_: bool) -> _Node:
        arg = self.stream(node.args[0], not reversed_)
        return _Alias(self.batch, self.dtype, arg, self.nodes[arg].delay)

    def _const(self, node: Op, reversed_: bool) -> _Node:
        return _Const(self.batch, self.dtype, node.value)

    def _column(self, node: Op, reversed_: bool) -> _Node:
        return _Column(self.batch, self.dtype, int(node.arg[0]))

    def _operands(self, node: Op, reversed_: bool) -> tuple[list[int | float], float]:
        args = [self.operand(a, reversed_) for a in node.args]
        delay = max((self.nodes[a].delay for a in args if isinstance(a, int)), default=0)
        return args, delay

    def _pointwise(self, node: Op, reversed_: bool) -> _Node:
        args, delay = self._operands(node, reversed_)
        return _Pointwise(self.batch, self.dtype, self.ops, node.kind, args, delay)

    def _streams(self, node: Op, reversed_: bool) -> tuple[tuple[int, ...], float]:
        """Temporal nodes read streams, a constant argument (`always[2, 3] true`) included."""
        args, delay = self._operands(node, reversed_)
        return tuple(a if isinstance(a, int) else self.stream(op, reversed_)
                     for a, op in zip(args, node.args, strict=True)), delay

    def _window(self, node: Op, reversed_: bool) -> _Node:
        b, dt = self.batch, self.dtype
        streams, delay = self._streams(node, reversed_)
        w = float(node.arg[0])
        lattice = ir.ROWS[node.kind].lattice
        monoid: Monoid = _Maps(oldest_outer=not reversed_) if lattice is None \
            else _Extremes(lattice)
        if reversed_:
            return _PastWindow(b, dt, streams, monoid, w, delay)
        if w == INF:
            return _Unbounded(b, dt, streams, monoid)
        return _FutureWindow(b, dt, streams, monoid, int(w), delay + int(w))

    def _shift(self, node: Op, reversed_: bool) -> _Node:
        b, dt = self.batch, self.dtype
        streams, delay = self._streams(node, reversed_)
        k, fill = int(node.arg[0]), float(node.arg[1])
        if reversed_:
            return _PastShift(b, dt, streams[0], k, fill, max(0, delay - k))
        return _FutureShift(b, dt, streams[0], k, fill, delay + k)


STREAM: dict[str, Callable[[_Builder, Op, bool], _Node]] = {
    "signal": _Builder._column,
    "const": _Builder._const,
    **dict.fromkeys(sorted(ir.POINTWISE), _Builder._pointwise),
    "winmin": _Builder._window,  # van Herk blocks of extremes, clipped at the end
    "winmax": _Builder._window,
    "until": _Builder._window,  # the same blocks over until's maps
    "shift": _Builder._shift,  # a delay line
    "rev": _Builder._alias,  # time reversed: the past operators' nodes below it
}
"""The streaming column of the op table (`stlc.ir.ROWS`): the node the monitor builds for a
kind (`_Pointwise` runs the numpy op table's method of the same name)."""
