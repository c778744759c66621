"""Per episode of a parking evaluation folder: steps, success, robustness, the best and final
weighted distance of highway-env's `is_success` (|dx| + 0.3|dy| + 0.02|dcos| + 0.02|dsin|, a
success when < 0.0144), the final dx, dy [m] and heading error [deg].

usage: python benchmarks/refined/parking_stats.py EVAL_DIR
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from mbrl.envs import get_adapter


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    adapter = get_adapter("parking")
    names = adapter.schema.names
    folder = Path(argv[0])
    results = json.loads((folder / "results.json").read_text())
    trajectories = np.load(folder / "trajectories.npz")
    for k, episode in enumerate(results["episodes"]):
        s = adapter.signals(trajectories[f"ep{k}_states"])

        def g(name: str, s: np.ndarray = s) -> np.ndarray:
            column: np.ndarray = s[:, names.index(name)]
            return column

        w = (abs(g("xg") - g("x")) + 0.3 * abs(g("yg") - g("y"))
             + 0.02 * abs(g("cos_hg") - g("cos_h")) + 0.02 * abs(g("sin_hg") - g("sin_h")))
        err = np.degrees(np.arctan2(g("sin_h"), g("cos_h")) - np.arctan2(g("sin_hg"), g("cos_hg")))
        err = (err + 180) % 360 - 180
        print(f"seed {episode['seed']} steps {episode['steps']:3d} "
              f"success {episode['success']!s:5} rho {episode['robustness']:+.4f} "
              f"best w {w.min():.4f} final w {w[-1]:.4f} "
              f"final dx {100 * (g('x') - g('xg'))[-1]:+6.2f} m "
              f"dy {100 * (g('y') - g('yg'))[-1]:+6.2f} m heading err {err[-1]:+6.1f} deg")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
