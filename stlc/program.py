"""Checked programs: what the checker hands to the compiler.

What goes in: built by `stlc.checker.check` from a parsed `SpecFile` and a `Schema`.
What comes out: a `Program` holding the resolved schema and one `Spec` per `spec` declaration.

A `Spec.formula` is resolved (see docs/architecture.md): `let`s inlined, `const`s replaced by
base-unit `Num`s (`unit=None`), every interval an integer-step `Interval(lo, hi)` with
`hi` possibly `math.inf` (a missing interval becomes `[0, inf]`), every `Name` a signal of
`schema`. Later passes may therefore assume a well-formed tree and report failures as bugs.
A parametric spec (`Spec.params`) is the exception: its parameters are `Name`s that are not
signals and interval bounds named by `Interval.lo_param` / `hi_param`, until values are
chosen for them (`stlc.kernel.bind_params`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from stlc.ast import NO_SPAN, Node, Span
from stlc.diagnostics import Source
from stlc.schema import Schema


@dataclass(frozen=True, slots=True)
class Param:
    """A parameter a spec uses (`param p in [0, 10]`), as the checker resolved it.

    A `value` parameter stands for a number (in the formula, a `Name` of its own name); a
    `time` parameter for an interval bound (`Interval.lo_param` / `hi_param`). `lo` and `hi`
    are its range: base units for a value (radians for angles), integer steps for a time in
    discrete time, seconds in dense time. `polarity` says which way the robustness moves as
    the parameter rises: +1 it never falls (`x < p`, `eventually[0, tau]`), -1 it never rises
    (`x > p`, `always[0, tau]`), from the formula's structure (`stlc.checker_params`).

    Examples:
        >>> import stlc
        >>> program = stlc.check(stlc.parse(
        ...     "signal x: float\\nparam p in [0, 10]\\nspec low = always (x < p)"))
        >>> (param,) = program.spec("low").params
        >>> param.name, param.kind, param.lo, param.hi, param.polarity
        ('p', 'value', 0.0, 10.0, 1)
    """

    name: str
    kind: Literal["value", "time"]
    lo: float
    hi: float
    polarity: Literal[1, -1]
    seconds: bool = False
    """A time parameter counted in seconds (a spec checked for dense time); in discrete time
    a range written in seconds (`param tau in [0s, 5s]`) is in steps of the schema's `dt`."""
    span: Span = field(default=NO_SPAN, compare=False)

    @property
    def unit(self) -> str:
        """What `lo`, `hi` and a mined value count: "steps", "s", or "" for a value."""
        return "" if self.kind == "value" else "s" if self.seconds else "steps"


@dataclass(frozen=True, slots=True)
class Spec:
    """One checked, resolved specification.

    Examples:
        >>> import stlc
        >>> spec = stlc.load(stlc.shipped_specs_dir() / "cartpole.stl").spec("balance")
        >>> spec.name, spec.schema.name, spec.params
        ('balance', 'cartpole', ())
    """

    name: str
    formula: Node
    schema: Schema
    span: Span = field(default=NO_SPAN, compare=False)
    source: Source | None = field(default=None, compare=False)
    params: tuple[Param, ...] = ()
    """The parameters the formula uses, in declaration order (empty for most specs): a
    parametric spec is compiled with values for them (`stlc.compile(spec, params=...)`) or
    mined (`stlc.mine`)."""


@dataclass(frozen=True, slots=True)
class Program:
    """A checked `.stl` file: its resolved schema and its specs, in source order.

    Examples:
        >>> import stlc
        >>> program = stlc.check(stlc.parse(
        ...     "signal x: float\\nspec a = always (x < 1)\\nspec b = eventually (x > 0)"))
        >>> list(program.specs), program.spec("b").name, program.dense
        (['a', 'b'], 'b', False)
    """

    schema: Schema
    specs: dict[str, Spec]
    source: Source | None = field(default=None, compare=False)
    dense: bool = False
    """Checked for dense time (`stlc.check(..., dense=True)`, a `# stlc: dense` file, or a
    schema with an `interpolation`): the specs' bounds are seconds, evaluated with sample
    times only."""

    def spec(self, name: str | None = None) -> Spec:
        """The spec called `name`, or the only spec when `name` is None."""
        if name is None:
            if len(self.specs) != 1:
                raise KeyError(f"the file holds {len(self.specs)} specs; name one of "
                               + ", ".join(f"`{n}`" for n in self.specs))
            return next(iter(self.specs.values()))
        return self.specs[name]
