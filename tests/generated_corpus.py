"""Every piece of code stlc generates, for a fixed corpus of specs, as one text per spec.

What goes in: nothing (the corpus is the shipped specs plus formulas drawn by a seeded
generator over every operator and interval shape). What comes out: `snapshot(text)` -> the
text of everything generated for that spec: the lowered IR, both plans, the kernel functions, the
module `stlc compile` writes for numpy and torch (exact and smooth; by sha256 for the drawn
formulas), the numba loops (t = 0,
whole signal, staged; by trace and by column), torch's hand-written backward, and the sources
the scalar monitor compiles while a stream runs.

`tests/test_generated_golden.py` holds these against `tests/golden_generated/`; a refactor
that changes one byte of generated code fails there. Regenerate (after a change that is
meant to alter generated code, reviewed in the diff) with

    python tests/generated_corpus.py --write
"""

from __future__ import annotations

import hashlib
import random
import sys
from pathlib import Path
from typing import Any

import numpy as np

import stlc
from stlc import monitor_scalar
from stlc.codegen import generate, kernel_functions
from stlc.lower import lower_spec
from stlc.plan import reduction_levels, remap_columns, schedule

GOLDEN = Path(__file__).parent / "golden_generated"
HEADER = "signal x: float\nsignal y: float\nsignal z: float\nsignal b: bool\n"
SEED = 20261225
COUNT = 80

_UNARY = ("always", "eventually", "historically", "once", "G", "F", "H", "O")
_BINARY = ("until", "release", "since", "U", "R", "S")


def _interval(rng: random.Random) -> str:
    match rng.randrange(5):
        case 0:
            return ""
        case 1:
            lo = rng.randrange(4)
            return f"[{lo}, {lo + rng.randrange(6)}]"
        case 2:
            return f"[{rng.randrange(4)}, inf]"
        case 3:
            lo = rng.randrange(20, 30)
            return f"[{lo}, {lo + rng.randrange(10)}]"
    return f"[{rng.randrange(3)}, {rng.randrange(3, 8)}]"


def _expr(rng: random.Random, depth: int) -> str:
    if depth == 0 or rng.random() < 0.4:
        return rng.choice(["x", "y", "z", "0.5", "2", "-1"])
    match rng.randrange(5):
        case 0:
            return f"abs({_expr(rng, depth - 1)})"
        case 1:
            return f"({_expr(rng, depth - 1)} {rng.choice('+-*')} {_expr(rng, depth - 1)})"
        case 2:
            return f"({_expr(rng, depth - 1)} / {rng.choice(['2', '-4', '0.5'])})"
        case 3:
            return f"{rng.choice(['min', 'max'])}({_expr(rng, depth - 1)}, {_expr(rng, depth - 1)})"
    return f"-{_expr(rng, depth - 1)}"


def _formula(rng: random.Random, depth: int) -> str:
    if depth == 0 or rng.random() < 0.25:
        if rng.random() < 0.15:
            return rng.choice(["b", "true", "false"])
        return f"{_expr(rng, 2)} {rng.choice(['<', '<=', '>', '>='])} {_expr(rng, 2)}"
    match rng.randrange(8):
        case 0 | 1:
            return f"{rng.choice(_UNARY)}{_interval(rng)} ({_formula(rng, depth - 1)})"
        case 2:
            return (f"({_formula(rng, depth - 1)}) {rng.choice(_BINARY)}{_interval(rng)} "
                    f"({_formula(rng, depth - 1)})")
        case 3:
            op = rng.choice(["and", "or"])
            return f"({_formula(rng, depth - 1)}) {op} ({_formula(rng, depth - 1)})"
        case 4:
            op = rng.choice(["->", "<->"])
            return f"({_formula(rng, depth - 1)}) {op} ({_formula(rng, depth - 1)})"
        case 5:
            return f"not ({_formula(rng, depth - 1)})"
        case 6:
            return f"next ({_formula(rng, depth - 1)})"
    outer, inner = rng.choice(_UNARY), rng.choice(_UNARY)
    return f"{outer}{_interval(rng)} {inner}{_interval(rng)} ({_formula(rng, depth - 1)})"


def corpus() -> dict[str, str]:
    """name -> `.stl` text with one spec, `s`: the shipped specs, then the drawn formulas."""
    texts: dict[str, str] = {}
    shipped = Path(__file__).parent.parent / "specs"
    for path in sorted(shipped.glob("*.stl")):
        program = stlc.load(path)
        for name in program.specs:
            texts[f"{path.stem}-{name}"] = f"{path}::{name}"
    rng = random.Random(SEED)
    for i in range(COUNT):
        texts[f"drawn-{i:03d}"] = HEADER + f"spec s = {_formula(rng, 3)}\n"
    return texts


def _spec(entry: str) -> Any:
    if "::" in entry:
        path, name = entry.split("::")
        return stlc.load(Path(path)).specs[name]
    return stlc.check(stlc.parse(entry)).specs["s"]


def _digest(text: str) -> str:
    return "sha256 " + hashlib.sha256(text.encode()).hexdigest()


def _source(made: Any) -> str:
    if made is None:
        return "None"
    if isinstance(made, tuple):
        return str(made[0]) + "\n# consts " + repr(made[1])
    return str(made.source)


def _numba_sections(value_plan: Any, signal_plan: Any, n: int) -> list[tuple[str, str]]:
    from stlc.backends.numba_backend import fused_source
    from stlc.backends.numba_signal import signal_source
    from stlc.backends.numba_staged import staged_source

    out = []
    for label, make, plan in (("numba fused", fused_source, value_plan),
                              ("numba signal", signal_source, signal_plan),
                              ("numba staged", staged_source, signal_plan)):
        out.append((label, _source(make(plan, n))))
        out.append((label + " by column", _source(make(remap_columns(plan), n, by_column=True))))
    return out


def _backward_sections(value_plan: Any, n: int) -> list[tuple[str, str]]:
    if reduction_levels(value_plan) is None:
        return [("torch backward", "None")]
    from stlc.backends.torch_reverse import ReverseValue, backward_source

    rv = ReverseValue(value_plan, n, None)
    return [("torch backward", backward_source(rv)),
            ("torch backward scalar", backward_source(rv, scalar=True))]


def _monitor_sections(spec: Any) -> list[tuple[str, str]]:
    seen: list[str] = []
    original = monitor_scalar._compiled

    def record(source: str) -> Any:
        if source not in seen:
            seen.append(source)
        return original(source)

    monitor_scalar._compiled = record  # type: ignore[assignment]
    try:
        mon = stlc.compile(spec).monitor()
        rng = np.random.default_rng(0)
        for _ in range(40):
            mon.push(rng.normal(size=(1, len(spec.schema.names))))
        mon.close()
    except Exception as exc:  # a spec the monitor refuses: the refusal is the snapshot
        seen.append(f"refused: {type(exc).__name__}: {exc}")
    finally:
        monitor_scalar._compiled = original  # type: ignore[assignment]
    return [(f"monitor scalar {i}", s) for i, s in enumerate(seen)]


def snapshot(entry: str) -> str:
    spec = _spec(entry)
    n = len(spec.schema.names)
    root = lower_spec(spec)
    value_plan = schedule(root, at_zero=True, exact=True)
    signal_plan = schedule(root, at_zero=False)
    sections: list[tuple[str, str]] = [
        ("ir", repr(root)),
        ("value plan", repr(value_plan)),
        ("smooth value plan", repr(schedule(root, at_zero=True, exact=False))),
        ("signal plan", repr(signal_plan)),
        ("kernel functions", kernel_functions(value_plan, signal_plan)),
    ]
    for label, backend, smooth in (("numpy module", "numpy", None), ("torch module", "torch", None),
                                   ("torch smooth module", "torch", 0.5)):
        module = generate(spec, backend, smooth=smooth)
        # the op-table section is the same in every module: in full for the shipped specs,
        # by digest for the drawn ones (the kernel functions above are in full for all)
        sections.append((label, module if "::" in entry else _digest(module)))
    sections += _numba_sections(value_plan, signal_plan, n)
    sections += _backward_sections(value_plan, n)
    sections += _monitor_sections(spec)
    head = entry if "::" in entry else entry.splitlines()[-1]
    return f"# {head}\n" + "".join(f"\n## {label}\n{text}\n" for label, text in sections)


def main(argv: list[str]) -> int:
    if argv != ["--write"]:
        print(__doc__)
        return 2
    GOLDEN.mkdir(exist_ok=True)
    for name, entry in corpus().items():
        text = snapshot(entry).replace(str(Path(__file__).parent.parent) + "/", "")
        (GOLDEN / f"{name}.txt").write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
