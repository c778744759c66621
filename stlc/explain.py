"""Why a spec has the robustness it has: the chain of operators down to the predicate that set it.

What goes in: a checked `Spec`, one trace (an array `(T, S)` in schema order, or a mapping
`name -> (T,)`, as `Kernel.signal` takes), and the step `at` to explain (default 0).
What comes out: an `Explanation` (`Kernel.explain` is the entry point): the robustness ρ of the
spec at step `at`, and the `Link`s from the spec's top formula down to the predicate (or bool
signal, or constant) whose value at one step *is* ρ, up to the sign flips of the `not`s on the
way; `render_text` / `to_json` print it for people and for tools.

How: every sub-formula on the way is compiled on its own (`stlc.compile`, numpy), so each
value is the kernel's own, bit for bit: min and max select one of their arguments, so the
argument, or the window step, that attains a node's value is found by equality. At each node:

* `and` / `or`: the side attaining the min / max; `implies` is `max(-a, b)` and `iff` the min
  of both implications, as in docs/semantics.md, so they may go down through a negation;
* a unary temporal operator with a window: the step of the (clipped) window, ahead or behind
  (its row's direction), attaining the min / max (its row's lattice); `next`: the next step;
* a binary temporal operator: the witness step t' attaining the outer max (min), then either
  the right operand at t' or the left operand at the step of [t, t'-1] ([t'+1, t] looking
  back) attaining the inner min (max);
* `not`: the operand at the same step, with the sign flipped.

When several candidates attain the value, the first (the left side, the earliest step) is
followed and the others are listed as `ties`. The chain stops early, with a reason, where no
single predicate set the value: an empty window (a window past the trace's end is +inf for a
min, -inf for a max), `next` at the last step, or NaN (followed down to the sample or the
arithmetic that made it when the definition reads it).

    >>> import numpy as np, stlc
    >>> program = stlc.check(stlc.parse("signal x: float\\nspec low = always (x < 1)"))
    >>> e = stlc.compile(program.spec("low")).explain({"x": np.array([0.5, 1.25, 0.75])})
    >>> e.robustness, e.leaf.step, e.end
    (-0.25, 1, 'predicate')
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Literal, TypeAlias

import numpy as np

from stlc import ast
from stlc.diagnostics import Diagnostic, printable, render_text
from stlc.fmt import format_node
from stlc.program import Spec

__all__ = ["Candidate", "End", "Explanation", "Link", "Reading", "explain", "json_value",
           "render_text_explanation", "to_json"]

End: TypeAlias = Literal["predicate", "signal", "constant", "empty window", "no next step",
                         "nan", "unattributed"]
"""Why a chain stops: at a predicate, a bool signal or `true`/`false` (a complete chain), or
early: a window with no step in the trace, `next` at the last step, a NaN, or (a kernel NaN
the definition does not read) a value no argument attains."""

MAX_TIES = 10
"""How many tied candidates an explanation keeps per link (it counts all of them)."""


@dataclass(frozen=True, slots=True)
class Candidate:
    """A sub-formula at a step, one of the values an operator chose between."""

    node: ast.Node
    step: int
    negated: bool = False
    """True when the operator reads the negation of `node` (`implies`' antecedent, `iff`)."""


@dataclass(frozen=True, slots=True)
class Link:
    """One operator of the chain: `node`'s robustness is `value` at `step`."""

    node: ast.Node
    step: int
    value: float
    sign: int
    """+1 or -1: `value * sign` is the explanation's robustness (the `not`s above flip it)."""
    why: str = ""
    """How the next link was chosen, e.g. "the minimum over steps 0..99, at step 37"; empty on
    the last link."""
    ties: tuple[Candidate, ...] = ()
    """Other candidates attaining the same value (at most `MAX_TIES`); the next link is the
    first candidate, and is not among them."""
    tied: int = 0
    """How many other candidates attain the value (all of them, not only those in `ties`)."""

    @property
    def span(self) -> ast.Span:
        return self.node.span


@dataclass(frozen=True, slots=True)
class Reading:
    """A signal the last link reads, at the last link's step."""

    name: str
    value: float
    unit: str = ""
    type: str = "float"


@dataclass(frozen=True, slots=True)
class Explanation:
    """Why `spec` has robustness `robustness` at step `at` of a `steps`-step trace."""

    spec: Spec
    at: int
    steps: int
    robustness: float
    chain: tuple[Link, ...]
    """From the spec's top formula (first) down to where the value was set (last)."""
    end: End
    reason: str
    """The last link in words: "predicate", or why the chain stops there."""
    readings: tuple[Reading, ...] = ()
    """The signals the last link reads, at its step (for a predicate or a bool signal)."""

    @property
    def leaf(self) -> Link:
        return self.chain[-1]

    @property
    def complete(self) -> bool:
        """True when the chain ends at a predicate, a bool signal or a constant."""
        return self.end in ("predicate", "signal", "constant")


# --------------------------------------------------------------------------------------------
# Walking down
# --------------------------------------------------------------------------------------------

Signals: TypeAlias = Callable[[ast.Node], np.ndarray]


def explain(spec: Spec, trace: Any, at: int = 0, *,
            compile_signal: Callable[[Spec], Callable[[Any], Any]]) -> Explanation:
    """Explain `spec`'s robustness on one `trace` at step `at` (see the module docstring).

    `compile_signal(sub_spec)` is the robustness signal function of a sub-formula's spec:
    `Kernel.explain` passes the numpy kernel's `signal` (this module sits below `stlc.kernel`
    and does not import it). Raises `ValueError` for a batched trace or a step outside 0..T-1.
    """
    columns = _columns(spec, trace)
    cache: dict[int, tuple[ast.Node, np.ndarray]] = {}

    def signal(node: ast.Node) -> np.ndarray:
        hit = cache.get(id(node))
        if hit is None:
            with np.errstate(all="ignore"):  # 0 / 0 in a spec is NaN, as documented
                values = np.asarray(compile_signal(Spec(spec.name, node, spec.schema))(columns))
            hit = cache[id(node)] = (node, values)  # the node is kept so its id stays its own
        return hit[1]

    top = signal(spec.formula)
    steps = int(top.shape[-1])
    if not 0 <= at < steps:
        raise ValueError(f"step {at} is outside the trace (steps 0..{steps - 1})")
    robustness = float(top[at])
    chain: list[Link] = []
    node, step, sign = spec.formula, at, 1
    while True:
        value = float(signal(node)[step])
        found = _down(node, step, value, steps, signal)
        if isinstance(found, _Stop):
            chain.append(Link(node, step, value, sign))
            readings = _readings(spec, node, step, columns)
            reason = found.reason or found.end
            if found.end == "nan" and not found.reason:
                reason = _nan_source(readings, step)
            return Explanation(spec, at, steps, robustness, tuple(chain), found.end, reason,
                               readings)
        first, *others = found.candidates
        chain.append(Link(node, step, value, sign, found.why, tuple(others[:MAX_TIES]),
                          max(len(others), found.total - 1)))
        node, step = first.node, first.step
        sign = -sign if first.negated else sign


@dataclass(frozen=True, slots=True)
class _Stop:
    end: End
    reason: str = ""


@dataclass(frozen=True, slots=True)
class _Go:
    candidates: tuple[Candidate, ...]
    why: str
    total: int = 0
    """How many candidates attain the value, when more than `candidates` holds."""


def _attains(values: np.ndarray, target: float) -> np.ndarray:
    """Where `values` equals `target` (where it is NaN, for a NaN target)."""
    return np.asarray(np.isnan(values) if math.isnan(target) else values == target)


def _down(node: ast.Node, t: int, value: float, steps: int, signal: Signals) -> _Go | _Stop:
    """The candidates attaining `node`'s `value` at step `t`, or why there are none."""
    last = steps - 1
    match node:
        case ast.Compare():
            return _Stop("nan" if math.isnan(value) else "predicate")
        case ast.Name():
            return _Stop("nan" if math.isnan(value) else "signal")
        case ast.BoolConst():
            return _Stop("constant")
        case ast.Not(operand=o):
            return _Go((Candidate(o, t, negated=True),), "negated")
        case ast.And(left=a, right=b) | ast.Or(left=a, right=b):
            word = "smaller" if isinstance(node, ast.And) else "larger"
            return _pick_sides(node, value, ((a, t, False, "left"), (b, t, False, "right")),
                               signal, f"the {{}} side is the {word}")
        case ast.Implies(left=a, right=b):
            return _pick_sides(node, value, ((a, t, True, "left"), (b, t, False, "right")),
                               signal, "max(not left, right): {}")
        case ast.Iff(left=a, right=b):
            return _iff(node, a, b, t, value, signal)
        case ast.Temporal(op=op, operand=o) if op.interval == "none":  # one step later
            if t + 1 > last:
                return _Stop("no next step", f"`{op.keyword}` at the last step ({last}) is -inf")
            return _Go((Candidate(o, t + 1),), f"the next step, {t + 1}")
        case ast.Temporal(op=op, interval=i, operand=o):
            lo, hi = _bounds(i)
            first, stop = (max(t - hi, 0), t - lo) if op.direction == "past" else \
                (t + lo, min(t + hi, last))
            return _window(node, o, first, stop, value, signal, op.lattice == "min", t, steps)
        case ast.BinaryTemporal(op=op, interval=i, left=a, right=b):
            lo, hi = _bounds(i)
            past = op.direction == "past"
            first, stop = (max(t - hi, 0), t - lo) if past else (t + lo, min(t + hi, last))
            return _witness(node, a, b, t, first, stop, value, signal, past=past, steps=steps)
    raise AssertionError(f"{type(node).__name__} is not a formula")


def _bounds(interval: ast.Interval | None) -> tuple[int, int]:
    """An interval's bounds in steps; an unbounded `hi` as a number past any trace."""
    if interval is None:
        return 0, 2**62
    hi = 2**62 if math.isinf(interval.hi) else int(interval.hi)
    return int(interval.lo), hi


def _pick_sides(node: ast.Node, value: float,
                sides: tuple[tuple[ast.Node, int, bool, str], ...], signal: Signals,
                why: str) -> _Go | _Stop:
    found: list[tuple[Candidate, str]] = []
    for child, t, negated, side in sides:
        v = float(signal(child)[t])
        v = -v if negated else v
        if _attains(np.array([v]), value)[0]:
            found.append((Candidate(child, t, negated), side))
    if not found:
        return _unattributed(value)
    if len(found) > 1:
        text = "both sides tie" if not math.isnan(value) else "NaN on both sides"
    elif math.isnan(value):
        text = f"NaN from the {found[0][1]} side"
    else:
        text = why.format(found[0][1])
    return _Go(_distinct(c for c, _ in found), text)


def _distinct(candidates: Iterable[Candidate]) -> tuple[Candidate, ...]:
    """Each candidate once: `a and a` built from one node has one candidate, not two."""
    seen: dict[tuple[int, int, bool], Candidate] = {}
    for c in candidates:
        seen.setdefault((id(c.node), c.step, c.negated), c)
    return tuple(seen.values())


def _iff(node: ast.Node, a: ast.Node, b: ast.Node, t: int, value: float,
         signal: Signals) -> _Go | _Stop:
    x, y = float(signal(a)[t]), float(signal(b)[t])
    halves = (("left implies right", ((a, True, -x), (b, False, y))),
              ("right implies left", ((b, True, -y), (a, False, x))))
    found: list[tuple[Candidate, str]] = []
    for half, terms in halves:
        for child, negated, v in terms:
            if _attains(np.array([v]), value)[0]:
                name = ("not " if negated else "") + ("left" if child is a else "right")
                found.append((Candidate(child, t, negated), f"{half}, through {name}"))
    if not found:
        return _unattributed(value)
    text = found[0][1] if len(found) == 1 else f"{found[0][1]} (tied)"
    return _Go(_distinct(c for c, _ in found), ("NaN: " if math.isnan(value) else "") + text)


def _window(node: ast.Node, operand: ast.Node, first: int, stop: int, value: float,
            signal: Signals, is_min: bool, t: int, steps: int) -> _Go | _Stop:
    word = "minimum" if is_min else "maximum"
    if first > stop:
        return _empty(node, t, steps, is_min)
    values = signal(operand)[first:stop + 1]
    where = np.flatnonzero(_attains(values, value)) + first
    if where.size == 0:
        return _unattributed(value)
    what = "NaN" if math.isnan(value) else f"the {word}"
    return _Go(tuple(Candidate(operand, int(s)) for s in where[:MAX_TIES + 1]),
               f"{what} over steps {first}..{stop}, at step {where[0]}", int(where.size))


def _witness(node: ast.BinaryTemporal, f: ast.Node, g: ast.Node, t: int,
             first: int, stop: int, value: float, signal: Signals, *, past: bool,
             steps: int) -> _Go | _Stop:
    """An operator whose lattice is max (max over witnesses t' of min(g(t'), min of f between t
    and t')), or min, the dual (min over t' of max(g(t'), max of f before t'))."""
    is_min = node.op.lattice == "min"  # the outer min of inner maxima
    if first > stop:
        return _empty(node, t, steps, is_min)
    fs, gs = signal(f), signal(g)
    inner = np.maximum if is_min else np.minimum
    idle = -math.inf if is_min else math.inf  # the inner reduction over no steps
    # between[k]: the inner reduction of f over the steps between t and witness first + k
    if past:  # t'' in [t' + 1, t]
        run = inner.accumulate(fs[first + 1:t + 1][::-1])[::-1] if t > first else fs[:0]
        between = np.concatenate([run, [idle]])[:stop - first + 1]
    else:  # t'' in [t, t' - 1]
        run = inner.accumulate(fs[t:stop])
        between = np.concatenate([[idle], run])[first - t:]
    terms = (np.maximum if is_min else np.minimum)(gs[first:stop + 1], between)
    witnesses = np.flatnonzero(_attains(terms, value)) + first
    if witnesses.size == 0:
        return _unattributed(value)
    found: list[Candidate] = []
    for w in (int(s) for s in witnesses):
        if _attains(gs[w:w + 1], value)[0]:
            found.append(Candidate(g, w))
        part = fs[w + 1:t + 1] if past else fs[t:w]
        found += [Candidate(f, int(u) + (w + 1 if past else t))
                  for u in np.flatnonzero(_attains(part, value))[:MAX_TIES + 1]]
        if len(found) > MAX_TIES:
            break
    chosen = _distinct(found)  # witnesses share the steps of f before them
    if not chosen:
        return _unattributed(value)
    s = int(witnesses[0])
    which = "right side" if chosen[0].node is g and chosen[0].step == s else \
        f"left side at step {chosen[0].step}"
    kind = "NaN" if math.isnan(value) else "the witness"
    return _Go(chosen, f"{kind} over steps {first}..{stop} is step {s}: the {which}")


def _empty(node: ast.Node, t: int, steps: int, is_min: bool) -> _Stop:
    value = "+inf (an empty minimum)" if is_min else "-inf (an empty maximum)"
    past = isinstance(node, ast.Temporal | ast.BinaryTemporal) and node.op.direction == "past"
    side = "before step 0" if past else f"past the last step ({steps - 1})"
    return _Stop("empty window", f"the window at step {t} lies {side}: {value}")


def _unattributed(value: float) -> _Stop:
    return _Stop("unattributed", f"no argument attains {_number(value)} (a NaN the kernel "
                                 "reads but the definition does not)")


# --------------------------------------------------------------------------------------------
# The trace and the signals a node reads
# --------------------------------------------------------------------------------------------


def _numpy(values: Any) -> np.ndarray:
    """An array on the host; a torch tensor (on any device, with a gradient or not) too."""
    if hasattr(values, "detach"):
        values = values.detach().cpu().numpy()
    return np.asarray(values)


def _columns(spec: Spec, trace: Any) -> Mapping[str, np.ndarray]:
    """One trace as `name -> (T,)` arrays, dtype kept, or `ValueError` for a batch."""
    if isinstance(trace, Mapping):
        columns = {str(k): _numpy(v) for k, v in trace.items()}
        if any(c.ndim != 1 for c in columns.values()):
            raise ValueError("explain takes one trace: each signal of shape (T,), not a batch")
        return columns
    array = _numpy(trace)
    if array.ndim != 2 or array.shape[1] != len(spec.schema.names):
        raise ValueError(f"explain takes one trace of shape (T, {len(spec.schema.names)}), "
                         f"not {array.shape}")
    return {name: array[:, i] for i, name in enumerate(spec.schema.names)}


def signal_names(node: ast.Node) -> tuple[str, ...]:
    """The signals `node` reads, in the order they first appear."""
    if isinstance(node, ast.Name):
        return (node.id,)
    seen: dict[str, None] = {}
    for child in ast.children(node):
        seen.update(dict.fromkeys(signal_names(child)))
    return tuple(seen)


def _readings(spec: Spec, node: ast.Node, step: int,
              columns: Mapping[str, np.ndarray]) -> tuple[Reading, ...]:
    if not isinstance(node, (ast.Compare, ast.Name)):
        return ()
    out = []
    for name in signal_names(node):
        if name in columns and name in spec.schema:
            sig = spec.schema[name]
            out.append(Reading(name, float(columns[name][step]), sig.unit, sig.type))
    return tuple(out)


def _nan_source(readings: tuple[Reading, ...], step: int) -> str:
    nans = [r.name for r in readings if math.isnan(r.value)]
    if nans:
        return "NaN from the sample of " + ", ".join(f"`{n}`" for n in nans) + f" at step {step}"
    return "NaN from the predicate's arithmetic (0 / 0, inf - inf, 0 * inf)"


# --------------------------------------------------------------------------------------------
# Rendering
# --------------------------------------------------------------------------------------------


def _number(value: float) -> str:
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "+inf" if value > 0 else "-inf"
    return f"{value:.4g}"


def json_value(value: float) -> float | str:
    """A value as JSON data: a number, or "+inf" / "-inf" / "nan" (JSON spells none of them)."""
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "+inf" if value > 0 else "-inf"
    return value


MAX_SHOWN = 60
"""Longest formula text shown on a chain line; longer ones keep their start and end."""


def formula_text(spec: Spec, node: ast.Node, limit: int = MAX_SHOWN) -> str:
    """What the user wrote for `node` (from the source, whitespace collapsed), else its
    canonical form; shortened to about `limit` characters."""
    span = node.span
    if spec.source is not None and span.end > span.start:
        text = " ".join(spec.source.text[span.start:span.end].split())
    else:
        text = format_node(node)
    text = printable(text)
    if len(text) > limit:
        keep = (limit - 5) // 2
        text = f"{text[:keep]} ... {text[-keep:]}"
    return text


def _reading_text(r: Reading, spec: Spec, node: ast.Node) -> str:
    if r.type == "bool":
        truth = "NaN" if math.isnan(r.value) else "true" if r.value != 0 else "false"
        return f"{r.name} = {truth}"
    text = f"{r.name} = {_number(r.value)}" + (f" {printable(r.unit)}" if r.unit else "")
    written = formula_text(spec, node, limit=10**6)
    if r.unit == "rad" and " deg" in written and math.isfinite(r.value):
        text += f" = {math.degrees(r.value):.4g} deg"
    return text


def render_text_explanation(e: Explanation, *, colour: bool = False) -> str:
    """The explanation for people: the chain, one line per operator, then the last link's
    formula in its source line with a caret (the diagnostics renderer's excerpt)."""
    spec = e.spec
    lines = [f"{spec.name}: ρ = {_number(e.robustness)} at step {e.at}"]
    width = max(len(_number(link.value)) for link in e.chain)
    for link, below in zip(e.chain, (*e.chain[1:], e.chain[-1]), strict=True):
        why = f" — {link.why}" if link.why else ""
        if link.ties:
            shown = ", ".join(f"step {c.step}" if c.node is below.node
                              else f"`{formula_text(spec, c.node, 30)}` at step {c.step}"
                              for c in link.ties[:3])
            extra = link.tied - min(3, len(link.ties))
            why += f"; tied with {shown}" + (f" and {extra} more" if extra > 0 else "")
        lines.append(f"  {_number(link.value):>{width}} at step {link.step:<4} "
                     f"`{formula_text(spec, link.node)}`{why}")
    leaf = e.leaf
    readings = ", ".join(_reading_text(r, spec, leaf.node) for r in e.readings)
    head = f"ρ = {_number(e.robustness)} at step {leaf.step}: " \
        f"`{formula_text(spec, leaf.node)}`" + (f" ({readings})" if readings else "")
    if not e.complete or leaf.sign < 0:
        notes = [] if e.complete else [e.reason]
        if leaf.sign < 0:
            notes.append(f"the formula's own robustness there is {_number(leaf.value)}, "
                         "negated by the `not`s above it")
        head += "; " + "; ".join(notes)
    lines.append(head)
    excerpt = _excerpt(e, colour)
    return "\n".join(lines) + "\n" + excerpt


def _excerpt(e: Explanation, colour: bool) -> str:
    """The last link's source line and caret, as `stlc.diagnostics.render_text` draws them
    (its first line, the `error[...]` heading, is the explanation's own head line)."""
    leaf, source = e.leaf, e.spec.source
    if source is None or leaf.span.line <= 0:
        return ""
    label = f"{_number(leaf.value)} at step {leaf.step}"
    rendered = render_text([Diagnostic("", "", leaf.span, label, path=source.path)], [source],
                           colour=colour)
    return rendered.split("\n", 1)[1]


def _span_json(span: ast.Span) -> dict[str, int] | None:
    if span.line <= 0:
        return None
    return {"start": span.start, "end": span.end, "line": span.line, "column": span.column,
            "end_line": span.end_line, "end_column": span.end_column}


def _operator(node: ast.Node) -> str:
    if isinstance(node, ast.Temporal | ast.BinaryTemporal):
        return node.op.keyword
    names = {ast.Compare: "predicate", ast.Name: "signal", ast.BoolConst: "constant"}
    return names.get(type(node), type(node).__name__.lower())


def to_json(e: Explanation) -> dict[str, Any]:
    """The explanation as plain JSON data (infinities and NaN as strings, `json_value`)."""
    spec = e.spec

    def candidate(c: Candidate) -> dict[str, Any]:
        return {"formula": formula_text(spec, c.node, 10**6), "step": c.step,
                "negated": c.negated, "span": _span_json(c.node.span)}

    return {
        "spec": spec.name,
        "file": spec.source.path if spec.source is not None else None,
        "at": e.at,
        "steps": e.steps,
        "robustness": json_value(e.robustness),
        "end": e.end,
        "reason": e.reason,
        "chain": [{"operator": _operator(link.node),
                   "formula": formula_text(spec, link.node, 10**6),
                   "span": _span_json(link.span), "step": link.step,
                   "value": json_value(link.value), "sign": link.sign, "why": link.why,
                   "ties": [candidate(c) for c in link.ties], "tied": link.tied}
                  for link in e.chain],
        "signals": {r.name: {"value": json_value(r.value), "unit": r.unit, "type": r.type}
                    for r in e.readings},
    }
