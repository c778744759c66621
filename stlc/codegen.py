"""Code generation: a spec as a standalone, readable Python module (`stlc compile`).

What goes in: a checked `Spec`, a backend ("numpy" or "torch") and an optional smooth
temperature.
What comes out: the text of a module that imports only the standard library and numpy (or
torch), defining `robustness(trace)` (shape `(...)`) and `robustness_signal(trace)`
(`(..., T)`) with the same contract and the same results as `stlc.compile(spec, backend)`.

The module is the backend's op table and the shared window primitives, copied verbatim from
`stlc/backends/` (the text between their `codegen:` markers; which backends have such a table:
`stlc.backends.STANDALONE`), followed by the spec's two plans (`stlc.plan.schedule`) rendered
one instruction a line (`kernel_functions`, which `stlc.compile` runs in-process too). Nothing
from the spec reaches the text except through `_name` (identifiers, checked again here, always
inside a string literal) and `stlc.backends.scalar.literal` (the repr of a float or int,
checked to be one): a spec cannot inject code.
"""

from __future__ import annotations

from importlib import resources
from typing import TypeAlias

from stlc import backends, ir
from stlc.backends.scalar import CodegenError, literal
from stlc.backends.window import CODE_FOR_OP
from stlc.lower import lower_spec
from stlc.plan import Plan, reads, schedule
from stlc.program import Spec
from stlc.schema import IDENTIFIER

Backend: TypeAlias = backends.StandaloneName
BACKENDS: tuple[str, ...] = backends.STANDALONE
"""The backends `stlc compile` writes modules for (`stlc.backends.TABLE`, `standalone`)."""

__all__ = ["BACKENDS", "Backend", "CodegenError", "generate", "kernel_functions"]


def _name(name: object) -> str:
    """A signal or spec name as a string literal, after checking it is a plain identifier."""
    if not isinstance(name, str) or not IDENTIFIER.match(name) or not name.isascii():
        raise CodegenError(f"refusing to emit a name that is not an identifier: {name!r}")
    return repr(name)


def _section(module: str, marker: str) -> str:
    """The text between `# codegen: begin MARKER` and `# codegen: end MARKER` in `module`."""
    package, _, leaf = module.rpartition(".")
    text = resources.files(package).joinpath(leaf + ".py").read_text(encoding="utf-8")
    begin, end = f"# codegen: begin {marker}\n", f"# codegen: end {marker}"
    return text[text.index(begin) + len(begin): text.index(end)].strip("\n")


def _param(value: object) -> str:
    """A plan parameter as source: a name as its checked string literal, else a number."""
    return _name(value) if isinstance(value, str) else literal(value)


def _render(plan: Plan, name: str, doc: str) -> list[str]:
    """`plan` as the body of function `name`, one line an instruction, from the op table's
    array column (`stlc.backends.window.CODE_FOR_OP`)."""
    lines = [f"def {name}(trace: Any) -> Any:", f'    """{doc}"""',
             "    column, ref = trace_columns(OPS, trace, SIGNALS, READS)"]
    consts: dict[int, str] = {}

    def arg(index: int, temporal: bool) -> str:
        if index in consts:
            return f"OPS.full(ref, {consts[index]})" if temporal else consts[index]
        return f"v{index}"

    for ins in plan.instrs:
        code = CODE_FOR_OP.get(ins.kind)
        if code is None:
            raise CodegenError(f"unknown instruction {ins.kind!r}")
        args = [arg(a, ins.kind not in ir.POINTWISE) for a in ins.args]
        numbers = [literal(p) for p in ins.params if not isinstance(p, str)]
        expr = code.format(args=", ".join(args), params=", ".join(numbers), a=args,
                           p=[_param(p) for p in ins.params])
        if ins.kind == "const":
            consts[ins.dest] = expr
            continue
        lines.append(f"    v{ins.dest} = {expr}")
    if plan.result in consts:  # a formula that reads no signal
        full = f"OPS.full(ref, {consts[plan.result]})"
        lines.append(f"    return {full}[..., 0]" if plan.at_zero else f"    return {full}")
    else:
        lines.append(f"    return v{plan.result}")
    return lines


def kernel_functions(value: Plan, signal: Plan) -> str:
    """`robustness(trace)` computing the t = 0 plan `value` and `robustness_signal(trace)`
    computing the whole-signal plan `signal`, as Python source.

    They use the names `OPS` (an op table), `SIGNALS`, `READS`, `math` and the window
    primitives (`stlc.backends.window.PRIMITIVES`), which the caller provides.
    """
    return "\n\n\n".join([
        "\n".join(_render(value, "robustness", "Robustness at t = 0, shape (...).")),
        "\n".join(_render(signal, "robustness_signal",
                          "Robustness at every step, shape (..., T).")),
    ]) + "\n"


def generate(spec: Spec, backend: Backend = "numpy", *, smooth: float | None = None) -> str:
    """The source of a standalone module computing `spec`'s robustness with `backend`."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}")
    backends.check_smooth(smooth)
    info = backends.get(backend)
    root = lower_spec(spec)
    names = spec.schema.names
    # Every name is checked before any text is built: the IR listing below shows them too.
    spec_name, schema_name = (_name(n)[1:-1] for n in (spec.name, spec.schema.name))
    for n in names:
        _name(n)
    columns = reads(root)
    module, _, ops_class = info.ops.partition(":")
    listing = "\n".join(f"    {line}" for line in ir.render(root).splitlines())
    smooth_text = "None" if smooth is None else literal(float(smooth))
    notes = ["float32/float64 are kept", *info.notes]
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
        _section(module, "ops"),
        _section("stlc.backends.window", "window"),
        "\n".join([
            f"SPEC = {_name(spec.name)}",
            f"SIGNALS = ({''.join(_name(n) + ', ' for n in names)})",
            "READS = (" + "".join(f"({literal(i)}, {_name(n)}), " for i, n in columns) + ")",
            f"SMOOTH = {smooth_text}",
            f"OPS = {ops_class}(SMOOTH)",
        ]),
        kernel_functions(schedule(root, at_zero=True, exact=smooth is None),
                         schedule(root, at_zero=False)).rstrip("\n"),
    ]
    return "\n\n\n".join(parts) + "\n"
