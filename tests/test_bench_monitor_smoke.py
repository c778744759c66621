"""Smoke test of the online-monitor benchmark (benchmarks/bench_monitor.py): the rtamt
translation of its workloads, and a --quick run whose every row must find stlc's values equal
to rtamt's (one stream) and to the offline kernel (every way of pushing). No timings asserted.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from shared_helpers import load_benchmark

from stlc.parser import parse_formula

pytest.importorskip("rtamt")
bench_monitor, peers = load_benchmark("bench_monitor"), load_benchmark("peers")


def test_workloads_translate_to_rtamt_online_syntax() -> None:
    texts = {w.family: bench_monitor.rtamt_online_text(w.spec.formula)
             for w in bench_monitor.workloads(quick=True) if w.window == 20}
    assert texts == {
        "past": "((historically[0:20] (x < 0.5)) and (once[0:10] (y > 0.2)))",
        "since": "((x < 0.5) since[0:20] (y > 0.2))",
        "until": "((x < 0.5) until[0:20] (y > 0.2))",
        "always": "(always[0:20] (x < 0.5))",
    }
    assert bench_monitor.rtamt_horizon(parse_formula("G[0,3] (x > 0) U[1,4] H[0,9] y > 0")) == 7


@pytest.mark.parametrize("text", ["G (x > 0)", "F[2, inf] (x > 0)", "x > 0 U y > 0",
                                  "X (x > 0)", "(x > 0) iff (y > 0)", "O[1, inf] (x > 0)"])
def test_what_rtamt_cannot_run_online_is_refused_by_name(text: str) -> None:
    with pytest.raises(peers.Unsupported):
        bench_monitor.rtamt_online_text(parse_formula(text))


def test_quick_run_agrees_with_rtamt_and_the_kernel_on_every_row(
    tmp_path: Path, capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "monitor.json"
    assert bench_monitor.main(["--quick", "--rounds", "1", "--json", str(out)]) == 0
    report = capsys.readouterr().out
    assert "## Goals (issue 14)" in report
    rows = json.loads(out.read_text())["rows"]
    works = {w.key for w in bench_monitor.workloads(quick=True)}
    assert {r["workload"] for r in rows} == works
    for work in works:
        mine = [r for r in rows if r["workload"] == work]
        (rtamt,) = [r for r in mine if r["monitor"] == "rtamt"]
        window = int(work.split("=")[1])
        future = work.startswith(("until", "always"))
        assert rtamt["values"] == f"horizon {window if future else 0}"
        stlc_rows = [r for r in mine if r["monitor"] == "stlc"]
        assert len(stlc_rows) == len(bench_monitor.sizes(quick=True).modes) == 5
        for r in stlc_rows:
            assert r["ratio"] > 0 and f"| {work} | stlc | {r['mode']} |" in report
            assert "MISMATCH" not in r["values"], (work, r["mode"], r["values"])
            assert "= Kernel.signal ok" in r["values"]
            if r["streams"] == 1:
                assert r["values"].startswith("= rtamt ok"), (work, r["mode"], r["values"])
