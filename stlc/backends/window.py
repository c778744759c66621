"""Window primitives, written once for every backend.

What goes in: an op table `ops` (`stlc.backends.numpy_backend.NumpyOps` or
`stlc.backends.torch_backend.TorchOps`) and signals of shape `(..., T)`.
What comes out: signals of shape `(..., T)`: sliding min/max over `[t, t + w]` and the strict
until over `[t, t + w]`, both clipped at the end of the trace; shift and reversal.

Both windows use doubling over the binary expansion of the window length L = w + 1: level k
holds the combination of the 2^k steps from each t (one elementwise op on the level below,
shifted by 2^(k-1)). For exact min/max two overlapping runs of the largest power of two
p <= L cover each window (min is idempotent): log2(L) + 1 elementwise passes. For the soft
versions, and for until, the pieces of L's binary expansion, laid end to end, tile each
window exactly once: log2(L) + popcount(L) passes. Memory is O(B*T), with no T x T or T x W
intermediate. Padding with the identity (+inf for min, -inf for max) clips
the windows at the end of the trace. Every value reads only its own window, and the
disjoint tiling keeps the soft (log-sum-exp) min/max exact to their definition.

For until, a step s is the map x -> max(g(s), min(f(s), x)), and the until at t is the
composite of its window's maps applied to -inf. Such maps compose into maps of the same form,
(F1, G1) then (F2, G2) = (min(F1, F2), max(G1, min(F1, G2))), so the same doubling applies
with three ops a level instead of one: bounded until costs no more than two sliding windows,
never the O(T * W^2) triple loop of the definition.

An op table may supply its own exact `sliding(x, length, kind)`: numpy's runs the same
doubling on shrinking, unpadded levels in two reused buffers (no padding copy, no array per
level), and so does torch's when autograd is off (it returns None under autograd, whose
graph cannot record `out=` writes, and the padded version below runs). Likewise for until:
an op table with `writable`, `empty`, `min_into` and `max_into` (numpy's; torch's when
autograd is off) runs the same doubling through `out=` into four reused level buffers, chunk
by chunk of about `CHUNK_ELEMENTS` elements, so the levels stay in cache whatever T is.

Why doubling and not van Herk/Gil-Werman's O(T) blocks: those need a cumulative min inside
each block, and numpy's `ufunc.accumulate` (and torch's CPU `cummin`) run a dependent scalar
loop, 40-50x slower per element than an elementwise op; van Herk built on them measured 1.5-3x
slower than this at w = 10..1000 on T = 1e6 (commit a27a90e has that version). Re-measured
on a block-transposed layout (n_blocks, L).T, as an `accumulate(axis=0)` over rows: still
3.5-5.5 ms a pass at T = 1e6 against ~0.5-1 ms for an elementwise pass; numpy runs it as
the same dependent loop. Unbounded
windows (w >= T - 1) are one cumulative op, `ops.cummin`/`ops.cummax` on the reversed axis.
Compiled, van Herk does win: the numba backend's whole-signal loop runs it
(`stlc/backends/numba_signal.py`, ~0.7 ms a window at T = 1e6 whatever w).

This file is also copied verbatim into the modules `stlc compile` writes (between the
`codegen:` markers), so it imports nothing but the standard library and names only what an
op table provides.
"""

# codegen: begin window

import math
from typing import Any

INF = math.inf


def suffix_scan(ops: Any, x: Any, cumulate: Any) -> Any:
    """Cumulative op from each step to the end of the last axis."""
    return ops.flip(cumulate(ops.flip(x)))


def sliding(ops: Any, x: Any, w: float, kind: str) -> Any:
    """min (`kind="min"`) or max of `x` over `[t, min(t + w, T - 1)]`; `w` may be inf."""
    steps = x.shape[-1]
    combine = ops.min if kind == "min" else ops.max
    if w == 0:
        return x
    if w >= steps - 1:
        return suffix_scan(ops, x, ops.cummin if kind == "min" else ops.cummax)
    length = int(w) + 1
    if ops.smooth is None and hasattr(ops, "sliding"):
        own = ops.sliding(x, length, kind)  # the op table's own pass-saving version
        if own is not None:
            return own
    # Padding with the identity makes every window [t, t + w] whole; it clips them.
    level = ops.cat([x, ops.full(x, INF if kind == "min" else -INF, length - 1)])
    if ops.smooth is None:
        # Exact min and max are idempotent, so two overlapping runs of the largest power of
        # two p <= L cover the window: log2(L) + 1 ops. (Soft min/max would count the
        # overlap twice; they take the disjoint tiling below.)
        span = 1
        while 2 * span <= length:
            level = combine(level[..., :-span], level[..., span:])
            span *= 2
        if span == length:
            return level[..., :steps]
        return combine(level[..., :steps], level[..., length - span: length - span + steps])
    out = None
    offset = 0
    span = 1
    while True:
        # `level[..., i]` combines the `span` steps from i. Pieces of the binary expansion
        # of `length`, laid end to end, tile each window exactly once.
        if length & span:
            piece = level[..., offset: offset + steps]
            out = piece if out is None else combine(out, piece)
            offset += span
        if 2 * span > length:
            return out
        level = combine(level[..., :-span], level[..., span:])
        span *= 2


def winmin(ops: Any, x: Any, w: float) -> Any:
    return sliding(ops, x, w, "min")


def winmax(ops: Any, x: Any, w: float) -> Any:
    return sliding(ops, x, w, "max")


def until(ops: Any, f: Any, g: Any, w: float) -> Any:
    """max over t' in [t, min(t + w, T - 1)] of min(g(t'), min of f over [t, t' - 1])."""
    steps = g.shape[-1]
    if w == 0:
        return g
    # A step s is the map x -> max(g(s), min(f(s), x)); a run of steps composes to a map of
    # the same form (F, G), and padding steps (f = +inf, g = -inf) are the identity. A
    # window clipped at the end of the trace is composed with at least one padding step, so
    # every clipped window reads its last f alike (the extra NaN docs/semantics.md allows),
    # the first step's too when w > T - 1, as the streaming monitor does (stlc/monitor.py).
    length = int(w) + 1 if w <= steps - 1 else steps + 1
    if ops.smooth is None and hasattr(ops, "writable") and ops.writable(f, g):
        return _until_in_place(ops, f, g, length)
    f_level = ops.cat([f, ops.full(f, INF, length - 1)])
    g_level = ops.cat([g, ops.full(g, -INF, length - 1)])
    out_f = out_g = None
    offset = 0
    span = 1
    while True:
        if length & span:
            piece_f = f_level[..., offset: offset + steps]
            piece_g = g_level[..., offset: offset + steps]
            if out_g is None:
                out_f, out_g = piece_f, piece_g
            else:  # (F1, G1) then (F2, G2) is (min(F1, F2), max(G1, min(F1, G2)))
                out_g = ops.max(out_g, ops.min(out_f, piece_g))
                out_f = ops.min(out_f, piece_f)
            offset += span
        if 2 * span > length:
            return out_g
        f_head, g_head = f_level[..., :-span], g_level[..., :-span]
        g_level = ops.max(g_head, ops.min(f_head, g_level[..., span:]))
        f_level = ops.min(f_head, f_level[..., span:])
        span *= 2


CHUNK_ELEMENTS = 1 << 16
"""`until`'s buffered doubling runs over chunks of about this many elements (rows x steps), so
that its levels stay in cache whatever T is."""


def _until_in_place(ops: Any, f: Any, g: Any, length: int) -> Any:
    """`until`'s doubling with the same ops in the same order (the same values, bit for bit),
    written through `out=` into level buffers reused from level to level, chunk by chunk.

    The output over steps [t0, t1) reads the operands over [t0, t1 + length - 1) only, padded
    past the trace's end as the array-a-level version pads them, so each chunk's doubling
    sees exactly the values the whole trace's would at those steps. Chunks keep the levels in
    cache: the array-a-level version, T long a level, spent most of its time at T = 1e7 on
    fresh pages and memory traffic (torch: 155 ns a step against 12 at T = 1e5)."""
    steps = g.shape[-1]
    rows = 1
    for d in g.shape[:-1]:
        rows *= d
    chunk = max(1, min(steps, max(CHUNK_ELEMENTS // max(rows, 1), 4 * length, 2048)))
    size = chunk + length - 1
    buffers = [ops.empty(g, size) for _ in range(4)]
    out = ops.empty(g, steps)
    out_f = ops.empty(g, chunk)
    for t0 in range(0, steps, chunk):
        t1 = min(t0 + chunk, steps)
        _until_chunk(ops, f, g, length, t0, t1, buffers, out_f, out[..., t0:t1])
    return out


def _until_chunk(ops: Any, f: Any, g: Any, length: int, t0: int, t1: int,
                 buffers: list[Any], out_f: Any, out_g: Any) -> None:
    """The until over steps [t0, t1) into `out_g`; `buffers` hold t1 - t0 + length - 1."""
    steps = g.shape[-1]
    width = t1 - t0
    n = width + length - 1  # the level's valid length
    real = min(t1 + length - 1, steps) - t0  # of which the trace's own steps
    f_level, g_level, f_next, g_next = buffers
    f_level[..., :real] = f[..., t0: t0 + real]
    f_level[..., real:n] = INF
    g_level[..., :real] = g[..., t0: t0 + real]
    g_level[..., real:n] = -INF
    out_f = out_f[..., :width]
    first = True
    offset = 0
    span = 1
    while True:
        if length & span:
            piece_f = f_level[..., offset: offset + width]
            piece_g = g_level[..., offset: offset + width]
            if first:
                out_f[...] = piece_f
                out_g[...] = piece_g
                first = False
            else:  # (F1, G1) then (F2, G2) is (min(F1, F2), max(G1, min(F1, G2)))
                scratch = ops.min_into(out_f, piece_g, f_next[..., :width])
                ops.max_into(out_g, scratch, out_g)
                ops.min_into(out_f, piece_f, out_f)
            offset += span
        if 2 * span > length:
            return
        m = n - span
        ops.min_into(f_level[..., :m], g_level[..., span:n], g_next[..., :m])
        ops.max_into(g_level[..., :m], g_next[..., :m], g_next[..., :m])
        ops.min_into(f_level[..., :m], f_level[..., span:n], f_next[..., :m])
        f_level, f_next, g_level, g_next = f_next, f_level, g_next, g_level
        n = m
        span *= 2


def shift(ops: Any, x: Any, k: int, fill: float) -> Any:
    """x(t + k) where t + k <= T - 1, else `fill`."""
    steps = x.shape[-1]
    k = int(k)
    if k >= steps:
        return ops.full(x, fill)
    return ops.cat([x[..., k:], ops.full(x, fill, k)])


def rev(ops: Any, x: Any) -> Any:
    return ops.flip(x)


def head(ops: Any, x: Any, w: float, kind: str) -> Any:
    """min or max of x over [0, min(w, T - 1)]: a window's value at t = 0 alone."""
    part = x if w >= x.shape[-1] - 1 else x[..., : int(w) + 1]
    return ops.amin(part) if kind == "min" else ops.amax(part)


def trace_columns(ops: Any, trace: Any, names: tuple[str, ...],
                  reads: tuple[tuple[int, str], ...]) -> tuple[Any, Any]:
    """(column getter, a reference signal `(..., T)`) for a trace, checking its shape.

    `trace` is an array `(..., T, len(names))` or a mapping with at least the `reads` names.
    """
    if hasattr(trace, "keys"):
        missing = [name for _, name in reads if name not in trace]
        if missing:
            raise ValueError("signals missing from the trace: "
                             + ", ".join(f"`{m}`" for m in missing))
        arrays = {name: ops.asarray(trace[name], f"signal `{name}`") for _, name in reads}
        if not arrays:
            if not len(trace):
                raise ValueError("the trace mapping is empty")
            arrays = {"": ops.asarray(next(iter(trace.values())), "a trace signal")}
        shapes = {tuple(a.shape) for a in arrays.values()}
        if len(shapes) != 1:
            raise ValueError("trace signals differ in shape: " + ", ".join(
                f"`{n}` {tuple(a.shape)}" for n, a in arrays.items()))
        shape = shapes.pop()
        if len(shape) < 1 or shape[-1] < 1:
            raise ValueError(f"a trace signal needs shape (..., T) with T >= 1, not {shape}")
        return (lambda index, name: arrays[name]), next(iter(arrays.values()))
    array = ops.asarray(trace)
    if array.ndim < 2 or array.shape[-1] != len(names) or array.shape[-2] < 1:
        raise ValueError(
            f"a trace array needs shape (..., T, {len(names)}) with T >= 1 (columns "
            + ", ".join(f"`{n}`" for n in names) + f"), not {tuple(array.shape)}")
    columns = ops.unbind(array)  # one autograd node for all columns, not one per column
    return (lambda index, name: columns[index]), columns[0]


PRIMITIVES = {"winmin": winmin, "winmax": winmax, "until": until, "shift": shift, "rev": rev,
              "head": head, "trace_columns": trace_columns}

# codegen: end window


# The array column of the op table (`stlc.ir.ROWS`; not copied into written modules): the code
# of each instruction over an op table `OPS` and the primitives above, which `stlc.codegen`
# renders one line an instruction, and which every array backend runs (numpy, torch and numba
# differ only in their op tables' methods). Holes: `{args}` the operands and `{params}` the
# numeric parameters, each joined by commas; `{a[i]}`, `{p[i]}` one of them.
CODE_FOR_OP: dict[str, str] = {
    "signal": "column({p[0]}, {p[1]})",
    "const": "{p[0]}",  # inlined where it is used (`OPS.full` where an array is needed)
    "truth": "OPS.truth({args})",
    "neg": "OPS.neg({args})",
    "abs": "OPS.abs({args})",
    "add": "OPS.add({args})",
    "sub": "OPS.sub({args})",
    "mul": "OPS.mul({args})",
    "div": "OPS.div({args})",
    "min": "OPS.min({args})",
    "max": "OPS.max({args})",
    "winmin": "winmin(OPS, {args}, {params})",
    "winmax": "winmax(OPS, {args}, {params})",
    "until": "until(OPS, {args}, {params})",
    "shift": "shift(OPS, {args}, {params})",
    "rev": "rev(OPS, {args})",
    # the plan's own instructions (`stlc.plan.Instr`): a window's value at t = 0
    "first": "{a[0]}[..., 0]",
    "last": "{a[0]}[..., -1]",
    "headmin": "head(OPS, {a[0]}, {p[0]}, 'min')",
    "headmax": "head(OPS, {a[0]}, {p[0]}, 'max')",
}
