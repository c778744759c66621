"""Smoke test of the dense-time benchmark (benchmarks/bench_dense.py --quick, n = 1e3).

The run must print one row per spec x interpolation for stlc and for every installed peer
on the interpolations it implements, each with a time or a reason, and say which of the
issue's peers are not installed.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks import bench_dense, dense_peers

ROOT = Path(__file__).resolve().parent.parent


def test_trace_is_irregular_and_seeded() -> None:
    values, times = bench_dense.make_trace(500)
    gaps = np.diff(times)
    assert values.shape == (500, 2) and times[0] == 0.0
    assert gaps.min() >= 0.2 * bench_dense.MEAN_GAP_S and gaps.max() <= 1.8 * bench_dense.MEAN_GAP_S
    assert gaps.std() > 0.1 * bench_dense.MEAN_GAP_S
    again, times_again = bench_dense.make_trace(500)
    assert (again == values).all() and (times_again == times).all()


def test_quick_run(tmp_path: Path) -> None:
    out = tmp_path / "dense.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_dense.py"), "--quick",
                           "--json", str(out)], capture_output=True, text=True, env=env,
                          timeout=300, check=True)
    cells = json.loads(out.read_text())
    rows = {(c["spec"], c["interpolation"], c["library"]) for c in cells}
    for spec in bench_dense.SPECS:
        for interpolation in dense_peers.INTERPOLATIONS:
            assert (spec, interpolation, "stlc") in rows
            for peer in dense_peers.DENSE_PEERS:
                if interpolation in peer.semantics.interpolations:
                    assert (spec, interpolation, peer.name) in rows
    for c in cells:
        assert c["seconds"] is not None or c["note"], c
        peer = {p.name: p for p in dense_peers.DENSE_PEERS}.get(c["library"])
        if peer is not None and dense_peers.import_error(peer.module) is None:
            # every installed peer runs at n = 1e3, or says why it cannot express the spec
            assert c["seconds"] is not None or c["note"].startswith("unsupported"), c
    if importlib.util.find_spec("stlc.dense") is not None:
        assert all(c["seconds"] is not None for c in cells if c["library"].startswith("stlc"))
        # rtamt's G and F share stlc's semantics: its values must equal stlc's
        assert all(c["values"].startswith("=") for c in cells
                   if c["library"] == "rtamt" and c["seconds"] is not None), cells
        # reelay's past-time rewrite of G and GF equals stlc at every probe it answers
        assert all(c["values"].startswith("=") for c in cells
                   if c["library"] == "reelay" and c["seconds"] is not None), cells
        if dense_peers.import_error("reelay") is None:
            assert any(c["library"] == "reelay" and c["seconds"] is not None for c in cells)
    assert "| spec | interp. | n | library |" in done.stdout
    for name in dense_peers.NOT_INSTALLED:
        if dense_peers.import_error(name) is not None:
            assert "not installed" in done.stdout
