"""mbrl: model-based RL from STL specs (a learned dynamics model and a CMA-ES MPC).

Importing `mbrl` registers its Gymnasium ids (`stlc/ACC-v0`, `stlc/Parking-v0`; see
`mbrl.registration`) when gymnasium is installed, and imports nothing heavy: torch, highway-env
and the env modules load only when used.
"""

from __future__ import annotations

try:
    import gymnasium  # noqa: F401  (the ids are registered with it)
except ImportError:  # the `mbrl` extra is not installed: nothing to register with
    pass
else:
    from mbrl.registration import register_envs

    register_envs()
