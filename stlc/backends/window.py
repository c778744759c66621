"""Window primitives and the IR interpreter, written once for every backend.

What goes in: an op table `ops` (`stlc.backends.numpy_backend.NumpyOps` or
`stlc.backends.torch_backend.TorchOps`), IR nodes, and signals of shape `(..., T)`.
What comes out: signals of shape `(..., T)`, computed in O(T) work per signal, independent of
the window width, with O(B*T) memory.

The algorithms (docs/semantics.md states what they compute):

* `winmin`/`winmax` over `[t, t + w]`, clipped at the end of the trace: van Herk / Gil-Werman.
  Pad the signal to whole blocks of L = w + 1 steps; then the window of a step at offset i of
  block k is the suffix of block k from i (a cumulative min over the reversed block) joined
  with the prefix of block k + 1 up to offset i - 1 (a cumulative min). The two parts are
  disjoint, which keeps the soft (log-sum-exp) variant exact to its definition too.
* `until` over `[t, t + w]` (strict, as in the paper): one step s is the map
  x -> max(g(s), min(f(s), x)); the until at t is the composition of the maps of the window
  applied to -inf. These maps compose associatively into maps of the same form,
  (F1, G1) . (F2, G2) = (min(F1, F2), max(G1, min(F1, G2))), so the van Herk split applies
  unchanged: the suffix composite of block k (a backward scan, `until_scan`) joined with the
  prefix composite of block k + 1 (a cumulative max of min(g, exclusive cumulative min of f)).
* `until_scan`, the composite from t to the end of the axis, is a sequential recurrence; it is
  run in chunks of `CHUNK` steps, a Python loop over the offset in the chunk vectorised over
  all chunks, and the chunks' own composites are joined by the same function, recursively.
  That is O(T) work in O(CHUNK * log_CHUNK(T)) vectorised steps.

This file is also copied verbatim into the modules `stlc compile` writes (between the
`codegen:` markers), so it imports nothing and names only what an op table provides.
"""

# codegen: begin window

import math
from typing import Any

CHUNK = 32
INF = math.inf


def pad_blocks(ops: Any, x: Any, length: int, n_blocks: int, fill: float) -> Any:
    """`x (..., T)` padded with `fill` to `(..., n_blocks, length)`."""
    steps = x.shape[-1]
    extra = n_blocks * length - steps
    if extra > 0:
        x = ops.cat([x, ops.full(x, fill, extra)])
    return x.reshape((*x.shape[:-1], n_blocks, length))


def suffix_scan(ops: Any, x: Any, cumulate: Any) -> Any:
    """Cumulative op from each step to the end of the last axis."""
    return ops.flip(cumulate(ops.flip(x)))


def join_blocks(ops: Any, suffix: Any, prefix_next: Any, combine: Any, steps: int) -> Any:
    """Window values from block suffixes and the next blocks' prefixes (see module doc).

    `suffix[..., k, i]` covers offsets i..L-1 of block k; `prefix_next[..., k, j]` covers
    offsets 0..j of block k + 1. The window of offset i >= 1 is suffix[i] joined with
    prefix_next[i - 1]; offset 0 is a whole block, suffix[0] alone.
    """
    head = suffix[..., :-1, :1]
    tail = combine(suffix[..., :-1, 1:], prefix_next[..., 1:, :-1])
    joined = ops.cat([head, tail])
    return joined.reshape((*joined.shape[:-2], -1))[..., :steps]


def sliding(ops: Any, x: Any, w: float, kind: str) -> Any:
    """min (`kind="min"`) or max of `x` over `[t, min(t + w, T - 1)]`; `w` may be inf."""
    steps = x.shape[-1]
    combine = ops.min if kind == "min" else ops.max
    cumulate = ops.cummin if kind == "min" else ops.cummax
    if w == 0:
        return x
    if w >= steps - 1:
        return suffix_scan(ops, x, cumulate)
    length = int(w) + 1
    n_blocks = -(-steps // length) + 1
    blocks = pad_blocks(ops, x, length, n_blocks, INF if kind == "min" else -INF)
    return join_blocks(ops, suffix_scan(ops, blocks, cumulate), cumulate(blocks), combine,
                       steps)


def winmin(ops: Any, x: Any, w: float) -> Any:
    return sliding(ops, x, w, "min")


def winmax(ops: Any, x: Any, w: float) -> Any:
    return sliding(ops, x, w, "max")


def exclusive_cummin(ops: Any, f: Any) -> Any:
    """min of f over [0, j - 1] along the last axis (+inf at j = 0)."""
    head = ops.full(f, INF, 1)
    return ops.cat([head, ops.cummin(f)[..., :-1]])


def until_scan(ops: Any, f: Any, g: Any) -> Any:
    """Strict until from every step to the end of the last axis (`until` with w = inf)."""
    steps = f.shape[-1]
    if steps <= CHUNK:
        x = g[..., steps - 1]
        out = [x]
        for j in range(steps - 2, -1, -1):
            x = ops.max(g[..., j], ops.min(f[..., j], x))
            out.append(x)
        return ops.stack(out[::-1])
    n_blocks = -(-steps // CHUNK)
    fb = pad_blocks(ops, f, CHUNK, n_blocks, INF)
    gb = pad_blocks(ops, g, CHUNK, n_blocks, -INF)
    inner = until_scan(ops, fb, gb)
    f_suffix = suffix_scan(ops, fb, ops.cummin)
    # What enters block k from the right: the composite of blocks k+1.. applied to -inf.
    across = until_scan(ops, f_suffix[..., 0], inner[..., 0])
    carry = ops.cat([across[..., 1:], ops.full(across, -INF, 1)])
    out = ops.max(inner, ops.min(f_suffix, carry[..., None]))
    return out.reshape((*out.shape[:-2], -1))[..., :steps]


def until(ops: Any, f: Any, g: Any, w: float) -> Any:
    """max over t' in [t, min(t + w, T - 1)] of min(g(t'), min of f over [t, t' - 1])."""
    steps = g.shape[-1]
    if w == 0:
        return g
    if w >= steps - 1:
        return until_scan(ops, f, g)
    length = int(w) + 1
    n_blocks = -(-steps // length) + 1
    fb = pad_blocks(ops, f, length, n_blocks, INF)
    gb = pad_blocks(ops, g, length, n_blocks, -INF)
    suffix_f = suffix_scan(ops, fb, ops.cummin)
    suffix_g = until_scan(ops, fb, gb)
    prefix_g = ops.cummax(ops.min(gb, exclusive_cummin(ops, fb)))
    # The suffix composite (F, G) of block k applied to the prefix value of block k + 1.
    head = suffix_g[..., :-1, :1]
    tail = ops.max(suffix_g[..., :-1, 1:],
                   ops.min(suffix_f[..., :-1, 1:], prefix_g[..., 1:, :-1]))
    joined = ops.cat([head, tail])
    return joined.reshape((*joined.shape[:-2], -1))[..., :steps]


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


TEMPORAL = {"winmin": winmin, "winmax": winmax, "until": until, "shift": shift, "rev": rev}

# codegen: end window
