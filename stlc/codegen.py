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
from importlib import resources

from stlc import ir
from stlc.kernel import BACKENDS, Backend, Plan, schedule
from stlc.lower import lower_spec
from stlc.program import Spec
from stlc.schema import IDENTIFIER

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
    """A float or int literal; infinities as `math.inf`, NaN refused."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CodegenError(f"refusing to emit a non-number: {value!r}")
    if isinstance(value, int):
        return str(int(value))
    if math.isnan(value):
        raise CodegenError("refusing to emit NaN")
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
        "\n".join(_render(schedule(root, at_zero=True), "robustness",
                          "Robustness at t = 0, shape (...).")),
        "\n".join(_render(schedule(root, at_zero=False), "robustness_signal",
                          "Robustness at every step, shape (..., T).")),
    ]
    return "\n\n\n".join(parts) + "\n"
