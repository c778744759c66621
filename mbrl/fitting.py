"""What training a dynamics model shares, whatever the model (`mbrl.model`'s MLP and
`mbrl.ensemble`'s ensemble): the split, the normalisers' rule and the epochs with early
stopping.

What goes in: the number of transitions and the `TrainConfig`; a model's training and
validation passes as two functions. What comes out: the validation/training split, the
normalisers' centre and scale, and the loss curves with the best epoch, whose weights the model
is left holding (`TrainingError` when no epoch reaches a finite validation loss).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable

import numpy as np
import torch
from torch import nn

from mbrl.config import TrainConfig
from mbrl.data import Dataset
from mbrl.errors import TrainingError
from mbrl.progress import bar

STD_FLOOR = 1e-6
"""the least scale of a normaliser: a constant input (a goal that never moves) must not divide
by zero"""


def seeded_tensors(dataset: Dataset, config: TrainConfig,
                   model_action: Callable[[np.ndarray], np.ndarray]) \
        -> tuple[torch.Generator, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Seed torch with `train_seed` (initial weights) and return the generator of the split
    and the batch order, then the dataset as float32 tensors: states, model actions
    (`model_action` of the stored ones) and deltas `s' - s`."""
    generator = torch.Generator().manual_seed(config.train_seed)
    torch.manual_seed(config.train_seed)
    states = torch.as_tensor(dataset.states, dtype=torch.float32)
    actions = torch.as_tensor(np.asarray(model_action(dataset.actions)), dtype=torch.float32)
    deltas = torch.as_tensor(dataset.next_states, dtype=torch.float32) - states
    return generator, states, actions, deltas


def split(n: int, config: TrainConfig,
          generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """(validation rows, training rows) of n transitions: a seeded permutation, at least one
    row in each."""
    order = torch.randperm(n, generator=generator)
    n_val = min(n - 1, max(1, math.ceil(config.val_fraction * n)))
    return order[:n_val], order[n_val:]


def centre_and_scale(data: torch.Tensor, robust: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """Per column: the mean and standard deviation, or with `robust` the median and 1.4826 x
    the median absolute deviation (the standard deviation for normal data), which a few
    outlier transitions cannot inflate; a column with no spread by that measure (mostly
    constant) falls back to its standard deviation. Scales are at least `STD_FLOOR`."""
    if not robust:
        return data.mean(0), data.std(0).clamp_min(STD_FLOOR)
    centre = data.median(0).values
    spread = 1.4826 * (data - centre).abs().median(0).values
    spread = torch.where(spread > STD_FLOOR, spread, data.std(0))
    return centre, spread.clamp_min(STD_FLOOR)


def fit_epochs(model: nn.Module, config: TrainConfig, train_epoch: Callable[[], float],
               validate: Callable[[], float], progress: bool) -> tuple[list[float], list[float],
                                                                        int]:
    """Up to `max_epochs` of `train_epoch()` (the epoch's mean training loss; the model in
    train mode) then `validate()` (the validation loss; eval mode), stopping when the
    validation loss has not improved for `patience` epochs, never before `min_epochs`. The
    model ends holding the best epoch's weights, in eval mode. Returns the training and
    validation curves and the best epoch."""
    train_curve: list[float] = []
    val_curve: list[float] = []
    best, best_epoch, best_state = math.inf, -1, copy.deepcopy(model.state_dict())
    epochs = bar(range(config.max_epochs), desc="train", unit="epoch", enabled=progress)
    for epoch in epochs:
        model.train()
        train_curve.append(train_epoch())
        model.eval()
        with torch.no_grad():
            val = validate()
        val_curve.append(val)
        epochs.set_postfix(train=f"{train_curve[-1]:.2e}", val=f"{val:.2e}")
        if val < best:
            best, best_epoch, best_state = val, epoch, copy.deepcopy(model.state_dict())
        elif epoch - best_epoch >= config.patience and epoch + 1 >= config.min_epochs:
            break
    epochs.close()
    if best_epoch < 0:
        raise TrainingError(
            f"training diverged: no epoch of {len(val_curve)} reached a finite validation loss "
            f"(last: {val_curve[-1]:g}); lower `train.lr` (now {config.lr:g}) or check that "
            "the data are finite")
    model.load_state_dict(best_state)
    model.eval()
    return train_curve, val_curve, best_epoch


__all__ = ["STD_FLOOR", "centre_and_scale", "fit_epochs", "seeded_tensors", "split"]
