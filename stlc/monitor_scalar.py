"""The streaming monitor's per-sample engine: one float64 stream, in plain Python floats.

What goes in: the numpy engine's graph of stream nodes for a spec (`stlc.stream._Builder`,
each node with its delay and `need`), then samples as lists of floats in schema column order.
What comes out: `ScalarEngine`, whose `push(rows)` returns the values that became final (the
same values as the numpy engine's `push`, docs/monitor.md), and whose `finish()` returns what
`close()` would, without changing the state (so `provisional()` is `finish()`).

Why: a one-sample push through the numpy engine is a few ufunc calls on 1-element arrays per
node (~70 µs); here the whole spec is one generated Python function of the sample's values,
straight-line code over floats, lists and deques, compiled once (`compile`, cached by source).

The same node semantics as `stlc.monitor`: a node with delay d emits the value of step n - d
at sample n, as long as n - d <= need, and reads its arguments' values of the same sample
(through a FIFO where an operand has a smaller delay). So which nodes emit, ingest or queue
depends on the sample index alone, and changes at finitely many indices (the warm-up of the
delays, the end of `need`): the sample axis is cut there into phases, each with its own
function, generated when the stream first reaches it, with no tests left in the code but a
window's end of block. Windows are van Herk/Gil-Werman blocks in Python lists (a block's
suffixes recomputed once a block), the maps (F, G) of an until/since as two lists, unbounded
windows keep their wanted inputs and fold the rest. Min and max propagate NaN as
`np.minimum`/`np.maximum` do, division by zero gives ±inf/NaN as numpy (`ir.fold`), and
`truth`/`abs` follow `NumpyOps`.
"""

from __future__ import annotations

import functools
import math
import re
from collections import deque
from collections.abc import Callable, Sequence
from types import CodeType
from typing import Any

from stlc import ir
from stlc.backends.scalar import SCALAR
from stlc.stream import (
    Monoid,
    _Alias,
    _Column,
    _Const,
    _FutureShift,
    _FutureWindow,
    _Maps,
    _Node,
    _PastShift,
    _PastWindow,
    _Pointwise,
    _Unbounded,
)

__all__ = ["ScalarEngine"]

INF = math.inf
NINF = -math.inf
NAN = math.nan
Step = Callable[..., Any]


def _min(a: float, b: float) -> float:
    """`np.minimum` on floats: NaN if either is NaN (at a tie of 0.0 and -0.0 it keeps `a`,
    where `np.minimum` and `ir.fold` take `b`: equal values, another sign bit)."""
    return a if a <= b else b if b < a else NAN


def _max(a: float, b: float) -> float:
    return a if a >= b else b if b > a else NAN


def _apply(kind: str, values: Sequence[float]) -> float:
    """A pointwise op on floats, as `NumpyOps` computes it on float64 (`ir.ROWS`)."""
    rule = ir.ROWS[kind].value
    assert rule is not None
    return rule(*values)


_UNROLL = 24  # blocks up to this long get their suffixes recomputed inline


STREAM_SCALAR: dict[str, str | None] = {
    **SCALAR,  # -x, abs(x), x + y, x - y, x * y: as the compiled loops write them
    "div": "{0} / {1} if {1} else DIV({0}, {1})",  # Python raises on / 0; DIV is `ir.fold`'s
    "min": "{0} if {0} <= {1} else {1} if {1} < {0} else NAN",  # `_min`, inline
    "max": "{0} if {0} >= {1} else {1} if {1} > {0} else NAN",
    "truth": "(INF if {0} else NINF) if {0} == {0} else {0}",
}
"""The streaming column of the op table (`stlc.ir.ROWS`), per sample: a pointwise kind as
inline Python over floats (the names of `_HELPERS`), over the compiled loops' base
(`stlc.backends.scalar.SCALAR`) where Python writes them alike; None for the kinds the
engine builds itself (`_Source.node`). `_min` and `_max` are the same rules as
functions (`tests/test_op_table.py` holds them equal)."""


def _lo_min(a: str, b: str) -> str:
    """Source of `_min(a, b)` on two names, inline."""
    return str(STREAM_SCALAR["min"]).format(a, b)


def _lo_max(a: str, b: str) -> str:
    return str(STREAM_SCALAR["max"]).format(a, b)


def _suffix_min(block: list[float], suffix: list[float]) -> None:
    acc = block[-1]
    suffix[len(block) - 1] = acc
    for i in range(len(block) - 2, -1, -1):
        x = block[i]
        acc = acc if acc <= x else x if x < acc else NAN
        suffix[i] = acc


def _suffix_max(block: list[float], suffix: list[float]) -> None:
    acc = block[-1]
    suffix[len(block) - 1] = acc
    for i in range(len(block) - 2, -1, -1):
        x = block[i]
        acc = acc if acc >= x else x if x > acc else NAN
        suffix[i] = acc


def _suffix_maps(oldest_outer: bool, bf: list[float], bg: list[float], sf: list[float],
                 sg: list[float]) -> None:
    """The suffix composites of a block of maps, in place (see `_PyMaps.combine`)."""
    n = len(bf)
    f, g = bf[n - 1], bg[n - 1]
    sf[n - 1], sg[n - 1] = f, g
    for i in range(n - 2, -1, -1):
        if oldest_outer:  # block[i] outermost
            f, g = _min(bf[i], f), _max(bg[i], _min(bf[i], g))
        else:
            f, g = _min(f, bf[i]), _max(g, _min(f, bg[i]))
        sf[i], sg[i] = f, g


# ---------------------------------------------------------------------------------------------
# Monoids on Python values, for `finish` (not the hot path): floats, or (F, G) pairs.


class _PyExtremes:
    def __init__(self, is_min: bool) -> None:
        self.identity: Any = INF if is_min else NINF
        self.pick = _min if is_min else _max

    def combine(self, older: Any, newer: Any) -> Any:
        return self.pick(older, newer)

    def value(self, c: Any) -> float:
        return float(c)

    clipped = value


class _PyMaps:
    """As `stlc.stream._Maps`: a map x -> max(G, min(F, x)); `oldest_outer` for until."""

    identity: Any = (INF, NINF)

    def __init__(self, oldest_outer: bool) -> None:
        self.oldest_outer = oldest_outer

    def combine(self, older: Any, newer: Any) -> Any:
        outer, inner = (older, newer) if self.oldest_outer else (newer, older)
        return (_min(outer[0], inner[0]), _max(outer[1], _min(outer[0], inner[1])))

    def value(self, c: Any) -> float:
        return float(c[1])

    def clipped(self, c: Any) -> float:
        return _max(c[1], _min(c[0], NINF))


PyMonoid = _PyExtremes | _PyMaps


def _py_monoid(monoid: Monoid) -> PyMonoid:
    if isinstance(monoid, _Maps):
        return _PyMaps(monoid.oldest_outer)
    return _PyExtremes(monoid.fill == INF)


class _LocalSliding:
    """A copy of one sliding window's state, pushed on at `finish` (as `_Sliding`)."""

    def __init__(self, monoid: PyMonoid, block: list[Any], suffix: list[Any], pos: int,
                 prefix: Any, whole: bool) -> None:
        self.monoid, self.block, self.suffix = monoid, block, suffix
        self.pos, self.prefix, self.whole = pos, prefix, whole
        self.length = len(block)

    def push(self, x: Any) -> Any:
        p, mo = self.pos, self.monoid
        self.block[p] = x
        run = mo.combine(self.prefix, x) if p else x
        out = mo.combine(self.suffix[p + 1], run) if p + 1 < self.length else run
        self.prefix, self.pos = run, p + 1
        if self.pos == self.length:
            self.suffix = self._suffixes(self.block)
            self.pos, self.whole = 0, True
        return out

    def _suffixes(self, values: list[Any]) -> list[Any]:
        out = list(values)
        for i in range(len(out) - 2, -1, -1):
            out[i] = self.monoid.combine(values[i], out[i + 1])
        return out

    def tail(self, count: int) -> list[Any]:
        """The composites over [t, last] for the last `count` (< length) steps pushed."""
        current = self._suffixes(self.block[: self.pos])
        if self.whole:
            previous = self.suffix
            if self.pos:
                previous = [self.monoid.combine(s, self.prefix) for s in previous]
            current = previous + current
        return current[max(0, len(current) - count):]


# ---------------------------------------------------------------------------------------------
# The plan: what each node does at each sample, and over which samples.

Span = tuple[float, float]  # samples n with lo <= n <= hi
NEVER: Span = (INF, -INF)


def _span(delay: float, want: float) -> Span:
    """The samples at which a node of this delay delivers the steps 0..want."""
    return NEVER if delay == INF or want < 0 else (delay, delay + want)


def _emitted(delay: float, need: float, samples: int) -> int:
    """How many steps a node has emitted after `samples` samples (wanted ones only)."""
    if delay == INF:
        return 0
    return int(min(max(samples - delay, 0), need + 1))


@functools.lru_cache(maxsize=512)
def _compiled(source: str) -> CodeType:
    return compile(source, "<stlc.monitor_scalar>", "exec")


class _Plan:
    """The static part of an engine, shared by its copies: the nodes, their events' spans,
    the phase boundaries, and the initial state."""

    def __init__(self, nodes: list[_Node], width: int) -> None:
        self.nodes, self.width = nodes, width
        self.fifo: dict[tuple[int, int], str] = {}  # (node, position) -> deque's name
        self.events: dict[tuple[str, int, int], Span] = {}
        self.state: dict[str, Any] = {}
        self.monoids: dict[int, PyMonoid] = {}
        for i, node in enumerate(nodes):
            self._plan(i, node)
        cuts = {0.0}
        for lo, hi in self.events.values():
            if lo <= hi:
                cuts.update(c for c in (lo, hi + 1) if c != INF)
        self.cuts = sorted(cuts)

    def _plan(self, i: int, node: _Node) -> None:
        ev, st = self.events, self.state
        ev["out", i, 0] = _span(node.delay, node.need)
        if isinstance(node, _Const):
            st[f"c{i}"] = float(node.value)
        elif isinstance(node, _Pointwise):
            for pos, operand in enumerate(node.operands):
                if isinstance(operand, int):
                    if self.nodes[operand].delay < node.delay:
                        self._fifo(i, pos, operand, node.need)
                else:
                    st[f"c{i}_{pos}"] = float(operand)
        elif isinstance(node, _FutureWindow | _PastWindow | _Unbounded):
            self.monoids[i] = mo = _py_monoid(node.monoid)
            aligned = max(self.nodes[a].delay for a in node.args)
            want = node.arg_needs()[0]
            for pos, a in enumerate(node.args):
                if self.nodes[a].delay < aligned:
                    self._fifo(i, pos, a, want)
            if isinstance(node, _Unbounded):
                ev["keep", i, 0] = _span(aligned, node.need)
                ev["fold", i, 0] = NEVER if aligned == INF else (aligned + node.need + 1, INF)
                if isinstance(mo, _PyMaps):
                    st[f"kf{i}"], st[f"kg{i}"] = [], []
                    st[f"uf{i}"], st[f"ug{i}"] = INF, NINF
                else:
                    st[f"k{i}"], st[f"u{i}"] = [], mo.identity
                return
            ev["in", i, 0] = _span(aligned, want)
            length = self.length(i)
            if length is None:  # a past window over the whole past: one running composite
                if isinstance(mo, _PyMaps):
                    st[f"uf{i}"], st[f"ug{i}"] = INF, NINF
                else:
                    st[f"u{i}"] = mo.identity
                return
            st[f"p{i}"], st[f"wb{i}"] = 0, False
            if isinstance(mo, _PyMaps):
                st[f"bf{i}"], st[f"bg{i}"] = [0.0] * length, [0.0] * length
                st[f"sf{i}"], st[f"sg{i}"] = [INF] * length, [NINF] * length
                st[f"rf{i}"], st[f"rg{i}"] = INF, NINF
            else:
                # One identity past the end: the window ending a block is its prefix alone.
                st[f"b{i}"], st[f"s{i}"] = [0.0] * length, [mo.identity] * (length + 1)
                st[f"r{i}"] = mo.identity
        elif isinstance(node, _PastShift):
            self._fifo(i, 0, node.args[0], node.need - node.k)
            st[f"q{i}_0"].extend([float(node.fill)] * node.k)

    def _fifo(self, i: int, pos: int, arg: int, want: float) -> None:
        name = f"q{i}_{pos}"
        self.fifo[i, pos] = name
        self.state[name] = deque()
        self.events["edge", i, pos] = _span(self.nodes[arg].delay, want)

    def length(self, i: int) -> int | None:
        """A window's block length (w + 1), None for a past window over the whole past."""
        node = self.nodes[i]
        if isinstance(node, _FutureWindow):
            return node.width + 1
        if isinstance(node, _PastWindow) and node.window is not None:
            return node.window.length
        return None

    def phase(self, n: int) -> tuple[float, str]:
        """The source of the phase of sample n (`_Source`), and where that phase ends."""
        end = next((c for c in self.cuts if c > n), INF)
        active = {key for key, (lo, hi) in self.events.items() if lo <= n <= hi}
        return end, _Source(self, active).render()


class _Source:
    """One phase's code: `make(S)`, which binds the state dict S and returns `step(row)`
    (a sample's values as a list -> the root's new value, or None) and `save()` (the
    scalars it assigns, back into S)."""

    def __init__(self, plan: _Plan, active: set[tuple[str, int, int]]) -> None:
        self.plan, self.active = plan, active
        self.lines: list[str] = []
        self.assigned: set[str] = set()
        self.var: list[str] = []
        self.temp = 0

    def render(self) -> str:
        for i, node in enumerate(self.plan.nodes):
            self.var.append(f"v{i}")
            self.node(i, node)
        root = len(self.plan.nodes) - 1
        result = self.var[root] if ("out", root, 0) in self.active else "None"
        params = "".join(f"x{j}, " for j in range(self.plan.width))
        # The state's names the code reads become closure variables of `make(S)` (faster
        # than globals); the scalars it assigns go back to S in `save()`.
        code = "\n".join(self.lines) + f"\n{result}"
        used = sorted(set(re.findall(r"\b[A-Za-z_]\w*\b", code))
                      & (set(self.plan.state) | set(_HELPERS)))
        scalars = sorted(self.assigned)
        lines = ["def make(S):"] + [f"    {name} = S[{name!r}]" for name in used]
        lines += [f"    {name} = S[{name!r}]" for name in scalars if name not in used]
        lines.append("    def step(row):")  # one list, unpacked: cheaper than *row
        if scalars:
            lines.append("        nonlocal " + ", ".join(scalars))
        if params:
            lines.append(f"        {params}= row")
        lines += [f"        {line}" for line in self.lines] + [f"        return {result}"]
        lines.append("    def save():")
        lines += [f"        S[{name!r}] = {name}" for name in scalars] or ["        pass"]
        lines.append("    return step, save")
        return "\n".join(lines) + "\n"

    def fresh(self) -> str:
        self.temp += 1
        return f"t{self.temp}"

    def emit(self, line: str) -> None:
        self.lines.append(line)

    def operand(self, i: int, pos: int, arg: int) -> str:
        """The name holding argument `arg` at position `pos`, aligned to node i's step."""
        queue = self.plan.fifo.get((i, pos))
        if queue is None:
            return self.var[arg]
        name = self.fresh()
        self.emit(f"{name} = {queue}.popleft()")
        return name

    def edges(self, i: int, args: Sequence[int]) -> None:
        for pos, arg in enumerate(args):
            if ("edge", i, pos) in self.active:
                self.emit(f"{self.plan.fifo[i, pos]}.append({self.var[arg]})")

    def node(self, i: int, node: _Node) -> None:
        out = ("out", i, 0) in self.active
        if isinstance(node, _Column):
            self.var[i] = f"x{node.index}"
        elif isinstance(node, _Const):
            self.var[i] = f"c{i}"
        elif isinstance(node, _Alias | _FutureShift):
            self.var[i] = self.var[node.args[0]]  # the same sample's value (see the plan)
        elif isinstance(node, _PastShift):
            self.edges(i, node.args)
            if out:
                self.emit(f"v{i} = q{i}_0.popleft()")
        elif isinstance(node, _Pointwise):
            streams = [a for a in node.operands if isinstance(a, int)]
            positions = [p for p, a in enumerate(node.operands) if isinstance(a, int)]
            for pos, arg in zip(positions, streams, strict=True):
                if ("edge", i, pos) in self.active:
                    self.emit(f"{self.plan.fifo[i, pos]}.append({self.var[arg]})")
            if out:
                names = [self.operand(i, p, a) if isinstance(a, int) else f"c{i}_{p}"
                         for p, a in enumerate(node.operands)]
                self.emit(f"v{i} = {self.pointwise(node.kind, names)}")
        elif isinstance(node, _FutureWindow | _PastWindow | _Unbounded):
            self.edges(i, node.args)
            self.window(i, node, out)
        else:
            raise NotImplementedError(type(node).__name__)

    def pointwise(self, kind: str, names: list[str]) -> str:
        code = STREAM_SCALAR.get(kind)
        if code is None:
            raise NotImplementedError(kind)
        return code.format(*names)

    def window(self, i: int, node: _FutureWindow | _PastWindow | _Unbounded,
               out: bool) -> None:
        mo = self.plan.monoids[i]
        ingest = [k for k in (("in", i, 0), ("keep", i, 0), ("fold", i, 0)) if k in self.active]
        if not ingest:
            return
        values = [self.operand(i, p, a) for p, a in enumerate(node.args)]
        event = ingest[0][0]
        if event == "keep":
            if isinstance(mo, _PyMaps):
                self.emit(f"kf{i}.append({values[0]}); kg{i}.append({values[1]})")
            else:
                self.emit(f"k{i}.append({values[0]})")
            return
        if event == "fold" or self.plan.length(i) is None:
            self.running(i, mo, values, clipped_out=out and event == "in")
            return
        if isinstance(mo, _PyMaps):
            self.sliding_maps(i, mo, values, out)
        else:
            self.sliding_extremes(i, mo, values[0], out)

    def running(self, i: int, mo: PyMonoid, values: list[str], clipped_out: bool) -> None:
        """Fold one step into a running composite (the older side), and for a past window
        over the whole past emit its clipped value."""
        if isinstance(mo, _PyMaps):
            f, g = values
            self.assigned.update((f"uf{i}", f"ug{i}"))
            uf, ug, t = self.fresh(), self.fresh(), self.fresh()
            self.emit(f"{uf} = uf{i}; {ug} = ug{i}")
            if mo.oldest_outer:  # the running composite outermost
                self.emit(f"{t} = {_lo_min(uf, g)}")
                self.emit(f"ug{i} = {ug} = {_lo_max(ug, t)}")
                self.emit(f"uf{i} = {uf} = {_lo_min(uf, f)}")
            else:
                self.emit(f"{t} = {_lo_min(f, ug)}")
                self.emit(f"ug{i} = {ug} = {_lo_max(g, t)}")
                self.emit(f"uf{i} = {uf} = {_lo_min(f, uf)}")
            if clipped_out:  # max(G, min(F, -inf)): G, or NaN where F is NaN
                self.emit(f"v{i} = {ug} if {uf} == {uf} else NAN")
            return
        lo = _lo_min if mo.pick is _min else _lo_max
        u = self.fresh()
        self.assigned.add(f"u{i}")
        self.emit(f"{u} = u{i}")
        self.emit(f"u{i} = {u} = {lo(u, values[0])}")
        if clipped_out:
            self.var[i] = u

    def sliding_extremes(self, i: int, mo: _PyExtremes, x: str, out: bool) -> None:
        lo = _lo_min if mo.pick is _min else _lo_max
        last = self.plan.length(i)
        assert last is not None
        p, r = self.fresh(), self.fresh()
        self.assigned.update((f"p{i}", f"r{i}", f"wb{i}"))
        self.emit(f"{p} = p{i}")
        self.emit(f"b{i}[{p}] = {x}")
        self.emit(f"{r} = r{i}")
        self.emit(f"r{i} = {r} = {lo(r, x)}")
        if out:
            o = self.fresh()
            self.emit(f"{o} = s{i}[{p} + 1]")
            self.emit(f"v{i} = {lo(o, r)}")
        reset = f"r{i} = {'INF' if mo.pick is _min else 'NINF'}"
        if last > _UNROLL:
            self.block_end(i, p, last, "SUFMIN" if mo.pick is _min else "SUFMAX",
                           f"b{i}, s{i}", reset)
            return
        # A short block's suffixes written out: the call and loop would cost as much as
        # the block's samples themselves.
        values = [self.fresh() for _ in range(last)]
        acc = [self.fresh() for _ in range(last)]
        self.emit(f"if {p} == {last - 1}:")
        self.emit(f"    {', '.join(values)}{',' if last == 1 else ''} = b{i}")
        self.emit(f"    {acc[-1]} = {values[-1]}")
        for k in range(last - 2, -1, -1):
            self.emit(f"    {acc[k]} = {lo(acc[k + 1], values[k])}")
        self.emit(f"    s{i}[:{last}] = ({', '.join(acc)}{',' if last == 1 else ''})")
        self.emit(f"    {reset}; p{i} = 0; wb{i} = True")
        self.emit("else:")
        self.emit(f"    p{i} = {p} + 1")

    def block_end(self, i: int, p: str, length: int, function: str, lists: str,
                  reset: str) -> None:
        self.emit(f"if {p} == {length - 1}:")
        self.emit(f"    {function}({lists}); {reset}; p{i} = 0; wb{i} = True")
        self.emit("else:")
        self.emit(f"    p{i} = {p} + 1")

    def sliding_maps(self, i: int, mo: _PyMaps, values: list[str], out: bool) -> None:
        f, g = values
        length = self.plan.length(i)
        assert length is not None
        p, rf, rg, t = self.fresh(), self.fresh(), self.fresh(), self.fresh()
        self.assigned.update((f"p{i}", f"rf{i}", f"rg{i}", f"wb{i}"))
        self.emit(f"{p} = p{i}")
        self.emit(f"bf{i}[{p}] = {f}; bg{i}[{p}] = {g}")
        self.emit(f"if {p}:")
        self.emit(f"    {rf} = rf{i}; {rg} = rg{i}")
        if mo.oldest_outer:  # until: the prefix so far outermost
            self.emit(f"    {t} = {_lo_min(rf, g)}")
            self.emit(f"    {rg} = {_lo_max(rg, t)}")
            self.emit(f"    {rf} = {_lo_min(rf, f)}")
        else:  # since: the new step outermost
            self.emit(f"    {t} = {_lo_min(f, rg)}")
            self.emit(f"    {rg} = {_lo_max(g, t)}")
            self.emit(f"    {rf} = {_lo_min(f, rf)}")
        self.emit(f"    rf{i} = {rf}; rg{i} = {rg}")
        self.emit("else:")
        self.emit(f"    rf{i} = {rf} = {f}; rg{i} = {rg} = {g}")
        if out:
            sf, sg = self.fresh(), self.fresh()
            self.emit(f"if {p} != {length - 1}:")
            self.emit(f"    {sf} = sf{i}[{p} + 1]; {sg} = sg{i}[{p} + 1]")
            if mo.oldest_outer:  # the previous block's suffix outermost
                self.emit(f"    {t} = {_lo_min(sf, rg)}")
                self.emit(f"    v{i} = {_lo_max(sg, t)}")
            else:
                self.emit(f"    {t} = {_lo_min(rf, sg)}")
                self.emit(f"    v{i} = {_lo_max(rg, t)}")
            self.emit("else:")
            self.emit(f"    v{i} = {rg}")
        self.block_end(i, p, length, "SUFUNTIL" if mo.oldest_outer else "SUFSINCE",
                       f"bf{i}, bg{i}, sf{i}, sg{i}", "pass")


_HELPERS: dict[str, Any] = {
    "INF": INF, "NINF": NINF, "NAN": NAN, "abs": abs,
    "DIV": functools.partial(ir.fold, "div"),
    "SUFMIN": _suffix_min, "SUFMAX": _suffix_max,
    "SUFUNTIL": functools.partial(_suffix_maps, True),
    "SUFSINCE": functools.partial(_suffix_maps, False),
}


class ScalarEngine:
    """The state of one float64 stream through a spec's nodes (see the module docstring).

    Args:
        nodes: the numpy engine's nodes for the spec, arguments first, `need` set.
        width: the number of signals (columns) a sample has.
    """

    def __init__(self, nodes: list[_Node], width: int) -> None:
        self.plan = _Plan(nodes, width)
        self.samples = 0
        self.state: dict[str, Any] = {**_HELPERS, **self.plan.state}
        for key, value in self.plan.state.items():  # the plan's lists are a template
            if isinstance(value, list | deque):
                self.state[key] = value.copy()
        # `step(row)` takes sample number `samples` while `samples < end` (then `enter`);
        # `Monitor.push` calls it directly for a one-sample push.
        self.end: float = -1
        self.step: Step = _no_step
        self._save: Callable[[], None] = _no_save  # the step's scalars back into `state`

    def __getstate__(self) -> dict[str, Any]:
        """Copies (`copy.deepcopy`, pickle) keep the state, not the step function, whose
        closure is this engine's: a copy generates its own at its next sample."""
        self._save()
        state = {k: v for k, v in self.state.items() if k not in _HELPERS and k != "__builtins__"}
        return {"plan": self.plan, "samples": self.samples, "state": state}

    def __setstate__(self, saved: dict[str, Any]) -> None:
        self.plan, self.samples = saved["plan"], saved["samples"]
        self.state = {**_HELPERS, **saved["state"]}
        self.end, self.step, self._save = -1, _no_step, _no_save

    def push_one(self, row: Sequence[float]) -> float | None:
        """One sample: the root's value that became final with it, or None."""
        if self.samples >= self.end:
            self.enter()
        self.samples += 1
        out: float | None = self.step(row)
        return out

    def push(self, rows: Sequence[Sequence[float]]) -> list[float]:
        out: list[float] = []
        for row in rows:
            value = self.push_one(row)
            if value is not None:
                out.append(value)
        return out

    def enter(self) -> None:
        """Switch to the step function of the phase that sample number `samples` is in."""
        self._save()
        end, source = self.plan.phase(self.samples)
        namespace: dict[str, Any] = {}
        exec(_compiled(source), namespace)
        self.step, self._save = namespace["make"](self.state)
        self.end = end

    def held(self) -> int:
        """How many step values the engine holds (as `_Node.held` counts them)."""
        st = self.state
        total = sum(len(st[queue]) for queue in self.plan.fifo.values())
        for i, node in enumerate(self.plan.nodes):
            length = self.plan.length(i)
            if length is not None:
                total += 2 * length + 1  # a block, its suffixes and a prefix
            elif isinstance(node, _Unbounded):
                total += len(st[f"kf{i}" if f"kf{i}" in st else f"k{i}"]) + 1
            elif isinstance(node, _PastWindow):
                total += 1  # the running composite
        return total

    def finish(self) -> list[float]:
        """The values of the steps not yet final, the trace ending now; the state is left
        as it is."""
        self._save()
        root = self.plan.nodes[-1]
        if _emitted(root.delay, root.need, self.samples) > min(self.samples - 1, root.need):
            return []  # every wanted step is final (a first_only value already returned)
        fin: list[list[Any]] = []
        for i, node in enumerate(self.plan.nodes):
            fin.append(self._finish(i, node, fin))
        return [float(v) for v in fin[-1]]

    def _aligned(self, i: int, pos: int, arg: int, fin: list[list[Any]],
                 count: int) -> list[Any]:
        queue = self.plan.fifo.get((i, pos))
        values = fin[arg] if queue is None else [*self.state[queue], *fin[arg]]
        return values[:count]

    def _finish(self, i: int, node: _Node, fin: list[list[Any]]) -> list[Any]:
        n, st = self.samples, self.state
        start = _emitted(node.delay, node.need, n)
        count = max(0, int(min(n - 1, node.need)) + 1 - start)
        if not count or isinstance(node, _Column | _Const):
            return []  # no consumer wants more of it (see `_aligned`)
        if isinstance(node, _Alias):
            return fin[node.args[0]][:count]
        if isinstance(node, _FutureShift):
            arg = node.args[0]
            base = _emitted(self.plan.nodes[arg].delay, self.plan.nodes[arg].need, n)
            return [fin[arg][s + node.k - base] if s + node.k <= n - 1 else node.fill
                    for s in range(start, start + count)]
        if isinstance(node, _PastShift):
            return self._aligned(i, 0, node.args[0], fin, count)
        if isinstance(node, _Pointwise):
            columns = [self._aligned(i, p, a, fin, count) if isinstance(a, int) else [a] * count
                       for p, a in enumerate(node.operands)]
            return [_apply(node.kind, values) for values in zip(*columns, strict=True)]
        mo = self.plan.monoids[i]
        aligned = max(self.plan.nodes[a].delay for a in node.args)
        if isinstance(node, _PastWindow):
            steps = self._steps(i, node, mo, fin, count)
            if self.plan.length(i) is None:
                running = self._running(i, mo)
                out = []
                for x in steps:
                    running = mo.combine(running, x)
                    out.append(mo.clipped(running))
                return out
            window = self._sliding(i, mo)
            return [mo.value(window.push(x)) for x in steps]
        if isinstance(node, _FutureWindow):
            want = node.need + node.width
            ingested = _emitted(aligned, want, n)
            steps = self._steps(i, node, mo, fin, int(min(n, want + 1)) - ingested)
            window = self._sliding(i, mo)
            out = []
            for j, x in enumerate(steps, start=ingested):
                composite = window.push(x)
                if j >= node.width:
                    out.append(mo.value(composite))
            out += [mo.clipped(c) for c in window.tail(min(node.width, n))]
            return out[:count]
        assert isinstance(node, _Unbounded)
        ingested = int(max(0, n - aligned))
        kept = [*zip(st[f"kf{i}"], st[f"kg{i}"], strict=True)] if isinstance(mo, _PyMaps) \
            else list(st[f"k{i}"])
        running = self._running(i, mo)
        for j, x in enumerate(self._steps(i, node, mo, fin, n - ingested), start=ingested):
            if j <= node.need:
                kept.append(x)
            else:
                running = mo.combine(running, x)
        out = []
        for x in reversed(kept):
            running = mo.combine(x, running)
            out.append(mo.clipped(running))
        return out[::-1]

    def _steps(self, i: int, node: _FutureWindow | _PastWindow | _Unbounded,
               mo: PyMonoid, fin: list[list[Any]], count: int) -> list[Any]:
        columns = [self._aligned(i, p, a, fin, count) for p, a in enumerate(node.args)]
        return list(zip(*columns, strict=True)) if isinstance(mo, _PyMaps) else columns[0]

    def _running(self, i: int, mo: PyMonoid) -> Any:
        st = self.state
        return (st[f"uf{i}"], st[f"ug{i}"]) if isinstance(mo, _PyMaps) else st[f"u{i}"]

    def _sliding(self, i: int, mo: PyMonoid) -> _LocalSliding:
        st = self.state
        if isinstance(mo, _PyMaps):
            block = [*zip(st[f"bf{i}"], st[f"bg{i}"], strict=True)]
            suffix = [*zip(st[f"sf{i}"], st[f"sg{i}"], strict=True)]
            prefix: Any = (st[f"rf{i}"], st[f"rg{i}"])
        else:
            block, suffix, prefix = list(st[f"b{i}"]), st[f"s{i}"][:-1], st[f"r{i}"]
        return _LocalSliding(mo, block, suffix, st[f"p{i}"], prefix, st[f"wb{i}"])


def _no_step(row: Sequence[float]) -> float | None:
    raise AssertionError("no phase entered")


def _no_save() -> None:
    pass
