"""Optional dependencies: a missing one is a one-line message with the exact `pip install` line.

What goes in: the name of a module that an optional extra of `stlc` provides, and that extra.
What comes out: the imported module, or `MissingExtraError` (an `ImportError`) whose message
says what needs the module and how to install it, e.g.

    the `acc` task needs `highway_env`, which is not installed: pip install 'stlc[envs]'

The command lines catch `MissingExtraError` and exit with status 2, so a missing extra is never
a traceback or an "internal error". `EXTRAS` maps each optional top-level module to its extra,
so `missing_extra` can turn a `ModuleNotFoundError` raised anywhere below a command (a module
that imports an extra at its top) into the same message.

    >>> torch = require("torch", extra="mbrl", by="`mbrl train`")  # doctest: +SKIP
"""

from __future__ import annotations

import importlib
from types import ModuleType

EXTRAS: dict[str, str] = {
    "torch": "mbrl",
    "cma": "mbrl",
    "gymnasium": "mbrl",
    "tqdm": "mbrl",
    "matplotlib": "mbrl",
    "highway_env": "envs",
    "pygame": "envs",
    "gymnasium_robotics": "envs",
    "mujoco": "envs",
    "numba": "numba",
    "ray": "ray",
}
"""optional top-level module -> the extra of `stlc` (pyproject.toml) that installs it"""

ENV_MODULES: dict[str, tuple[str, ...]] = {
    "highway_env": ("highway", "merge", "roundabout", "parking", "intersection", "racetrack",
                    "exit", "two-way", "u-turn", "lane-keeping"),
    "gymnasium_robotics": ("Fetch", "Hand", "PointMaze", "AntMaze", "Adroit", "FrankaKitchen"),
}
"""module -> the prefixes of the env ids it registers when imported (and only then)"""


def make_error_text(env_id: str, error: BaseException) -> str:
    """Gymnasium's message for an id it cannot make, with `env_module_hint` when one fits."""
    hint = env_module_hint(env_id)
    return f"{str(error).rstrip('.')}{hint}" if hint else str(error)


def env_module_hint(env_id: str) -> str:
    """For an id Gymnasium does not know that a known package registers on import
    (`highway-v0`): `; ... write `highway_env:highway-v0`` (and its pip line when the
    package is missing); else the empty string."""
    if ":" in env_id:
        return ""
    name = env_id.split("/")[-1].lower()
    for module, prefixes in ENV_MODULES.items():
        if any(name.startswith(p.lower()) for p in prefixes):
            import importlib.util

            installed = importlib.util.find_spec(module) is not None
            missing = "" if installed else f" (pip install 'stlc[{EXTRAS[module]}]')"
            return (f"; `{env_id}` is registered by `{module}` when it is imported: write "
                    f"`{module}:{env_id}`{missing}")
    return ""

MBRL_MODULES = ("torch", "gymnasium", "tqdm", "matplotlib", "cma")
"""what every `mbrl` command needs: the `mbrl` extra (cma last: it warns without matplotlib)"""


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message holds the `pip install` line."""

    def __init__(self, module: str, extra: str, by: str = "this") -> None:
        self.module, self.extra = module, extra
        self.pip = f"pip install 'stlc[{extra}]'"
        super().__init__(f"{by} needs `{module}`, which is not installed: {self.pip}",
                         name=module)


def require(module: str, *, extra: str, by: str = "this") -> ModuleType:
    """Import `module` and return it, or raise `MissingExtraError` naming `extra`.

    `by` says what needs it in the message ("the `acc` task", "`mbrl train`"). A module that is
    installed but fails to import for another reason keeps its own error.
    """
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        missing = (exc.name or module).split(".")[0]
        if missing != module.split(".")[0] and missing not in EXTRAS:
            raise  # the module is there but broken: not a missing extra
        raise MissingExtraError(missing, EXTRAS.get(missing, extra), by) from None


def missing_extra(exc: BaseException, by: str = "this") -> MissingExtraError | None:
    """The `MissingExtraError` for a `ModuleNotFoundError` of an optional module, else None."""
    if isinstance(exc, MissingExtraError):
        return exc
    if not isinstance(exc, ModuleNotFoundError) or not exc.name:
        return None
    top = exc.name.split(".")[0]
    return MissingExtraError(top, EXTRAS[top], by) if top in EXTRAS else None


__all__ = ["EXTRAS", "MBRL_MODULES", "MissingExtraError", "missing_extra", "require"]
