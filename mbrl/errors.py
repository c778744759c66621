"""The errors of the model stage and of the user's env that a command reports as one line and
exit status 2.

They live here, not in `mbrl.model`, so that the command line can catch them without importing
torch (`mbrl --help` and a missing `mbrl` extra never load it). `mbrl.model` raises them and
re-exports them.
"""

from __future__ import annotations


class TrainingError(Exception):
    """Training produced no usable model (no epoch with a finite validation loss)."""


class CheckpointError(Exception):
    """A checkpoint file that is missing, unreadable, refused, or not a dynamics model."""


class EnvError(Exception):
    """The user's env raised while mbrl drove it (`reset`, `step`): the message names the env,
    the call, where the env's code raised, and its message. The original exception is the
    `__cause__`, for a debugger."""


__all__ = ["CheckpointError", "EnvError", "TrainingError"]
