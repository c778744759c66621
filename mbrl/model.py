"""The learned dynamics: a deterministic MLP on normalised (state, action) -> normalised delta.

What goes in: a `Dataset` (states, planner-box actions, next states) and a `TrainConfig`; the
adapter's `model_action` map and `model_inputs` mask.
What comes out: a trained `DynamicsModel` whose `predict(state (N, S), action (N, A))` returns
the next state `(N, S)` in raw units, a loss history (per-epoch train and validation MSE in
normalised units), and a checkpoint file (weights, normalisers, config) that loads with
`torch.load(weights_only=True)`.

As in the paper: targets are `s' - s`; inputs and targets are standardised with the training
split's mean and std; the loss is the MSE; Adam on random mini-batches; the rest of the data is
a validation split. We stop early when the validation loss has not improved for `patience`
epochs and keep the best epoch's weights. Entries masked out of `model_inputs` (ACC's ever-
growing position) are not fed to the network, but their deltas are still predicted.
"""

from __future__ import annotations

import copy
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from mbrl.data import Dataset, atomic_write

CHECKPOINT_VERSION = 1
_STD_FLOOR = 1e-6  # a constant input (a goal that never moves) must not divide by zero


@dataclass
class TrainConfig:
    """How the dynamics model is built and trained."""

    hidden: list[int] = field(default_factory=lambda: [200, 200])
    """hidden layer widths of the MLP (the paper: two layers of 200)"""
    activation: str = "relu"
    """hidden activation: relu, tanh or silu"""
    lr: float = 1e-3
    """Adam learning rate"""
    weight_decay: float = 0.0
    """Adam weight decay"""
    batch_size: int = 256
    """mini-batch size"""
    max_epochs: int = 100
    """upper bound on passes over the training split"""
    patience: int = 10
    """stop after this many epochs without a better validation loss"""
    val_fraction: float = 0.1
    """share of the transitions held out for validation"""
    train_seed: int = 0
    """seed of the split, the initial weights and the batch order"""


_ACTIVATIONS: dict[str, Callable[[], nn.Module]] = {
    "relu": nn.ReLU, "tanh": nn.Tanh, "silu": nn.SiLU,
}


class DynamicsModel(nn.Module):
    """`predict(s, a) = s + unnormalise(mlp(normalise([s[inputs], a])))`."""

    input_index: torch.Tensor
    in_mean: torch.Tensor
    in_std: torch.Tensor
    out_mean: torch.Tensor
    out_std: torch.Tensor

    def __init__(self, state_dim: int, action_dim: int, hidden: Sequence[int] = (200, 200),
                 activation: str = "relu", model_inputs: Sequence[bool] | None = None) -> None:
        super().__init__()
        if activation not in _ACTIVATIONS:
            raise ValueError(f"unknown activation `{activation}`; use one of "
                             + ", ".join(_ACTIVATIONS))
        mask = torch.ones(state_dim, dtype=torch.bool) if model_inputs is None \
            else torch.as_tensor(list(model_inputs), dtype=torch.bool)
        if mask.shape != (state_dim,):
            raise ValueError("model_inputs must have one entry per state dimension")
        self.state_dim, self.action_dim = state_dim, action_dim
        self.hidden, self.activation = list(hidden), activation
        n_in = int(mask.sum()) + action_dim
        layers: list[nn.Module] = []
        width = n_in
        for h in hidden:
            layers += [nn.Linear(width, h), _ACTIVATIONS[activation]()]
            width = h
        layers.append(nn.Linear(width, state_dim))
        self.net = nn.Sequential(*layers)
        self.register_buffer("input_index", torch.nonzero(mask).reshape(-1))
        self.register_buffer("in_mean", torch.zeros(n_in))
        self.register_buffer("in_std", torch.ones(n_in))
        self.register_buffer("out_mean", torch.zeros(state_dim))
        self.register_buffer("out_std", torch.ones(state_dim))

    def inputs(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """The raw network input `[s[inputs], a]`, `(N, n_in)`."""
        return torch.cat([state.index_select(-1, self.input_index), action], dim=-1)

    def forward(self, normalised_input: torch.Tensor) -> torch.Tensor:
        """Normalised input -> normalised delta."""
        out: torch.Tensor = self.net(normalised_input)
        return out

    def predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Next state in raw units, `(N, S)`, for states `(N, S)` and model actions `(N, A)`."""
        x = (self.inputs(state, action.to(state.dtype)) - self.in_mean) / self.in_std
        return state + self.forward(x) * self.out_std + self.out_mean

    def set_normalisers(self, inputs: torch.Tensor, deltas: torch.Tensor) -> None:
        self.in_mean.copy_(inputs.mean(0))
        self.in_std.copy_(inputs.std(0).clamp_min(_STD_FLOOR))
        self.out_mean.copy_(deltas.mean(0))
        self.out_std.copy_(deltas.std(0).clamp_min(_STD_FLOOR))


@dataclass
class TrainResult:
    model: DynamicsModel
    train_loss: list[float]
    val_loss: list[float]
    best_epoch: int
    seconds: float
    val_rmse: list[float]
    """per state dimension, raw units, of the best epoch's one-step prediction"""

    def history(self) -> dict[str, Any]:
        return {"train_loss": self.train_loss, "val_loss": self.val_loss,
                "best_epoch": self.best_epoch, "seconds": round(self.seconds, 3),
                "val_rmse": self.val_rmse}


def train_model(dataset: Dataset, config: TrainConfig, *,
                model_action: Callable[[np.ndarray], np.ndarray] = lambda a: a,
                model_inputs: Sequence[bool] | None = None,
                progress: bool = True) -> TrainResult:
    """Fit a `DynamicsModel` to `dataset` (Adam on the MSE of normalised deltas)."""
    from tqdm import tqdm

    if len(dataset) < 2:
        raise ValueError("the dataset needs at least two transitions")
    started = time.perf_counter()
    generator = torch.Generator().manual_seed(config.train_seed)
    torch.manual_seed(config.train_seed)
    states = torch.as_tensor(dataset.states, dtype=torch.float32)
    actions = torch.as_tensor(np.asarray(model_action(dataset.actions)), dtype=torch.float32)
    deltas = torch.as_tensor(dataset.next_states, dtype=torch.float32) - states

    model = DynamicsModel(states.shape[1], actions.shape[1], config.hidden, config.activation,
                          model_inputs)
    raw_in = model.inputs(states, actions)
    order = torch.randperm(len(states), generator=generator)
    n_val = min(len(states) - 1, max(1, math.ceil(config.val_fraction * len(states))))
    val_idx, train_idx = order[:n_val], order[n_val:]
    model.set_normalisers(raw_in[train_idx], deltas[train_idx])
    x = (raw_in - model.in_mean) / model.in_std
    y = (deltas - model.out_mean) / model.out_std
    x_train, y_train, x_val, y_val = x[train_idx], y[train_idx], x[val_idx], y[val_idx]

    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr,
                                 weight_decay=config.weight_decay)
    train_curve: list[float] = []
    val_curve: list[float] = []
    best, best_epoch, best_state = math.inf, -1, copy.deepcopy(model.state_dict())
    bar = tqdm(range(config.max_epochs), desc="train", unit="epoch", disable=not progress,
               file=sys.stderr)
    for epoch in bar:
        model.train()
        perm = torch.randperm(len(x_train), generator=generator)
        total = 0.0
        for start in range(0, len(perm), config.batch_size):
            batch = perm[start:start + config.batch_size]
            loss = torch.mean((model(x_train[batch]) - y_train[batch]) ** 2)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()  # type: ignore[no-untyped-call]
            optimiser.step()
            total += loss.item() * len(batch)
        model.eval()
        with torch.no_grad():
            val = float(torch.mean((model(x_val) - y_val) ** 2))
        train_curve.append(total / len(x_train))
        val_curve.append(val)
        bar.set_postfix(train=f"{train_curve[-1]:.2e}", val=f"{val:.2e}")
        if val < best:
            best, best_epoch, best_state = val, epoch, copy.deepcopy(model.state_dict())
        elif epoch - best_epoch >= config.patience:
            break
    bar.close()
    model.load_state_dict(best_state)
    model.eval()
    with torch.no_grad():
        pred = model.predict(states[val_idx], actions[val_idx])
        truth = states[val_idx] + deltas[val_idx]
        rmse = torch.sqrt(torch.mean((pred - truth) ** 2, dim=0))
    return TrainResult(model, train_curve, val_curve, best_epoch,
                       time.perf_counter() - started, [float(r) for r in rmse])


def save_checkpoint(model: DynamicsModel, path: str | Path, *, metadata: dict[str, Any],
                    overwrite: bool = False) -> Path:
    """Weights + normalisers (buffers) + the architecture, in plain types for weights_only."""
    path = Path(path)
    payload = {
        "version": CHECKPOINT_VERSION,
        "state_dict": model.state_dict(),
        "architecture": {"state_dim": model.state_dim, "action_dim": model.action_dim,
                         "hidden": list(model.hidden), "activation": model.activation},
        # JSON keeps the metadata to types `weights_only` accepts, whatever the caller put in
        "metadata": json.dumps(metadata),
    }
    atomic_write(path, lambda tmp: torch.save(payload, tmp), overwrite=overwrite, suffix=".pt")
    return path


def load_checkpoint(path: str | Path) -> tuple[DynamicsModel, dict[str, Any]]:
    """The model (in eval mode) and the metadata saved with it."""
    payload = torch.load(Path(path), map_location="cpu", weights_only=True)
    arch = payload["architecture"]
    n_inputs = arch["state_dim"]
    index = payload["state_dict"]["input_index"]
    mask = [i in set(index.tolist()) for i in range(n_inputs)]
    model = DynamicsModel(arch["state_dim"], arch["action_dim"], arch["hidden"],
                          arch["activation"], mask)
    model.load_state_dict(payload["state_dict"])
    model.eval()
    return model, json.loads(payload["metadata"])


def config_dict(config: TrainConfig) -> dict[str, Any]:
    return asdict(config)
