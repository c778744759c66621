"""The install check: what a stranger gets from `pip install stlc`, used outside the checkout.

Run by `make test` after pytest (`make install-check` alone). It builds the wheel from this
checkout, installs it into a clean virtualenv with only the base dependencies (lark, numpy),
and from a temporary folder outside the checkout runs what a new user runs first:

1. `stlc -V`, `stlc check` on a file that says `schema cartpole` (the shipped schema, found as
   package data) and `stlc check --schema cartpole` on one that declares nothing;
2. `stlc eval` of that file on a CSV trace, its value equal to the checkout's own evaluation;
3. `stlc compile --backend numpy -o k.py`, then `import k` in that numpy-only interpreter,
   its value equal again; `stlc explain E0101` (the error pages are package data too); a
   schema error's help line and `stlc eval --help` name the documentation, not `docs/` paths;
4. `mbrl --help` without torch or gymnasium (help imports neither), and `mbrl collect` without
   the `mbrl` extra: exit 2 and the exact pip line;
5. then the `mbrl` extra, installed into the same virtualenv with constraints.txt (torch comes
   from the same file the checkout's venv used, so this costs an unpack, not a download):
   `mbrl collect cartpole --n-traj 2` writes a dataset of two episodes.

Before installing, the wheel and the sdist are checked to hold LICENSE (`license-files`).

Prints one line per check and exits 1 at the first failure, with what the command printed.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SPEC = """\
# a user's own file: it names a shipped schema and nothing else
schema cartpole

spec balance = always (abs(x) < 0.1 and abs(theta) < 12 deg)
"""
BARE = "spec upright = always (abs(theta) < 0.2)\n"


class CheckFailed(Exception):
    pass


def run(cmd: list[str], cwd: Path, *, expect: int = 0, env: dict[str, str] | None = None,
        timeout: float = 600) -> subprocess.CompletedProcess[str]:
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})
    if done.returncode != expect:
        raise CheckFailed(f"`{' '.join(cmd)}` exited {done.returncode}, expected {expect}\n"
                          f"--- stdout\n{done.stdout}--- stderr\n{done.stderr}")
    return done


def check(label: str, condition: bool, detail: str = "") -> None:
    if not condition:
        raise CheckFailed(f"{label}: {detail}")
    print(f"  ok  {label}", flush=True)


def read_columns(trace: Path) -> dict[str, list[float]]:
    rows = [r for r in csv.reader(trace.open()) if r and not r[0].startswith("#")]
    return {name: [float(r[i]) for r in rows[1:]] for i, name in enumerate(rows[0])}


def expected_value(trace: Path) -> float:
    """The checkout's own value for the same file and trace (this interpreter's stlc)."""
    sys.path.insert(0, str(ROOT))
    import numpy as np

    import stlc

    with tempfile.TemporaryDirectory() as tmp:
        spec_path = Path(tmp) / "task.stl"
        spec_path.write_text(SPEC)
        spec = stlc.load(spec_path).spec("balance")
    columns = {k: np.array(v) for k, v in read_columns(trace).items()}
    return float(stlc.compile(spec)(columns))


def main() -> int:
    start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="stlc-install-") as tmp_name:
        tmp = Path(tmp_name)
        try:
            checks(tmp)
        except (CheckFailed, subprocess.TimeoutExpired) as exc:
            print(f"install check FAILED: {exc}", file=sys.stderr)
            return 1
    print(f"install check passed in {time.monotonic() - start:.0f} s")
    return 0


def check_license(wheel: Path, dist: Path) -> None:
    """LICENSE ships in the wheel (`*.dist-info/licenses/`, PEP 639) and at the sdist's top."""
    license_text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    with zipfile.ZipFile(wheel) as archive:
        inside = [n for n in archive.namelist() if n.endswith(".dist-info/licenses/LICENSE")]
        check("the wheel holds LICENSE", len(inside) == 1
              and archive.read(inside[0]).decode() == license_text, str(archive.namelist()))
        metadata = next(n for n in archive.namelist() if n.endswith(".dist-info/METADATA"))
        check("its metadata says License-Expression: MIT",
              "License-Expression: MIT" in archive.read(metadata).decode())
    run([sys.executable, "-c", "import sys; from setuptools import build_meta; "
         "build_meta.build_sdist(sys.argv[1])", str(dist)], ROOT)
    (sdist,) = dist.glob("stlc-*.tar.gz")
    with tarfile.open(sdist) as archive:
        member = archive.extractfile(f"{sdist.name.removesuffix('.tar.gz')}/LICENSE")
        check(f"{sdist.name} holds LICENSE",
              member is not None and member.read().decode() == license_text)


def checks(tmp: Path) -> None:
    dist, venv, work = tmp / "dist", tmp / "venv", tmp / "work"
    work.mkdir()
    print("install check: wheel into a clean virtualenv, used from outside the checkout",
          flush=True)
    run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
         "-w", str(dist), str(ROOT)], ROOT)
    (wheel,) = dist.glob("stlc-*.whl")
    check(f"built {wheel.name}", wheel.stat().st_size > 0)
    check_license(wheel, dist)

    run([sys.executable, "-m", "venv", str(venv)], tmp)
    py, bin_ = venv / "bin" / "python", venv / "bin"
    constraints = str(ROOT / "constraints.txt")
    run([str(py), "-m", "pip", "install", "-q", "-c", constraints, str(wheel)], tmp)
    probe = run([str(py), "-c", "import importlib.util as u; print([m for m in "
                 "('torch', 'gymnasium', 'cma') if u.find_spec(m)])"], work)
    check("base install holds no torch, gymnasium or cma", probe.stdout.strip() == "[]",
          probe.stdout)

    stlc, mbrl = str(bin_ / "stlc"), str(bin_ / "mbrl")
    (work / "task.stl").write_text(SPEC)
    (work / "bare.stl").write_text(BARE)
    trace = work / "trace.csv"
    shutil.copyfile(ROOT / "specs" / "traces" / "cartpole_demo.csv", trace)
    version = run([stlc, "-V"], work).stdout
    check("stlc -V", version.startswith("stlc "), version)
    run([stlc, "check", "task.stl"], work)
    check("stlc check: `schema cartpole` found as package data", True)
    run([stlc, "check", "--schema", "cartpole", "bare.stl"], work)
    check("stlc check --schema cartpole", True)

    want = expected_value(trace)
    out = run([stlc, "eval", "task.stl", "--trace", "trace.csv", "--format", "json"], work)
    got = json.loads(out.stdout)["specs"]["balance"]["robustness"]
    check(f"stlc eval: {got} (the checkout says {want})",
          abs(got - want) <= 1e-12 * max(1, abs(want)))

    run([stlc, "compile", "task.stl", "--backend", "numpy", "-o", "k.py"], work)
    code = ("import csv, numpy as np, k\n"
            "rows = [r for r in csv.reader(open('trace.csv')) if r and not r[0].startswith('#')]\n"
            "cols = {n: np.array([float(r[i]) for r in rows[1:]]) for i, n in enumerate(rows[0])}\n"
            "print(repr(float(k.robustness(cols))))\n")
    got_k = float(run([str(py), "-c", code], work).stdout)
    check(f"compiled k.py imported without torch: {got_k}",
          abs(got_k - want) <= 1e-12 * max(1, abs(want)))
    page = run([stlc, "explain", "E0101"], work).stdout
    check("stlc explain E0101 (error pages as package data)", "E0101" in page, page[:200])
    (work / "bad.schema.toml").write_text('name = "bad"\nunits = 1\n[[signals]]\nname = "x"\n')
    (work / "bad.stl").write_text("schema bad\nspec s = always (x > 0)\n")
    bad = run([stlc, "check", "bad.stl"], work, expect=1).stderr
    eval_help = run([stlc, "eval", "--help"], work).stdout
    check("help lines name the documentation, not the checkout's docs/ paths",
          "the stlc documentation's `schemas` page" in bad and "docs/" not in bad + eval_help,
          bad + eval_help)

    streamed = subprocess.run([stlc, "monitor", "task.stl"], cwd=work, input=trace.read_bytes(),
                              capture_output=True, timeout=120)
    lines = streamed.stdout.decode().splitlines()
    first = float(lines[1].split(",")[1]) if len(lines) > 1 else math.nan
    check(f"stlc monitor on stdin: step 0 is {first} (the checkout says {want})",
          streamed.returncode == 0 and abs(first - want) <= 1e-12 * max(1, abs(want)),
          streamed.stderr.decode()[:300])
    for command, extra in ((["lsp"], "lsp"),
                           (["plot", "task.stl", "--trace", "trace.csv", "-o", "p.png"], "plot")):
        refused = run([stlc, *command], work, expect=2)
        check(f"stlc {command[0]} without its extra: exit 2 and the pip line",
              f"pip install 'stlc[{extra}]'" in refused.stderr
              and "Traceback" not in refused.stderr, refused.stderr)

    help_text = run([mbrl, "--help"], work).stdout
    check("mbrl --help without torch or gymnasium", "collect" in help_text, help_text[:300])
    missing = run([mbrl, "collect", "cartpole", "--n-traj", "2", "--out", "d.npz"], work,
                  expect=2)
    check("mbrl collect without the extra: exit 2 and the pip line",
          "pip install 'stlc[mbrl]'" in missing.stderr and "Traceback" not in missing.stderr,
          missing.stderr)

    run([str(py), "-m", "pip", "install", "-q", "-c", constraints, f"{wheel}[mbrl]"], tmp)
    run([mbrl, "collect", "cartpole", "--n-traj", "2", "--out", "data.npz"], work,
        env={"MPLBACKEND": "Agg"})
    episodes = run([str(py), "-c", "import numpy as np; d = np.load('data.npz'); "
                    "print(len(set(d['episode'].tolist())), d['states'].shape[1])"], work)
    check(f"mbrl collect cartpole --n-traj 2 (episodes, width: {episodes.stdout.strip()})",
          episodes.stdout.split() == ["2", "4"], episodes.stdout)


if __name__ == "__main__":
    raise SystemExit(main())
