"""Code generation: a spec as a standalone, readable Python module (`stlc compile`).

What goes in: a checked `Spec`, a backend ("numpy" or "torch") and an optional smooth
temperature.
What comes out: the text of a module that imports only the standard library and numpy (or
torch), defining `robustness(trace)` (shape `(...)`) and `robustness_signal(trace)`
(`(..., T)`) with the same contract and the same results as `stlc.compile(spec, backend)`.

The module is the backend's op table and the shared window primitives, copied verbatim from
`stlc/backends/` (the text between their `codegen:` markers), followed by the spec's two plans
(`stlc.kernel.schedule`) rendered one instruction a line. Nothing from the spec reaches the
text except through `_name` (identifiers, checked again here, always inside a string literal)
and `_number` (the repr of a float or int, checked to be one): a spec cannot inject code.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from importlib import resources
from typing import Literal, TypeAlias

from stlc import ir
from stlc.ir import Op
from stlc.lower import lower_spec
from stlc.program import Spec
from stlc.schema import IDENTIFIER

Backend: TypeAlias = Literal["numpy", "torch"]
BACKENDS: tuple[Backend, ...] = ("numpy", "torch")


@dataclass(frozen=True, slots=True)
class Instr:
    """`v[dest] = kind(v[args]..., *params)`; `signal` reads a column, `const` is a number.

    Beyond the IR kinds, `first` is x[..., 0], `last` x[..., -1], and `headmin`/`headmax`
    reduce x[..., :w + 1]: the value at t = 0 of a window over x, without computing the window
    at every step.
    """

    dest: int
    kind: str
    args: tuple[int, ...]
    params: tuple[ir.Param, ...]


@dataclass(frozen=True, slots=True)
class Plan:
    """A straight-line program: `instrs` in order; the answer is in `v[result]`."""

    instrs: tuple[Instr, ...]
    result: int
    at_zero: bool


def schedule(root: Op, *, at_zero: bool, exact: bool = True) -> Plan:
    """The instructions computing `root`'s whole signal, or (`at_zero`) only its t = 0 value.

    At t = 0 a window is a reduction, and (`exact`, i.e. not smooth) reductions are pushed
    towards the trace columns by identities that hold exactly in IEEE arithmetic, NaN and
    +-inf included (docs/semantics.md, "Cost"): the min over a window of `c - e` is
    `c - (max of e)` (rounding is monotone), of `e + c` is `(min of e) + c`, of `-e` is
    `-(max of e)`; and `eventually always x` at t = 0 is `max(x(T - 1), min of x)`. Each
    replaces a pass over a whole `(..., T)` signal by one over `(...)` values. The min of
    `min(a, b)` is also `min(min of a, min of b)`, but that is not used: a reduction over a
    short time axis costs numpy T - 1 calls (`NumpyOps._reduce`), more than the pointwise
    `min` it would save (measured on the W1 benchmark: 7.4x the floor against 6.2x).
    """
    instrs: list[Instr] = []
    full: dict[int, int] = {}
    first: dict[int, int] = {}
    heads: dict[tuple[int, str, float], int] = {}
    lasts: dict[int, int] = {}

    def emit(kind: str, args: tuple[int, ...], params: tuple[ir.Param, ...]) -> int:
        instrs.append(Instr(len(instrs), kind, args, params))
        return len(instrs) - 1

    def signal_of(node: Op) -> int:
        if id(node) not in full:
            args = tuple(signal_of(a) for a in node.args)
            full[id(node)] = emit(node.kind, args, node.arg)
        return full[id(node)]

    def value_at_zero(node: Op) -> int:
        if id(node) in first:
            return first[id(node)]
        if node.kind == "const":
            out = signal_of(node)
        elif node.kind in ir.POINTWISE:
            out = emit(node.kind, tuple(value_at_zero(a) for a in node.args), node.arg)
        elif node.kind in ("winmin", "winmax"):
            out = head(node.kind[3:], node.args[0], float(node.arg[0]))
        else:
            out = emit("first", (signal_of(node),), ())
        first[id(node)] = out
        return out

    def value_at_last(node: Op) -> int:
        """x(T - 1), sliced from x's whole signal (which its reduction computes anyway)."""
        if id(node) not in lasts:
            lasts[id(node)] = emit("last", (signal_of(node),), ())
        return lasts[id(node)]

    def head(kind: str, node: Op, w: float) -> int:
        """min or max (`kind`) of `node` over t in [0, min(w, T - 1)] (never empty)."""
        key = (id(node), kind, w)
        if key in heads:
            return heads[key]
        other = "max" if kind == "min" else "min"
        a = node.args
        consts = [x.kind == "const" for x in a]
        if not exact:
            out = emit("head" + kind, (signal_of(node),), (w,))
        elif node.kind == "const":
            out = signal_of(node)
        elif node.kind == "neg":
            out = emit("neg", (head(other, a[0], w),), ())
        elif node.kind == "sub" and consts == [True, False]:
            out = emit("sub", (signal_of(a[0]), head(other, a[1], w)), ())
        elif node.kind in ("sub", "add") and consts == [False, True]:
            out = emit(node.kind, (head(kind, a[0], w), signal_of(a[1])), ())
        elif node.kind == "add" and consts == [True, False]:
            out = emit("add", (signal_of(a[0]), head(kind, a[1], w)), ())
        elif node.kind == "win" + kind:
            out = head(kind, a[0], w + float(node.arg[0]))
        elif kind == "max" and node.kind == "winmin" and w == math.inf \
                and float(node.arg[0]) == math.inf:
            # max over t of min over [t, T - 1]: the suffix minimum grows with t, so the
            # largest is the last, x(T - 1); the min of x brings in any NaN the definition
            # reads (it is NaN exactly when some x(t) is, and otherwise <= x(T - 1)).
            low = head("min", a[0], math.inf)
            out = emit("max", (value_at_last(a[0]), low), ())
        elif kind == "min" and node.kind == "winmax" and w == math.inf \
                and float(node.arg[0]) == math.inf:
            high = head("max", a[0], math.inf)
            out = emit("min", (value_at_last(a[0]), high), ())
        else:
            out = emit("head" + kind, (signal_of(node),), (w,))
        heads[key] = out
        return out

    result = value_at_zero(root) if at_zero else signal_of(root)
    return Plan(tuple(instrs), result, at_zero)


def reduction_levels(plan: Plan) -> dict[int, str] | None:
    """Each instruction's level when `plan` is a t = 0 plan of pointwise work under time-prefix
    reductions (the plans of box and reach specs), else None.

    Levels: `C` a constant, `T` a value at every step, `B` a value per trace (a `headmin`,
    `headmax`, `first` or `last` of a `T` value, or pointwise work on such values). The plan
    fits when every instruction is one of those, no op mixes `T` and `B` operands, and the
    result is `B`. The compiled t = 0 paths (`stlc.backends.numba_backend`,
    `stlc.backends.torch_reverse`) take exactly these plans.
    """
    if not plan.at_zero:
        return None
    level: dict[int, str] = {}
    for ins in plan.instrs:
        if ins.kind == "const":
            level[ins.dest] = "C"
        elif ins.kind == "signal":
            level[ins.dest] = "T"
        elif ins.kind in ir.POINTWISE:
            levels = {level[a] for a in ins.args} - {"C"}
            if len(levels) != 1:
                return None  # constants only (a NaN lowering kept), or T and B mixed
            level[ins.dest] = levels.pop()
        elif ins.kind in ("headmin", "headmax", "first", "last"):
            w = float(ins.params[0]) if ins.params else math.inf
            if level[ins.args[0]] != "T" or not (math.isinf(w) or w == int(w) >= 0):
                return None
            level[ins.dest] = "B"
        else:
            return None  # windows over whole signals, until, shift, rev
    return level if level.get(plan.result) == "B" else None


_FLOAT = re.compile(r"-?(\d+\.\d*|\d+)(e[-+]?\d+)?\Z")
_MODULES = {"numpy": ("numpy_backend.py", "NumpyOps"), "torch": ("torch_backend.py", "TorchOps")}


class CodegenError(AssertionError):
    """Something unvalidated was about to reach generated code: a bug upstream, refused."""


def _name(name: object) -> str:
    """A signal or spec name as a string literal, after checking it is a plain identifier."""
    if not isinstance(name, str) or not IDENTIFIER.match(name) or not name.isascii():
        raise CodegenError(f"refusing to emit a name that is not an identifier: {name!r}")
    return repr(name)


def _number(value: object) -> str:
    """A float or int literal; infinities as `math.inf`, NaN (`x < 0 / 0`) as `math.nan`."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CodegenError(f"refusing to emit a non-number: {value!r}")
    if isinstance(value, int):
        return str(int(value))
    if math.isnan(value):
        return "math.nan"
    if math.isinf(value):
        return "math.inf" if value > 0 else "-math.inf"
    text = repr(float(value))
    if not _FLOAT.match(text):
        raise CodegenError(f"unexpected float repr {text!r}")
    return text


def _section(filename: str, marker: str) -> str:
    text = resources.files("stlc.backends").joinpath(filename).read_text(encoding="utf-8")
    begin, end = f"# codegen: begin {marker}\n", f"# codegen: end {marker}"
    return text[text.index(begin) + len(begin): text.index(end)].strip("\n")


def _render(plan: Plan, name: str, doc: str) -> list[str]:
    lines = [f"def {name}(trace: Any) -> Any:", f'    """{doc}"""',
             "    column, ref = trace_columns(OPS, trace, SIGNALS, READS)"]
    consts: dict[int, str] = {}

    def arg(index: int, temporal: bool) -> str:
        if index in consts:
            return f"OPS.full(ref, {consts[index]})" if temporal else consts[index]
        return f"v{index}"

    for ins in plan.instrs:
        temporal = ins.kind not in ir.POINTWISE
        args = [arg(a, temporal) for a in ins.args]
        params = [_number(p) for p in ins.params if not isinstance(p, str)]
        if ins.kind == "const":
            consts[ins.dest] = _number(ins.params[0])
            continue
        if ins.kind == "signal":
            expr = f"column({_number(ins.params[0])}, {_name(ins.params[1])})"
        elif ins.kind in ir.POINTWISE:
            expr = f"OPS.{ins.kind}({', '.join(args)})"
        elif ins.kind == "first":
            expr = f"{args[0]}[..., 0]"
        elif ins.kind == "last":
            expr = f"{args[0]}[..., -1]"
        elif ins.kind in ("headmin", "headmax"):
            expr = f"head(OPS, {args[0]}, {params[0]}, {ins.kind[4:]!r})"
        elif ins.kind in ("winmin", "winmax", "until", "shift", "rev"):
            expr = f"{ins.kind}(OPS, {', '.join(args + params)})"
        else:
            raise CodegenError(f"unknown instruction {ins.kind!r}")
        lines.append(f"    v{ins.dest} = {expr}")
    if plan.result in consts:  # a formula that reads no signal
        full = f"OPS.full(ref, {consts[plan.result]})"
        lines.append(f"    return {full}[..., 0]" if plan.at_zero else f"    return {full}")
    else:
        lines.append(f"    return v{plan.result}")
    return lines


def kernel_functions(root: Op, *, exact: bool = True) -> str:
    """`robustness(trace)` and `robustness_signal(trace)` computing `root`, as Python source.

    They use the names `OPS` (an op table), `SIGNALS`, `READS`, `math` and the window
    primitives (`stlc.backends.window.PRIMITIVES`), which the caller provides.
    """
    return "\n\n\n".join([
        "\n".join(_render(schedule(root, at_zero=True, exact=exact), "robustness",
                          "Robustness at t = 0, shape (...).")),
        "\n".join(_render(schedule(root, at_zero=False), "robustness_signal",
                          "Robustness at every step, shape (..., T).")),
    ]) + "\n"


def generate(spec: Spec, backend: Backend = "numpy", *, smooth: float | None = None) -> str:
    """The source of a standalone module computing `spec`'s robustness with `backend`."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}")
    if smooth is not None and not (isinstance(smooth, int | float) and 0 < smooth < math.inf):
        raise ValueError(f"smooth must be a positive temperature or None, not {smooth!r}")
    root = lower_spec(spec)
    names = spec.schema.names
    # Every name is checked before any text is built: the IR listing below shows them too.
    spec_name, schema_name = (_name(n)[1:-1] for n in (spec.name, spec.schema.name))
    for n in names:
        _name(n)
    reads = sorted({(int(n.arg[0]), str(n.arg[1])) for n in ir.nodes(root) if n.kind == "signal"})
    filename, ops_class = _MODULES[backend]
    listing = "\n".join(f"    {line}" for line in ir.render(root).splitlines())
    smooth_text = "None" if smooth is None else _number(float(smooth))
    notes = ["float32/float64 are kept"]
    if backend == "torch":
        notes.append("tensors stay on their device and are differentiable")
    if smooth is not None:
        notes.append(f"min/max are log-sum-exp soft versions at temperature {smooth_text}, an "
                     "approximation")
    header = "\n".join([
        f'"""Robustness of spec `{spec_name}` (schema `{schema_name}`), generated by '
        "`stlc compile`.",
        "",
        f"Depends only on the standard library and {backend}. Semantics: stlc's "
        "docs/semantics.md.",
        "",
        "    robustness(trace)         robustness at t = 0, shape (...)",
        "    robustness_signal(trace)  robustness at every step, shape (..., T)",
        "",
        f"`trace` is an array (..., T, {len(names)}) whose last axis is SIGNALS in order, or a "
        "mapping",
        "name -> (..., T); " + "; ".join(notes) + ".",
        "",
        "The robustness IR this module computes:",
        "",
        listing,
        '"""',
        "",
        "from __future__ import annotations",
    ])
    parts = [
        header,
        _section(filename, "ops"),
        _section("window.py", "window"),
        "\n".join([
            f"SPEC = {_name(spec.name)}",
            f"SIGNALS = ({''.join(_name(n) + ', ' for n in names)})",
            "READS = (" + "".join(f"({_number(i)}, {_name(n)}), " for i, n in reads) + ")",
            f"SMOOTH = {smooth_text}",
            f"OPS = {ops_class}(SMOOTH)",
        ]),
        kernel_functions(root, exact=smooth is None).rstrip("\n"),
    ]
    return "\n\n\n".join(parts) + "\n"
