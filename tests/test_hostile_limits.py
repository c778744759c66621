"""Limits that keep user input from becoming stlc's own bug (issue 30, round three).

`min`/`max` take at most `MAX_ARGUMENTS` arguments (E0702) and a spec is at most
`MAX_LOWERED_DEPTH` levels deep once lowered (E0703): the checker refuses what would overflow
Python's stack later, so `check` reports it with a caret and every other entry point (`eval`,
`eval --explain`, `compile`, `plot`, `monitor`, `stlc.compile`) refuses the same spec the same
way. At the limits every entry point runs, with 150 frames of a caller's stack spent first.
`plot` draws finite values whose range overflows a float, and a `time` column past 2**53
cannot hide repeated times (E0511).
"""

from __future__ import annotations

import io
import math
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import stlc
from stlc.checker_types import MAX_ARGUMENTS, MAX_LOWERED_DEPTH
from stlc.cli import IOStreams, main
from stlc.codegen import generate
from stlc.monitor import Monitor

SIGNALS = "signal x: float\nsignal y: float\n"


def _cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    status = main(list(argv), IOStreams(out, err, io.BytesIO()))
    assert "Traceback" not in err.getvalue() and "internal error" not in err.getvalue()
    return status, out.getvalue(), err.getvalue()


def _codes(text: str) -> list[str]:
    try:
        stlc.check(stlc.parse(text))
    except stlc.StlError as exc:
        return [d.code for d in exc.diagnostics]
    return []


def _min_of(n: int) -> str:
    return "min(" + ", ".join("x" if i % 2 else "y" for i in range(n)) + ")"


# --------------------------------------------------------------------------------------------
# E0702, E0703 at every entry point
# --------------------------------------------------------------------------------------------

TOO_MANY = SIGNALS + f"spec wide = {_min_of(600)} > 0\n"
TOO_DEEP = SIGNALS + "spec deep = " + "(x > 0) since[1, 2] (" * 40 + "y > 0" + ")" * 40 + "\n"


@pytest.fixture
def trace(tmp_path: Path) -> str:
    path = tmp_path / "t.csv"
    path.write_text("x,y\n0.5,0.25\n0.25,2\n", encoding="utf-8")
    return str(path)


def _entry_points(spec: str, trace: str, tmp_path: Path) -> Iterator[list[str]]:
    yield ["check", spec]
    yield ["compile", spec]
    yield ["eval", spec, "--trace", trace]
    yield ["eval", spec, "--trace", trace, "--explain"]
    yield ["eval", spec, "--trace", trace, "--signal"]
    yield ["monitor", spec, "--trace", trace]
    yield ["plot", spec, "--trace", trace, "-o", str(tmp_path / "p.png")]


@pytest.mark.parametrize(("text", "code", "where"), [(TOO_MANY, "E0702", ":3:13"),
                                                     (TOO_DEEP, "E0703", ":3:6")])
def test_every_entry_point_refuses_the_same_spec(tmp_path: Path, trace: str, text: str,
                                                 code: str, where: str) -> None:
    spec = tmp_path / "s.stl"
    spec.write_text(text, encoding="utf-8")
    for argv in _entry_points(str(spec), trace, tmp_path):
        if argv[0] == "plot":
            pytest.importorskip("matplotlib")
        status, _, err = _cli(*argv)
        assert status == 1 and f"error[{code}]" in err, (argv, err)
        assert f" --> {spec}{where}" in err and "^" in err
    assert _codes(text) == [code]  # stlc.check, so stlc.compile and stlc.Monitor never see it


def test_too_many_arguments_message() -> None:
    with pytest.raises(stlc.StlError) as info:
        stlc.check(stlc.parse(SIGNALS + f"spec wide = {_min_of(MAX_ARGUMENTS + 1)} > 0"))
    (d,) = info.value.diagnostics
    assert d.message == f"`min` takes at most {MAX_ARGUMENTS} arguments, found " \
                        f"{MAX_ARGUMENTS + 1}"
    assert d.span.column == 13 and d.label == "too many arguments"
    assert _codes(SIGNALS + f"spec wide = max({', '.join(['x'] * MAX_ARGUMENTS)}) > 0") == []


def test_a_let_chain_adds_up() -> None:
    lets = "".join(f"let p{i} = always[1, 2] p{i - 1}\n" for i in range(1, 200))
    text = SIGNALS + "let p0 = x > 0\n" + lets + "spec deep = p199\n"
    assert _codes(text) == ["E0703"]


# --------------------------------------------------------------------------------------------
# At the limits, everything runs
# --------------------------------------------------------------------------------------------


def _shapes() -> Iterator[tuple[str, Callable[[int], str]]]:
    yield "always", lambda k: "always[1, 2] (" * k + "x > 0" + ")" * k
    yield "once", lambda k: "once[1, 2] (" * k + "x > 0" + ")" * k
    yield "until", lambda k: "(y > 0) until[1, 2] (" * k + "x > 0" + ")" * k
    yield "since", lambda k: "(y > 0) since[1, 2] (" * k + "x > 0" + ")" * k
    yield "iff", lambda k: "((y > 0) iff (" * k + "x > 0" + "))" * k
    yield "min", lambda k: "always[0, 1] (" * k + f"{_min_of(MAX_ARGUMENTS)} > 0" + ")" * k


def _deepest(body: Callable[[int], str]) -> str:
    """The spec of the largest nesting `k` the checker accepts."""
    low, high = 0, MAX_LOWERED_DEPTH  # accepted at `low`, refused past `high`
    while low < high:
        mid = (low + high + 1) // 2
        low, high = (mid, high) if not _codes(SIGNALS + f"spec s = {body(mid)}\n") \
            else (low, mid - 1)
    k = low
    assert _codes(SIGNALS + f"spec s = {body(k + 1)}\n") == ["E0703"]
    return SIGNALS + f"spec s = {body(k)}\n"


def _with_stack_spent(frames: int, f: Callable[[], Any]) -> Any:
    return f() if frames == 0 else _with_stack_spent(frames - 1, f)


@pytest.mark.parametrize(("name", "body"), list(_shapes()), ids=[n for n, _ in _shapes()])
def test_every_entry_point_runs_at_the_limit(name: str, body: Callable[[int], str]) -> None:
    spec = stlc.check(stlc.parse(_deepest(body))).spec("s")
    trace = np.random.default_rng(0).normal(size=(7, 2))

    def monitor() -> Any:
        m = Monitor(spec)
        return np.concatenate([m.push(trace), m.close()])

    runs: dict[str, Callable[[], Any]] = {
        "numpy": lambda: stlc.compile(spec)(trace[None]),
        "signal": lambda: stlc.compile(spec).signal(trace),
        "explain": lambda: stlc.compile(spec).explain(trace),
        "codegen": lambda: compile(generate(spec, "numpy"), "<kernel>", "exec"),
        "monitor": monitor,
    }
    if name in ("always", "min"):
        pytest.importorskip("torch")
        runs["torch"] = lambda: stlc.compile(spec, "torch")(trace[None])
    for what, run in runs.items():
        with np.errstate(all="ignore"):
            _with_stack_spent(150, run)  # no RecursionError
        assert what


def test_the_cost_table_bounds_the_lowered_depth() -> None:
    """The checker's count is an upper bound on the lowered tree's depth (so the limit
    means what it says)."""
    from stlc import ir
    from stlc.lower import lower_spec

    def depth(root: ir.Op) -> int:
        d: dict[int, int] = {}
        for n in ir.nodes(root):
            d[id(n)] = 1 + max((d[id(a)] for a in n.args), default=0)
        return d[id(root)]

    bodies = [b(k) for _, b in _shapes() for k in (1, 3, 7)] + [
        "(x > 0) release[2, 5] (y > 0 -> historically[0, 3] x < 1)",
        "next next (x > 0 iff (y > 0 or not x < 2))", f"abs({_min_of(9)} - max(x, 2)) < 1",
        "eventually (x > 0 until (always[3, 9] (y > 0)))"]
    for body in bodies:
        text = SIGNALS + f"spec s = {body}\n"
        limit = _lowered_of(text)
        assert depth(lower_spec(stlc.check(stlc.parse(text)).spec("s"))) <= limit, body


def _lowered_of(text: str) -> int:
    """The checker's count for spec `s`: the largest depth limit it is refused under."""
    import stlc.checker_types as checker_types

    low, high = 0, MAX_LOWERED_DEPTH
    while low < high:  # the smallest limit under which it checks
        mid = (low + high) // 2
        old = checker_types.MAX_LOWERED_DEPTH
        checker_types.MAX_LOWERED_DEPTH = mid
        try:
            ok = not _codes(text)
        finally:
            checker_types.MAX_LOWERED_DEPTH = old
        low, high = (low, mid) if ok else (mid + 1, high)
    return low


# --------------------------------------------------------------------------------------------
# plot: values whose range overflows; characters the font lacks
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("values", [[-1.7e308, 1.7e308, 0.0], [0.0, 1.7e308, 1.7e308],
                                    [-1.7e308] * 3, [5e-324, 1e-323, 0.0]])
def test_plot_draws_finite_values_whose_range_overflows(tmp_path: Path,
                                                        values: list[float]) -> None:
    pytest.importorskip("matplotlib")
    spec = tmp_path / "s.stl"
    spec.write_text(SIGNALS + "spec s = always (x < 1e308 and x > -1e308 and y < 1)\n",
                    encoding="utf-8")
    trace = tmp_path / "t.csv"
    trace.write_text("x,y\n" + "".join(f"{v!r},{v!r}\n" for v in values), encoding="utf-8")
    out = tmp_path / "p.png"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        status, _, err = _cli("plot", str(spec), "--trace", str(trace), "-o", str(out))
    assert (status, err) == (0, f"wrote {out} (spec `s`, 3 steps)\n")
    assert out.read_bytes().startswith(b"\x89PNG")


def test_plot_escapes_units_and_keeps_glyph_warnings_off_stderr(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    (tmp_path / "m.schema.toml").write_text(
        'name = "m"\n[[signals]]\nname = "x"\nunit = "\\U0001F600\\u0007 \\u4e2d"\n',
        encoding="utf-8")
    spec = tmp_path / "a.stl"
    spec.write_text("schema m\nspec s = always (x < 1)\n", encoding="utf-8")
    trace = tmp_path / "t.csv"
    trace.write_text("x\n0.5\n2\n", encoding="utf-8")
    out = tmp_path / "p.png"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a glyph warning would be an error here
        status, _, err = _cli("plot", str(spec), "--trace", str(trace), "-o", str(out))
    assert (status, err) == (0, f"wrote {out} (spec `s`, 2 steps)\n")


# --------------------------------------------------------------------------------------------
# RuntimeWarnings from inside stlc never reach the user
# --------------------------------------------------------------------------------------------


def test_a_float128_npz_beyond_float64_is_e0506_without_a_warning(tmp_path: Path) -> None:
    values = np.array([1.0, 2.0, 3.0], dtype=np.longdouble)
    if np.finfo(np.longdouble).max <= np.finfo(np.float64).max:
        pytest.skip("long double is float64 here")
    values[1] = np.longdouble(np.finfo(np.float64).max) * 4
    trace = tmp_path / "t.npz"
    np.savez(trace, x=values)
    spec = tmp_path / "s.stl"
    spec.write_text(SIGNALS.split("\n")[0] + "\nspec s = always (x < 1)\n", encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        status, _, err = _cli("eval", str(spec), "--trace", str(trace))
    assert status == 1 and "error[E0506]: array `x` is inf at step 1" in err


@pytest.mark.parametrize("backend", ["numba", "torch"])
def test_float32_constants_beyond_range_cast_quietly(backend: str) -> None:
    pytest.importorskip(backend)
    spec = stlc.check(stlc.parse(SIGNALS + "spec s = always (x < 1e300 and y < 1e39)")).spec("s")
    trace = np.array([[0.5, 0.25], [2.0, 1.0]], dtype=np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        kernel = stlc.compile(spec, backend)
        value = kernel(trace)
    assert float(value) == math.inf  # 1e300 and 1e39 are +inf in float32



# --------------------------------------------------------------------------------------------
# E0511: times a float cannot tell apart
# --------------------------------------------------------------------------------------------

REPEATED_PAST_2_53 = "time,x\n9007199254740992,0.1\n9007199254740992,0.2\n9007199254740994,0.3\n"


@pytest.mark.parametrize("command", ["eval", "monitor"])
@pytest.mark.parametrize(("schema", "rows", "row"), [
    ("", REPEATED_PAST_2_53, 1),  # `time` counts steps: 2**53 and 2**53 + 1 are one float
    ("", "time,x\n1e20,0.1\n1e20,0.2\n", 1),
    ("", "time,x\n9007199254740990,0.1\n9007199254740991,0.2\n9007199254740992,0.3\n", 3),
    ("dt = 1e-300\n", "time,x\n1,0.1\n1,0.2\n1,0.3\n", 1),  # 1 s and 1 s + dt are one float
    ("dt = 1.0\n", "time,x\n1e17,0.1\n1e17,0.2\n", 1),
])
def test_repeated_times_past_a_floats_resolution_are_e0511(
        tmp_path: Path, command: str, schema: str, rows: str, row: int) -> None:
    (tmp_path / "d.schema.toml").write_text(f'name = "d"\n{schema}[[signals]]\nname = "x"\n',
                                            encoding="utf-8")
    spec = tmp_path / "s.stl"
    spec.write_text("schema d\nspec s = always (x < 1)\n", encoding="utf-8")
    trace = tmp_path / "t.csv"
    trace.write_text(rows, encoding="utf-8")
    status, out, err = _cli(command, str(spec), "--trace", str(trace))
    assert status == 1 and out in ("", "step,s\n"), err
    assert err.startswith(f"error[E0511]: row {row}: `time` is ")
    assert f" --> {trace}:{row + 1}:1" in err


def test_dense_times_written_apart_but_read_as_one_are_e0511(tmp_path: Path) -> None:
    spec = tmp_path / "s.stl"
    spec.write_text(SIGNALS + "spec s = always (x < 1)\n", encoding="utf-8")
    trace = tmp_path / "t.csv"
    trace.write_text("time,x,y\n9007199254740992,0.1,0\n9007199254740993,0.2,0\n",
                     encoding="utf-8")
    status, _, err = _cli("eval", str(spec), "--trace", str(trace), "--interpolation",
                          "constant")
    assert status == 1
    assert err.startswith("error[E0511]: row 2: `time` 9007199254740993 reads as "
                          "9007199254740992.0, the same float as row 1's 9007199254740992\n")
    trace.write_text("time,x,y\n0,0.1,0\n-0.0,0.2,0\n", encoding="utf-8")  # a true repeat
    assert "error[E0510]" in _cli("eval", str(spec), "--trace", str(trace), "--interpolation",
                                  "constant")[2]
