"""Write `log.csv`: a car's braking log as a pandas user would hand it to `stlc eval`.

The samples are timestamped as a CAN bus delivers them, 20 to 150 ms apart, and the frame
went through `dropna()`: three rows with a missing reading were dropped, so the index that
`df.to_csv("log.csv")` writes first has gaps, and the `time` column has the larger gaps
where they were. numpy only; run `python make_log.py [PATH]` (default: `log.csv` beside this
script). The same seed gives the same file, byte for byte.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

SEED = 23
SAMPLES = 28
DROPPED = (6, 13, 19)  # the rows `dropna()` removed (their speed reading was missing)
BRAKE_AT = 1.0  # seconds: the driver presses the brake


def make_log() -> str:
    """The CSV text: header `,time,speed,brake`, one row per sample."""
    rng = np.random.default_rng(SEED)
    gaps = rng.uniform(0.02, 0.15, SAMPLES - 1)
    time = np.round(np.concatenate([[0.0], np.cumsum(gaps)]), 3)
    braking = np.clip(time - BRAKE_AT, 0.0, None)
    speed = 12.0 + 0.4 * np.sin(6.0 * time) - 7.0 * braking  # 7 m/s^2 once the brake is on
    speed = np.round(np.clip(speed, 0.0, None) + rng.normal(0.0, 0.05, SAMPLES), 3)
    brake = time >= BRAKE_AT
    lines = [",time,speed,brake"]
    for index in range(SAMPLES):
        if index in DROPPED:
            continue
        lines.append(f"{index},{float(time[index])!r},{float(speed[index])!r},"
                     f"{bool(brake[index])}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name("log.csv")
    path.write_text(make_log(), encoding="utf-8", newline="\n")
