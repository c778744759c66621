"""mbrl: model-based RL from STL specs (a learned dynamics model and a CMA-ES MPC).

Importing `mbrl` registers its Gymnasium ids (`stlc/ACC-v0`, `stlc/Parking-v0`; see
`mbrl.registration`) when gymnasium is installed, and imports nothing heavy: torch, highway-env
and the env modules load only when used.
"""

from __future__ import annotations

import importlib.util

if importlib.util.find_spec("gymnasium") is not None:
    from mbrl.registration import register_envs

    register_envs()
