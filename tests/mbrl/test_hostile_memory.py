"""Memory before validation (issue 30, item 9): a dataset or checkpoint is checked against what
its headers declare before anything is inflated, and reading a valid one takes about what the
headers declare, never a multiple.

Each load runs in a child whose address space is capped (`resource.setrlimit(RLIMIT_AS)`) at
what it already maps plus a budget, or, for a checkpoint (which torch maps rather than reads),
whose peak resident size (`VmHWM`, reset before the load) is measured. The files are made in
the test's temporary folder, mostly zeros deflated about 500:1 (under the 1000:1 bomb check).
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
MiB = 1 << 20


def _pattern() -> bytes:
    """1 MiB of zeros with a small byte every 4096: deflates about 500:1, finite as float32,
    non-negative as int64."""
    block = bytearray(MiB)
    for i in range(0, MiB, 4096):
        block[i] = (i // 4096) % 251 + 1
    return bytes(block)


def npz(path: Path, shapes: dict[str, tuple[tuple[int, ...], str]]) -> Path:
    """A dataset whose members have these shapes and dtypes, their data `_pattern()`."""
    block = _pattern()
    meta = {"task": "cartpole", "format_version": 1}
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        for name, (shape, descr) in shapes.items():
            header = io.BytesIO()
            np.lib.format.write_array_header_1_0(
                header, {"descr": descr, "fortran_order": False, "shape": shape})
            size = int(np.prod(shape)) * np.dtype(descr).itemsize
            with z.open(f"{name}.npy", "w", force_zip64=True) as fh:
                fh.write(header.getvalue())
                for start in range(0, size, MiB):
                    fh.write(block[:min(MiB, size - start)])
        buf = io.BytesIO()
        np.save(buf, np.array(json.dumps(meta)))
        z.writestr("metadata.npy", buf.getvalue())
    return path


LOAD_CAPPED = """
import resource, sys
from mbrl.data import DatasetError, load_dataset

def mapped() -> int:
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) * 1024 for line in fh if line.startswith("VmSize:"))

budget = int(sys.argv[2])
resource.setrlimit(resource.RLIMIT_AS, (mapped() + budget, resource.RLIM_INFINITY))
try:
    dataset = load_dataset(sys.argv[1])
except DatasetError as exc:
    print("refused:", exc)
except MemoryError:
    print("out of memory")
else:
    print("loaded", len(dataset))
"""


def load_capped(path: Path, budget: int) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1",
           "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", LOAD_CAPPED, str(path), str(budget)],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def test_a_length_mismatch_the_headers_show_is_refused_before_inflating(tmp_path: Path) -> None:
    n = 1 << 24  # states declare 256 MiB, in about half a MiB of file
    path = npz(tmp_path / "d.npz", {"states": ((n, 4), "<f4"), "actions": ((5, 1), "<f4"),
                                    "next_states": ((5, 4), "<f4"), "episode": ((5,), "<i8")})
    assert path.stat().st_size < 2 * MiB
    out = load_capped(path, budget=32 * MiB)
    assert out.startswith("refused:") and "arrays disagree in length (states 16777216, " \
        "actions 5" in out, out


def test_a_valid_dataset_takes_about_what_its_headers_declare(tmp_path: Path) -> None:
    n = 1 << 22
    shapes = {"states": ((n, 4), "<f4"), "actions": ((n, 1), "<f4"),
              "next_states": ((n, 4), "<f4"), "episode": ((n,), "<i8")}
    declared = sum(int(np.prod(s)) * np.dtype(d).itemsize for s, d in shapes.values())
    assert declared == 176 * MiB
    path = npz(tmp_path / "d.npz", shapes)
    # the arrays themselves, plus half of them again for the reading and the checks
    assert load_capped(path, budget=declared * 3 // 2) == f"loaded {n}"


def test_values_beyond_float32_are_refused_not_warned(tmp_path: Path) -> None:
    states = np.zeros((6, 4))
    states[2, 1] = 1e300  # finite in float64, inf in float32
    data = {"states": states, "actions": np.zeros((6, 1)), "next_states": np.zeros((6, 4)),
            "episode": np.zeros(6, np.int64),
            "metadata": np.array(json.dumps({"task": "cartpole"}))}
    with open(tmp_path / "d.npz", "wb") as fh:
        np.savez(fh, **data)
    code = ("import warnings; warnings.simplefilter('error')\n"
            "from mbrl.data import DatasetError, load_dataset\n"
            "try:\n    load_dataset(r'%s')\nexcept DatasetError as exc:\n    print(exc)\n"
            % (tmp_path / "d.npz"))
    proc = subprocess.run([sys.executable, "-c", code], env={**os.environ,
                          "PYTHONPATH": str(ROOT)}, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert "`states` holds 1e+300 at row 2, column 1; a dataset must be finite" in proc.stdout


# -- checkpoints ---------------------------------------------------------------------------------
PEAK = """
import sys
from mbrl.errors import CheckpointError
from mbrl.model import load_checkpoint

def status(key: str) -> int:
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) * 1024 for line in fh if line.startswith(key))

with open("/proc/self/clear_refs", "w") as fh:
    fh.write("5")  # the peak resident size starts again from now
before = status("VmRSS:")
try:
    load_checkpoint(sys.argv[1])
except CheckpointError as exc:
    print("refused:", exc)
print("grew", status("VmHWM:") - before)
"""


def _checkpoint_with_extra(tmp_path: Path, extra_bytes: int) -> Path:
    import torch

    from mbrl.model import DynamicsModel, checkpoint_writer

    model = DynamicsModel(4, 1, [8], "relu", [True] * 4)
    path = tmp_path / "m.pt"
    checkpoint_writer(model, {"task": "cartpole"})(path)
    payload = torch.load(path, weights_only=True)
    payload["state_dict"]["extra"] = torch.zeros(extra_bytes // 4)
    torch.save(payload, path)
    return path


def test_a_checkpoint_with_an_extra_tensor_never_reads_it(tmp_path: Path) -> None:
    path = _checkpoint_with_extra(tmp_path, 128 * MiB)
    proc = subprocess.run([sys.executable, "-c", PEAK, str(path)],
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    refused, grew = proc.stdout.strip().splitlines()
    assert "not a dynamics model checkpoint: unexpected extra" in refused
    assert int(grew.split()[1]) < 32 * MiB, grew


def test_a_checkpoint_declaring_more_than_the_cap_is_refused_unread(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import torch

    import mbrl.model

    path = _checkpoint_with_extra(tmp_path, 2 * MiB)
    monkeypatch.setattr(mbrl.model, "MAX_CHECKPOINT_BYTES", 1 * MiB)

    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("torch.load ran on a file its headers refuse")

    monkeypatch.setattr(torch, "load", never)
    with pytest.raises(mbrl.model.CheckpointError,
                       match=r"not a model checkpoint: the file is \d+ bytes, more than a "
                             r"dynamics model of mbrl holds \(1048576\)"):
        mbrl.model.load_checkpoint(path)
    monkeypatch.setattr(mbrl.model, "MAX_CHECKPOINT_BYTES", 4 * MiB)
    monkeypatch.setattr(mbrl.model, "MAX_PICKLE_BYTES", 100)
    with pytest.raises(mbrl.model.CheckpointError, match="its pickle declares"):
        mbrl.model.load_checkpoint(path)
