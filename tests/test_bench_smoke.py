"""Smoke tests of the kernel benchmark (benchmarks/): the peer adapters and a --quick run.

The peer adapters are checked against closed forms written here with plain numpy, and against
each other where their semantics differ only by the strict/non-strict until (rtamt on
`f U (f and g)` must equal stlcg++ on `f U g`). The --quick run must print a row for every
library and find stlc's values equal to every peer's wherever the semantics agree.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from shared_helpers import load_benchmark

from stlc.parser import parse_formula

bench_kernels, peers = load_benchmark("bench_kernels"), load_benchmark("peers")

PEERS = {p.name: p for p in peers.PEERS}
MODULES = {"rtamt": "rtamt", "argus": "argus", "stlcg++": "stlcgpp"}


def needs(name: str) -> pytest.MarkDecorator:
    found = importlib.util.find_spec(MODULES[name]) is not None
    return pytest.mark.skipif(not found, reason=f"{MODULES[name]} is not installed")


def evaluate(peer: str, text: str, names: list[str], trace: np.ndarray) -> np.ndarray:
    run = PEERS[peer].prepare(parse_formula(text), names, trace, memory_cap=2.0**30)
    return run.values(run.run())


def window_min(x: np.ndarray, w: int) -> np.ndarray:
    """min of x over [t, min(t + w, T - 1)], windows clipped at the end."""
    padded = np.concatenate([x, np.full((*x.shape[:-1], w), np.inf)], axis=-1)
    return np.lib.stride_tricks.sliding_window_view(padded, w + 1, axis=-1).min(axis=-1)


@pytest.mark.parametrize("peer", [pytest.param(n, marks=needs(n)) for n in PEERS])
def test_peer_computes_the_cartpole_spec(peer: str) -> None:
    rng = np.random.default_rng(0)
    trace = rng.standard_normal((5, 11, 2)) * [0.05, 0.1]
    got = evaluate(peer, "always (abs(x) < 0.1 and abs(theta) < 0.2094)", ["x", "theta"], trace)
    want = np.minimum(0.1 - np.abs(trace[..., 0]), 0.2094 - np.abs(trace[..., 1])).min(axis=1)
    tol = 1e-6 if PEERS[peer].semantics.dtype == np.float32 else 1e-12
    np.testing.assert_allclose(got[:, 0], want, atol=tol)


@pytest.mark.parametrize("peer", [pytest.param(n, marks=needs(n)) for n in ("rtamt", "stlcg++")])
def test_peer_bounded_always_matches_a_sliding_min(peer: str) -> None:
    rng = np.random.default_rng(1)
    trace = rng.standard_normal((2, 60, 1))
    got = evaluate(peer, "G[0,7](x < 0.5)", ["x"], trace)
    want = window_min(0.5 - trace[..., 0], 7)
    if PEERS[peer].semantics.clips_bounded_always:
        np.testing.assert_allclose(got, want, atol=1e-12)
    else:  # stlcg++ pads the end with -1e9 instead of clipping: only full windows agree
        np.testing.assert_allclose(got[:, :-7], want[:, :-7], atol=1e-6)
        assert (got[:, -7:] <= -1e8).all()


@needs("rtamt")
@needs("stlcg++")
def test_nonstrict_until_is_strict_until_of_f_and_g() -> None:
    rng = np.random.default_rng(2)
    trace = rng.standard_normal((3, 50, 2))
    strict = evaluate("rtamt", "(x > 0) U[0,6] ((x > 0) and (y > 0.5))", ["x", "y"], trace)
    nonstrict = evaluate("stlcg++", "(x > 0) U[0,6] (y > 0.5)", ["x", "y"], trace)
    np.testing.assert_allclose(nonstrict[:, :-6], strict[:, :-6], atol=1e-6)
    plain = evaluate("rtamt", "(x > 0) U[0,6] (y > 0.5)", ["x", "y"], trace)
    assert not np.allclose(plain, strict), "the data must tell the two untils apart"


def test_stlcg_refuses_a_workload_its_masks_cannot_hold() -> None:
    trace = np.zeros((1, 100_000, 2))
    with pytest.raises(peers.NotRunnable, match="needs ≥ 37 GiB"):
        PEERS["stlcg++"].prepare(parse_formula("G[0,100](x < 0.5)"), ["x", "y"], trace,
                                 memory_cap=4 * 2.0**30)


def test_rtamt_text_is_fully_parenthesised() -> None:
    text = peers.rtamt_text(parse_formula("(x > 0) U[0,20] (y > 0.5) and F(G(abs(x) < 1))"))
    assert text == ("(((x > 0.0) until[0:20] (y > 0.5)) and "
                    "(eventually(always(abs(x) < 1.0))))")


def test_an_operator_a_peer_lacks_is_reported_not_raised_raw() -> None:
    with pytest.raises(peers.Unsupported):
        peers.rtamt_text(parse_formula("H[0,3](x < 1)"))


def test_quick_benchmark_prints_every_library_and_stlc_agrees_with_the_peers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "bench.json"
    assert bench_kernels.main(["--quick", "--json", str(out)]) == 0
    table = capsys.readouterr().out
    for library in bench_kernels.LIBRARIES:
        assert f"\n| {library} | " in table, f"no row for {library}"
    cells = json.loads(out.read_text())["cells"]
    works = {c["workload"] for c in cells}
    assert works == {"W1", "W2 w=10", "W2 w=100", "W2 w=1000", "W3", "W4", "W1 backward"}
    status = {(c["workload"], c["library"]): c["match"]["status"] for c in cells}
    forward = works - {"W1 backward"}
    timed = {(c["workload"], c["library"]) for c in cells if c["median_s"] is not None}
    assert {(w, "stlc-numpy") for w in forward} | {(w, "stlc-torch") for w in works} <= timed
    for work in forward:
        assert status[work, "stlc-torch"] == "ok", work
    # The backward's ratios, to its own forward and to W1's, reported for every round.
    (back,) = [c for c in cells if (c["workload"], c["library"]) == ("W1 backward",
                                                                     "stlc-torch")]
    assert len(back["rounds"]) == 1 and back["rounds"][0]["ratio_graph"] > 0
    assert back["graph_forward_s"] > 0 and back["ratio_forward"] > 0
    assert "## Backward, every round" in table and "## Goals (issue 17)" in table
    # A row per input form (issue 17), each form's values equal to the array's.
    forms = json.loads(out.read_text())["forms"]
    assert "## Input forms (issue 17)" in table
    backends = {"stlc-numpy", "stlc-torch"} | (
        {"stlc-numba"} if importlib.util.find_spec("numba") else set())
    want = {(w.key, f, b) for w in bench_kernels.form_workloads(True)
            for f, _ in bench_kernels.FORMS for b in backends}
    assert {(c["workload"], c["form"], c["library"]) for c in forms} == want
    bad = [c for c in forms if c["match"]["status"] not in ("ok", "reference")]
    assert not bad, bad
    # Where the semantics agree (after the strict/non-strict until rewrite and the clipped-
    # window restriction), the peers must reproduce stlc's values exactly.
    agree = {"rtamt": forward, "stlcg++": works, "argus": {"W1", "W4"}}
    for peer, where in agree.items():
        if importlib.util.find_spec(MODULES[peer]) is None:
            continue
        for work in where:
            assert status[work, peer] == "ok", (work, peer)


def test_the_value_check_reports_a_disagreement() -> None:
    want = np.array([[0.5, -1.0, np.inf]])
    assert bench_kernels.compare(want.copy(), want, np.float64).status == "ok"
    got = want + np.array([[0.0, 1e-4, 0.0]])
    match = bench_kernels.compare(got, want, np.float64)
    assert match.status == "MISMATCH" and "1 of 3" in match.detail
    assert bench_kernels.compare(got, want, np.float32).status == "MISMATCH"
    assert bench_kernels.compare(-want, want, np.float64).status == "MISMATCH"  # inf sign


def test_nonstrict_rewrite_and_horizon() -> None:
    f = parse_formula("G[0,5]((x > 0) U[0,20] (y > 0.5))")
    assert bench_kernels.bounded_horizon(f) == 25
    assert bench_kernels.nonstrict_until(f) == parse_formula(
        "G[0,5]((x > 0) U[0,20] ((x > 0) and (y > 0.5)))")
    assert bench_kernels.drop_upper_bounds(f) == parse_formula(
        "G[0,inf]((x > 0) U[0,inf] (y > 0.5))")


def test_a_scaling_cell_measures_time_and_the_memory_beyond_input_and_output() -> None:
    got = bench_kernels.scaling_cell("W2 w=100", "numpy", 3_000, True)
    if "error" in got:
        pytest.skip(got["error"])  # no /proc/self/clear_refs (not Linux)
    assert got["median_s"] > 0 and got["output_bytes"] == 8 * 3_000
    assert got["input_bytes"] == 2 * 8 * 3_000
    assert -2**20 < got["extra_bytes"] < 64 * 2**20  # a few windows' buffers, not the heap


def test_scaling_verdicts_flag_time_and_memory_that_grow_with_t() -> None:
    def cells(ns: list[float], extra: list[int]) -> list[bench_kernels.ScalingCell]:
        return [bench_kernels.ScalingCell("W3", "stlc-numba", t, n * t * 1e-9, n, n / ns[0],
                                          e, 8 * t)
                for t, n, e in zip((10**5, 10**6, 10**7), ns, extra, strict=True)]

    flat = bench_kernels.scaling_verdicts(cells([3.0, 3.2, 3.5], [2**20, 2**20, 2**21]))
    assert flat["W3", "stlc-numba"].count("met") == 2
    grows = bench_kernels.scaling_verdicts(cells([3.0, 3.2, 6.0], [2**20, 2**23, 2**26]))
    assert "time 2.00× **missed**" in grows["W3", "stlc-numba"]
    assert "grows with T" in grows["W3", "stlc-numba"]
    assert "| W3 | stlc-numba | 10,000,000 |" in bench_kernels.scaling_markdown(
        cells([3.0, 3.2, 6.0], [0, 0, 0]))
