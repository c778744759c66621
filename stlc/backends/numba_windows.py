"""The compiled kernels over one buffer that the numba signal loops call: van Herk/Gil-Werman
windows (min/max over a sliding window) and the until's van Herk over maps.

What goes in: buffers (numpy arrays, float32 or float64) holding an operand over the steps a
loop needs, their length and the window length. What comes out: the window's min/max, or the
until, at every step, in an output buffer. `stlc.backends.numba_signal` (the tiled loop) and
`stlc.backends.numba_staged` (the row-at-a-time loop) put these in their generated source's
namespace (`windows()`, `untils()`); why the values equal numpy's is in `numba_signal`.
"""

from __future__ import annotations

from typing import Any

from stlc.backends.scalar import JIT, helpers, require

# --------------------------------------------------------------------------------------------
# van Herk/Gil-Werman windows over one buffer
# --------------------------------------------------------------------------------------------

_WINDOWS: dict[str, Any] = {}


def _window_kernel(pick: Any) -> Any:
    """`window(x, n, L, out, g)`: out[t] = pick over x[t .. min(t + L - 1, n - 1)], t < n.

    `g` is scratch (the running pick from each block's start). Blocks of L steps from 0; the
    first 2 * Q whole blocks run as two lanes of Q blocks each, side by side (two dependency
    chains; four lanes measured the same at L >= 51 and 1.5x slower at L = 11).
    """
    nb = require()
    U = nb.uint64
    pick = nb.njit(inline="always", **JIT)(pick)

    def block_prefix(x: Any, g: Any, s: int, e: int) -> None:
        a = x[s]
        for i in range(s, e):
            a = pick(a, x[i])
            g[i] = a

    def block_suffix(x: Any, g: Any, out: Any, s: int, e: int, whole: int, L: int) -> None:
        a = x[e - 1]
        for k in range(e - s):
            t = e - 1 - k
            a = pick(a, x[t])
            if t < whole:
                out[t] = pick(a, g[t + L - 1])

    def window(x: Any, n: int, L: int, out: Any, g: Any) -> None:
        if n <= L:  # every window runs to the end: one running pick from the end
            a = x[n - 1]
            for k in range(n):
                t = n - 1 - k
                a = pick(a, x[t])
                out[t] = a
            return
        Q = (n // L) // 2
        M = Q * L
        o1 = U(M)
        one = U(1)
        for b in range(Q):  # forward runs: g = pick from the block's start
            i = U(b * L)
            a0 = x[i]
            a1 = x[o1 + i]
            for _ in range(L):
                a0 = pick(a0, x[i])
                a1 = pick(a1, x[o1 + i])
                g[i] = a0
                g[o1 + i] = a1
                i += one
        for s in range(2 * M, n, L):
            block_prefix(x, g, s, min(s + L, n))
        # backward runs, each step finished right away: pick(run to the block's end, g at the
        # window's last step, which lies in the next block). Steps t < whole have whole windows.
        whole = n - L + 1
        q = Q if (n - 2 * M >= L - 1 or Q == 0) else Q - 1
        d = U(L - 1)
        for bb in range(q):
            i = U((q - 1 - bb) * L + L - 1)
            a0 = x[i]
            a1 = x[o1 + i]
            for _ in range(L):
                a0 = pick(a0, x[i])
                a1 = pick(a1, x[o1 + i])
                out[i] = pick(a0, g[i + d])
                out[o1 + i] = pick(a1, g[o1 + i + d])
                i -= one
        if q < Q:  # each lane's last block reaches past the lanes: one at a time
            for lane in range(2):
                s = lane * M + q * L
                block_suffix(x, g, out, s, s + L, whole, L)
        for s in range(2 * M, whole, L):
            block_suffix(x, g, out, s, min(s + L, n), whole, L)
        a = x[n - 1]  # the last L - 1 steps: windows clipped at the end, one running pick
        for k in range(n - max(whole, 0)):
            t = n - 1 - k
            a = pick(a, x[t])
            out[t] = a

    jit = nb.njit(**JIT)
    block_prefix, block_suffix = jit(block_prefix), jit(block_suffix)  # what `window` calls
    return jit(window)


def windows() -> dict[str, Any]:
    if not _WINDOWS:
        nan_min, nan_max = helpers()["_mn"], helpers()["_mx"]
        _WINDOWS.update(
            VH_MIN=_window_kernel(lambda a, b: a if a < b else b),
            VH_MAX=_window_kernel(lambda a, b: a if a > b else b),
            VH_MIN_NAN=_window_kernel(nan_min.py_func),
            VH_MAX_NAN=_window_kernel(nan_max.py_func))
    return _WINDOWS


# --------------------------------------------------------------------------------------------
# The until over one pair of buffers: van Herk over the monoid of maps x -> max(g, min(f, x))
# --------------------------------------------------------------------------------------------

_UNTIL: dict[str, Any] = {}


def _until_kernel(pick_min: Any, pick_max: Any) -> Any:
    """`until(f, g, n, L, out, pg, pad)`: out[t] = the until over [t, t + L - 1], t < n.

    Windows running past n - 1 are clipped there and composed with a padding step, as
    `stlc.backends.window.until` pads them; `pad` is -inf in the buffers' dtype. `pg` is
    scratch: each block's running prefix composite's g (`_until_forward`), which the
    suffix composites meet (`_until_backward`).
    """
    nb = require()
    inline = nb.njit(inline="always", **JIT)
    mn, mx = inline(pick_min), inline(pick_max)
    forward, backward = _until_forward(nb, mn, mx), _until_backward(nb, mn, mx)

    def until(f: Any, g: Any, n: int, L: int, out: Any, pg: Any, pad: Any) -> None:
        whole = n - L + 1  # steps 0 .. whole - 1 have whole windows
        if whole > 0:
            forward(f, g, pg, n, L)
            backward(f, g, pg, out, L, whole)
        u = pad  # clipped windows: the recurrence from the padding step
        for k in range(n - max(whole, 0)):
            t = n - 1 - k
            u = mx(g[t], mn(f[t], u))
            out[t] = u

    return nb.njit(**JIT)(until)


def _until_forward(nb: Any, mn: Any, mx: Any) -> Any:
    """`forward(f, g, pg, n, L)`: pg = the g of each block's composite from its start
    (blocks of L from 0); whole blocks run as two lanes side by side (two dependency chains),
    as `_window_kernel` does."""
    U = nb.uint64

    def prefix(f: Any, g: Any, pg: Any, s: int, e: int) -> None:
        af = f[s]
        ag = g[s]
        pg[s] = ag
        for i in range(U(s + 1), U(e)):
            ag = mx(ag, mn(af, g[i]))
            af = mn(af, f[i])
            pg[i] = ag

    def forward(f: Any, g: Any, pg: Any, n: int, L: int) -> None:
        one = U(1)
        Q = (n // L) // 2
        o = U(Q * L)
        for b in range(Q):
            i = U(b * L)
            a0f, a0g, a1f, a1g = f[i], g[i], f[o + i], g[o + i]
            pg[i] = a0g
            pg[o + i] = a1g
            i += one
            for _ in range(L - 1):
                a0g = mx(a0g, mn(a0f, g[i]))
                a0f = mn(a0f, f[i])
                a1g = mx(a1g, mn(a1f, g[o + i]))
                a1f = mn(a1f, f[o + i])
                pg[i] = a0g
                pg[o + i] = a1g
                i += one
        for s in range(2 * Q * L, n, L):
            prefix(f, g, pg, s, min(s + L, n))

    jit = nb.njit(**JIT)
    prefix = jit(prefix)  # what `forward` calls
    return jit(forward)


def _until_backward(nb: Any, mn: Any, mx: Any) -> Any:
    """`backward(f, g, pg, out, L, whole)`: out[t] for the steps t < whole (whole windows):
    each block's suffix composite from t to its end, then the next block's prefix (`pg`) to
    the window's last step; two lanes side by side over the blocks whose every step has a
    whole window."""
    U = nb.uint64

    def suffix(f: Any, g: Any, pg: Any, out: Any, s: int, L: int, whole: int) -> None:
        # (F1, G1) then (_, G2) is max(G1, min(F1, G2)): the suffix composite from t to the
        # block's end, then the next block's prefix to the window's last step
        e = s + L - 1
        sf = f[e]
        sg = g[e]
        if e < whole:
            out[e] = mx(sg, mn(sf, pg[e + L - 1])) if L > 1 else sg
        for k in range(1, L):
            t = e - k
            sg = mx(g[t], mn(f[t], sg))
            sf = mn(f[t], sf)
            if t < whole:  # a window that is one whole block is its suffix
                out[t] = sg if t == s else mx(sg, mn(sf, pg[t + L - 1]))

    def backward(f: Any, g: Any, pg: Any, out: Any, L: int, whole: int) -> None:
        one = U(1)
        Q = ((whole - L) // L + 1) // 2 if whole >= L and L > 1 else 0
        o = U(Q * L)
        d = U(L - 1)
        for b in range(Q):
            e = U(b * L + L - 1)
            s0f, s0g, s1f, s1g = f[e], g[e], f[o + e], g[o + e]
            out[e] = mx(s0g, mn(s0f, pg[e + d]))
            out[o + e] = mx(s1g, mn(s1f, pg[o + e + d]))
            t = e - one
            for _ in range(L - 2):
                s0g = mx(g[t], mn(f[t], s0g))
                s0f = mn(f[t], s0f)
                s1g = mx(g[o + t], mn(f[o + t], s1g))
                s1f = mn(f[o + t], s1f)
                out[t] = mx(s0g, mn(s0f, pg[t + d]))
                out[o + t] = mx(s1g, mn(s1f, pg[o + t + d]))
                t -= one
            out[t] = mx(g[t], mn(f[t], s0g))
            out[o + t] = mx(g[o + t], mn(f[o + t], s1g))
        for b in range(2 * Q, (whole - 1) // L + 1):
            suffix(f, g, pg, out, b * L, L, whole)

    jit = nb.njit(**JIT)
    suffix = jit(suffix)  # what `backward` calls
    return jit(backward)


def untils() -> dict[str, Any]:
    """The until kernels: `UNTIL` (plain compares, for operands free of NaN) and `UNTIL_NAN`
    (NaN-propagating min/max)."""
    if not _UNTIL:
        nan_min, nan_max = helpers()["_mn"], helpers()["_mx"]
        _UNTIL.update(
            UNTIL=_until_kernel(lambda a, b: a if a < b else b, lambda a, b: a if a > b else b),
            UNTIL_NAN=_until_kernel(nan_min.py_func, nan_max.py_func))
    return _UNTIL
