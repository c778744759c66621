"""The robustness IR: one small, interned graph of signal operations.

What goes in: nothing; `stlc.lower` builds these nodes from a resolved formula.
What comes out: `Op` nodes. Every value is a signal of shape `(..., T)` (a batch of
robustness or arithmetic signals over steps t = 0..T-1), or a scalar constant.

Nodes are interned: building the same operation on the same arguments twice returns the same
object, so a sub-formula written twice (e.g. after `let` inlining) is one node, computed once.
All of the logic's semantics are decided when lowering to these ops; a backend only supplies
one implementation per op kind (see `stlc.backends`).

Op kinds (`arg` holds the static parameters):

| kind      | args   | arg            | value at step t                                        |
|-----------|--------|----------------|--------------------------------------------------------|
| `signal`  |        | (index, name)  | trace column `index`                                   |
| `const`   |        | (value,)       | `value` at every step                                  |
| `truth`   | x      |                | +inf where x != 0, -inf where x == 0 (bool signals)    |
| `neg`     | x      |                | -x                                                     |
| `abs`     | x      |                | abs(x)                                                 |
| `add` `sub` `mul` `div` | x, y |     | x op y                                                 |
| `min` `max` | x, y |                | min/max(x, y), NaN if either is NaN                    |
| `winmin` `winmax` | x | (w,)       | min/max of x over [t, min(t + w, T - 1)]; w may be inf |
| `until`   | f, g   | (w,)           | max over t' in [t, min(t + w, T - 1)] of              |
|           |        |                | min(g(t'), min of f over [t, t' - 1]) (empty: +inf)    |
| `shift`   | x      | (k, fill)      | x(t + k) if t + k <= T - 1 else `fill` (k >= 1)        |
| `rev`     | x      |                | x(T - 1 - t): time reversal, for the past operators    |
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import ClassVar, Literal, TypeAlias

Kind: TypeAlias = Literal[
    "signal", "const", "truth", "neg", "abs", "add", "sub", "mul", "div", "min", "max",
    "winmin", "winmax", "until", "shift", "rev",
]
Param: TypeAlias = int | float | str

POINTWISE: frozenset[str] = frozenset(
    {"truth", "neg", "abs", "add", "sub", "mul", "div", "min", "max"})
TEMPORAL: frozenset[str] = frozenset({"winmin", "winmax", "until", "shift", "rev"})


@dataclass(frozen=True, slots=True, eq=False)
class Op:
    """One interned IR node; compare with `is` (equal nodes are the same object)."""

    kind: Kind
    args: tuple[Op, ...]
    arg: tuple[Param, ...]

    _table: ClassVar[dict[tuple[str, tuple[int, ...], tuple[Param, ...]], Op]] = {}

    @staticmethod
    def make(kind: Kind, args: tuple[Op, ...] = (), arg: tuple[Param, ...] = ()) -> Op:
        # Arguments are themselves interned, so their ids identify them; `repr` of the params
        # keeps 0.0 and -0.0 (and inf) apart, which `==` on floats would merge.
        key = (kind, tuple(id(a) for a in args), tuple(repr(p) for p in arg))
        node = Op._table.get(key)
        if node is None:
            node = Op(kind, args, arg)
            Op._table[key] = node
        return node

    @property
    def value(self) -> float:
        """The value of a `const` node."""
        assert self.kind == "const"
        return float(self.arg[0])

    def __repr__(self) -> str:
        return render(self)


def signal(index: int, name: str) -> Op:
    return Op.make("signal", (), (index, name))


def const(value: float) -> Op:
    """A constant signal; NaN included (`x < 0 / 0` is NaN at every step, as the kernels would
    compute it from the unfolded division)."""
    return Op.make("const", (), (float(value),))


def fold(kind: Kind, *values: float) -> float:
    """The value of pointwise op `kind` on constants, exactly as the numpy kernels compute it
    on float64: IEEE arithmetic (`1 / 0` is inf, `-1 / 0` -inf, `0 / 0` NaN, `1 / -0.0` -inf),
    and `min`/`max` NaN as soon as one argument is NaN, whatever the order (`np.minimum`, not
    Python's `min`, which keeps its first argument when comparisons with NaN are false).

    >>> fold("div", 1.0, 0.0), fold("div", 1.0, -0.0), fold("min", 1.0, fold("div", 0.0, 0.0))
    (inf, -inf, nan)
    """
    match kind, values:
        case "neg", (x,):
            return -x
        case "abs", (x,):
            return abs(x)
        case "add", (x, y):
            return x + y
        case "sub", (x, y):
            return x - y
        case "mul", (x, y):
            return x * y
        case "div", (x, y):
            if y == 0:
                if x == 0 or math.isnan(x):
                    return math.nan
                return math.copysign(math.inf, x) * math.copysign(1.0, y)
            return x / y
        case "min" | "max", (x, y):
            if math.isnan(x) or math.isnan(y):
                return math.nan
            if kind == "min":
                return x if x < y else y  # np.minimum's choice: y on a tie (0.0 vs -0.0)
            return x if x > y else y
    raise ValueError(f"cannot fold {kind!r} on {len(values)} constants")


def nodes(root: Op) -> Iterator[Op]:
    """Every node reachable from `root` once, arguments before their users."""
    seen: set[int] = set()
    stack: list[tuple[Op, bool]] = [(root, False)]
    while stack:
        node, expanded = stack.pop()
        if id(node) in seen:
            continue
        if expanded:
            seen.add(id(node))
            yield node
            continue
        stack.append((node, True))
        stack.extend((a, False) for a in reversed(node.args) if id(a) not in seen)


def render(root: Op) -> str:
    """A readable listing, one node a line: `v3 = winmin(v2; w=10)`."""
    names: dict[int, str] = {}
    lines: list[str] = []
    for node in nodes(root):
        names[id(node)] = f"v{len(names)}"
        params = "; ".join(f"{p!r}" for p in node.arg)
        args = ", ".join(names[id(a)] for a in node.args)
        inner = "; ".join(s for s in (args, params) if s)
        lines.append(f"{names[id(node)]} = {node.kind}({inner})")
    return "\n".join(lines)
