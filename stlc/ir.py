"""The robustness IR: one small, interned graph of signal operations, and its op table.

What goes in: nothing; `stlc.lower` builds these nodes from a resolved formula.
What comes out: `Op` nodes. Every value is a signal of shape `(..., T)` (a batch of
robustness or arithmetic signals over steps t = 0..T-1), or a scalar constant.

Nodes are interned: building the same operation on the same arguments twice returns the same
object, so a sub-formula written twice (e.g. after `let` inlining) is one node, computed once.
All of the logic's semantics are decided when lowering to these ops; a backend only supplies
one implementation per op kind (see `stlc.backends`).

`ROWS` is the op table: one `OpRow` per kind, the one home of what the kind means (its
arguments and parameters, pointwise or temporal, its lattice and identity, the value at step
t, and for a pointwise kind the exact rule on float64 constants, NaN and +-0 included). Each
target keeps its own column, a dict keyed by kind in its own module, and
`tests/test_op_table.py` fails when a column lacks a kind of `ROWS`:

- fold: `ROWS[kind].value` (`fold`), the value on constants (lowering, the checker, the
  monitor's `finish`);
- array code: `stlc.backends.window.CODE_FOR_OP`, the line of kernel code over an op table
  (`OPS.min(a, b)`) that `stlc.codegen` renders and numpy, torch and numba run; their columns
  are the methods of `NumpyOps`, `TorchOps` (and `NumbaOps`) it names;
- scalar: `stlc.backends.scalar.SCALAR`, one value at a time in the compiled loops (numba,
  torch's CPU backward);
- backward: `stlc.backends.torch_reverse.BACKWARD`, the rules of the hand-written reverse pass;
- streaming: `stlc.stream.STREAM` (the monitor's node for a kind) and
  `stlc.monitor_scalar.STREAM_SCALAR` (its inline float source, over the scalar column).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import ClassVar, Literal, TypeAlias

Kind: TypeAlias = Literal[
    "signal", "const", "truth", "neg", "abs", "add", "sub", "mul", "div", "min", "max",
    "winmin", "winmax", "until", "shift", "rev",
]
"""The kinds, for the type checker: the type checker cannot read `ROWS`, so this is a second
copy, and `tests/test_op_table.py` fails when the two disagree."""
Param: TypeAlias = int | float | str
Family: TypeAlias = Literal["leaf", "pointwise", "temporal"]


def _div(x: float, y: float) -> float:
    """IEEE division: `1 / 0` is inf, `-1 / 0` -inf, `0 / 0` NaN, `1 / -0.0` -inf."""
    if y == 0:
        if x == 0 or math.isnan(x):
            return math.nan
        return math.copysign(math.inf, x) * math.copysign(1.0, y)
    return x / y


def _min(x: float, y: float) -> float:
    """`np.minimum`: NaN as soon as one argument is NaN, whatever the order (not Python's
    `min`, which keeps its first argument when comparisons with NaN are false)."""
    if math.isnan(x) or math.isnan(y):
        return math.nan
    return x if x < y else y  # np.minimum's choice: y on a tie (0.0 vs -0.0)


def _max(x: float, y: float) -> float:
    if math.isnan(x) or math.isnan(y):
        return math.nan
    return x if x > y else y


def _truth(x: float) -> float:
    """+inf where x != 0, -inf where x == 0, NaN kept (`NumpyOps.truth`)."""
    return (math.inf if x else -math.inf) if x == x else x


@dataclass(frozen=True, slots=True)
class OpRow:
    """What one IR kind means, whatever computes it (the columns: the module docstring)."""

    kind: str
    family: Family
    """`leaf` (reads no node), `pointwise` (step t from the arguments' step t) or `temporal`."""
    arity: int
    """How many `Op` arguments (`args`)."""
    params: tuple[str, ...]
    """The names of the static parameters (`arg`), in order."""
    doc: str
    """The value at step t."""
    value: Callable[..., float] | None = None
    """A pointwise kind's value on float64 numbers, exactly as the numpy kernels compute it."""
    folds: bool = False
    """Whether `fold` computes it on constants (lowering and the checker fold with it)."""
    lattice: Literal["min", "max"] | None = None
    """The lattice operation it is, or takes over a window."""
    monotone: tuple[int, ...] | None = None
    """The sign of each argument's effect (1 rising, -1 falling), or None: not monotone."""
    horizon: bool = False
    """Whether `arg[0]` counts steps into the future (a window's width, a shift's steps)."""
    reverses_time: bool = False
    """Whether it reads its argument backwards in time (the past operators)."""

    @property
    def identity(self) -> float | None:
        """The lattice's identity: +inf for min, -inf for max (what pads a clipped window)."""
        return None if self.lattice is None else math.inf if self.lattice == "min" else -math.inf


def _rows(*rows: OpRow) -> dict[str, OpRow]:
    return {row.kind: row for row in rows}


ROWS: dict[str, OpRow] = _rows(
    OpRow("signal", "leaf", 0, ("index", "name"), "trace column `index`"),
    OpRow("const", "leaf", 0, ("value",), "`value` at every step"),
    OpRow("truth", "pointwise", 1, (), "+inf where x != 0, -inf where x == 0 (bool signals)",
          value=_truth),
    OpRow("neg", "pointwise", 1, (), "-x", value=lambda x: -x, folds=True, monotone=(-1,)),
    OpRow("abs", "pointwise", 1, (), "abs(x)", value=abs, folds=True),
    OpRow("add", "pointwise", 2, (), "x + y", value=lambda x, y: x + y, folds=True,
          monotone=(1, 1)),
    OpRow("sub", "pointwise", 2, (), "x - y", value=lambda x, y: x - y, folds=True,
          monotone=(1, -1)),
    OpRow("mul", "pointwise", 2, (), "x * y", value=lambda x, y: x * y, folds=True),
    OpRow("div", "pointwise", 2, (), "x / y", value=_div, folds=True),
    OpRow("min", "pointwise", 2, (), "min(x, y), NaN if either is NaN", value=_min,
          folds=True, lattice="min", monotone=(1, 1)),
    OpRow("max", "pointwise", 2, (), "max(x, y), NaN if either is NaN", value=_max,
          folds=True, lattice="max", monotone=(1, 1)),
    OpRow("winmin", "temporal", 1, ("w",),
          "min of x over [t, min(t + w, T - 1)]; w may be inf", lattice="min", horizon=True),
    OpRow("winmax", "temporal", 1, ("w",),
          "max of x over [t, min(t + w, T - 1)]; w may be inf", lattice="max", horizon=True),
    OpRow("until", "temporal", 2, ("w",),
          "max over t' in [t, min(t + w, T - 1)] of min(g(t'), min of f over [t, t' - 1]) "
          "(empty: +inf)", horizon=True),
    OpRow("shift", "temporal", 1, ("k", "fill"),
          "x(t + k) if t + k <= T - 1 else `fill` (k >= 1)", horizon=True),
    OpRow("rev", "temporal", 1, (), "x(T - 1 - t): time reversal, for the past operators",
          reverses_time=True),
)
"""The op table: one row per IR kind."""

POINTWISE: frozenset[str] = frozenset(k for k, r in ROWS.items() if r.family == "pointwise")
TEMPORAL: frozenset[str] = frozenset(k for k, r in ROWS.items() if r.family == "temporal")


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
            row = ROWS[kind]  # sqlglot's `arg_types`: a node has the arguments its row says
            if len(args) != row.arity or len(arg) != len(row.params):
                raise ValueError(f"{kind} takes {row.arity} arguments and the parameters "
                                 f"{row.params}, not {len(args)} and {arg!r}")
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
    on float64 (`ROWS[kind].value`): IEEE arithmetic (`1 / 0` is inf, `-1 / 0` -inf, `0 / 0`
    NaN, `1 / -0.0` -inf), and `min`/`max` NaN as soon as one argument is NaN, whatever the
    order (`np.minimum`, not Python's `min`, which keeps its first argument when comparisons
    with NaN are false).

    >>> fold("div", 1.0, 0.0), fold("div", 1.0, -0.0), fold("min", 1.0, fold("div", 0.0, 0.0))
    (inf, -inf, nan)
    """
    row = ROWS.get(kind)
    if row is None or not row.folds or row.value is None or len(values) != row.arity:
        raise ValueError(f"cannot fold {kind!r} on {len(values)} constants")
    result: float = row.value(*values)
    return result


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
