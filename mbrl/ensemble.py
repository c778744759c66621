"""A probabilistic ensemble of dynamics models, for trajectory sampling (PETS).

What goes in: a `Dataset` and a `TrainConfig` with `ensemble = B` > 1 (`mbrl.model.train_model`
hands the work here), the adapter's `model_action` map and the `model_inputs` /
`model_targets` masks.
What comes out: an `EnsembleModel` whose `predict(state (N, S), action (N, A))` returns the
next state `(N, S)` as the plain `DynamicsModel` does, and its checkpoint (the same file
format, `architecture.members = B`; `mbrl.model.load_checkpoint` reads both).

As in Chua et al., "Deep RL in a handful of trials using probabilistic dynamics models"
(PETS, 2018): B MLPs, each trained on its own bootstrap of the training split (rows drawn
with replacement), each predicting a Gaussian over the normalised delta, a mean and a
log-variance softly bounded by learned limits, fitted by the Gaussian negative log-likelihood
plus 0.01 (max - min log-variance). The variance lets a member give up on an entry it cannot
predict (an outlier-ridden constraint force: its errors are divided by a large variance),
where the plain MLP's MSE weighs every entry's errors alike. The members' weights are stacked,
so all B run as batched matrix products.

Trajectory sampling: `predict` splits the N rows into B contiguous, near-equal blocks and runs
block b through member b, predicting its mean. The planner (`plan.particles` P, by default the
member count) repeats each candidate P times particle-major, so with P a multiple of B every
particle is one member's prediction for the whole horizon (PETS' TS-infinity) and the
candidate's score is the mean robustness over its particles: a plan must work under every
member's dynamics, not only under a mean model's. The members' means are used, not samples
of their Gaussians (PETS also samples), so that an evaluation is the same whatever its
process layout (tests/mbrl/test_cli.py's seeded evaluation). The validation loss early
stopping watches is the MSE of the members' average mean, comparable with the plain MLP's.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional

from mbrl.config import TrainConfig
from mbrl.data import Dataset
from mbrl.errors import CheckpointError
from mbrl.fitting import centre_and_scale, fit_epochs, seeded_tensors, split

_ACTIVATIONS: dict[str, Callable[[], nn.Module]] = {"relu": nn.ReLU, "tanh": nn.Tanh,
                                                    "silu": nn.SiLU}
LOGVAR_PENALTY = 0.01
"""the weight of (max - min log-variance) in the loss (PETS')"""


class EnsembleLinear(nn.Module):
    """B affine maps applied to B stacks of rows: `(B, n, in) -> (B, n, out)`."""

    def __init__(self, members: int, n_in: int, n_out: int) -> None:
        super().__init__()
        bound = 1 / math.sqrt(n_in)  # nn.Linear's initialisation, per member
        self.weight = nn.Parameter(torch.empty(members, n_in, n_out).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(members, 1, n_out).uniform_(-bound, bound))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


class EnsembleModel(nn.Module):
    """B probabilistic MLPs over the normalised `[s[inputs], a]`, sharing the normalisers.

    Examples:
        >>> import torch
        >>> from mbrl.ensemble import EnsembleModel
        >>> model = EnsembleModel(3, 1, [8], members=2)
        >>> model.predict(torch.zeros(5, 3), torch.zeros(5, 1)).shape
        torch.Size([5, 3])
    """

    input_index: torch.Tensor
    held: torch.Tensor
    in_mean: torch.Tensor
    in_std: torch.Tensor
    out_mean: torch.Tensor
    out_std: torch.Tensor

    def __init__(self, state_dim: int, action_dim: int, hidden: Sequence[int] = (200, 200),
                 activation: str = "relu", *, members: int = 5,
                 model_inputs: Sequence[bool] | None = None,
                 model_targets: Sequence[bool] | None = None) -> None:
        super().__init__()
        if activation not in _ACTIVATIONS:
            raise ValueError(f"unknown activation `{activation}`; use one of "
                             + ", ".join(_ACTIVATIONS))
        if members < 2:
            raise ValueError(f"an ensemble needs at least 2 members, got {members}")
        inputs = _mask(model_inputs, state_dim, "model_inputs")
        targets = _mask(model_targets, state_dim, "model_targets")
        self.state_dim, self.action_dim, self.members = state_dim, action_dim, members
        self.hidden, self.activation = list(hidden), activation
        self.fused = False  # `mbrl.model.DynamicsModel`'s switch; no folded copy here
        n_in = int(inputs.sum()) + action_dim
        layers: list[nn.Module] = []
        width = n_in
        for h in hidden:
            layers += [EnsembleLinear(members, width, h), _ACTIVATIONS[activation]()]
            width = h
        layers.append(EnsembleLinear(members, width, 2 * state_dim))
        self.net = nn.Sequential(*layers)
        self.max_logvar = nn.Parameter(torch.full((state_dim,), 0.5))
        self.min_logvar = nn.Parameter(torch.full((state_dim,), -10.0))
        self.register_buffer("input_index", torch.nonzero(inputs).reshape(-1))
        self.register_buffer("held", ~targets)
        self.register_buffer("in_mean", torch.zeros(n_in))
        self.register_buffer("in_std", torch.ones(n_in))
        self.register_buffer("out_mean", torch.zeros(state_dim))
        self.register_buffer("out_std", torch.ones(state_dim))

    def architecture(self) -> dict[str, Any]:
        """What a checkpoint records to rebuild the model (`mbrl.model.checkpoint_writer`)."""
        return {"state_dim": self.state_dim, "action_dim": self.action_dim,
                "hidden": list(self.hidden), "activation": self.activation,
                "members": self.members}

    def inputs(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """The raw network input `[s[inputs], a]`, `(N, n_in)`."""
        return torch.cat([state.index_select(-1, self.input_index), action], dim=-1)

    def heads(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Normalised inputs `(B, n, n_in)` -> each member's mean and bounded log-variance of
        the normalised delta, `(B, n, S)` each."""
        out = self.net(x)
        mean, raw = out[..., :self.state_dim], out[..., self.state_dim:]
        logvar = self.max_logvar - functional.softplus(self.max_logvar - raw)
        logvar = self.min_logvar + functional.softplus(logvar - self.min_logvar)
        return mean, logvar

    def predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Next state `(N, S)`: the N rows in B contiguous blocks, block b by member b's mean
        (trajectory sampling: see the module docstring); held entries unchanged."""
        n, b = state.shape[0], self.members
        per = -(-n // b)  # rows per member, the last blocks padded
        x = (self.inputs(state, action.to(state.dtype)) - self.in_mean) / self.in_std
        if per * b != n:
            x = torch.cat([x, x[-1:].expand(per * b - n, -1)])
        mean, _ = self.heads(x.view(b, per, -1))
        delta = mean.reshape(b * per, -1)[:n] * self.out_std + self.out_mean
        return state + delta.masked_fill(self.held, 0.0)

    def unfolded_predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """`predict` (there is no folded copy of an ensemble)."""
        return self.predict(state, action)

    def average_predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Next state `(N, S)` from the members' average mean (for validation figures)."""
        x = (self.inputs(state, action.to(state.dtype)) - self.in_mean) / self.in_std
        mean, _ = self.heads(x.expand(self.members, -1, -1))
        delta = mean.mean(0) * self.out_std + self.out_mean
        return state + delta.masked_fill(self.held, 0.0)


def _mask(flags: Sequence[bool] | None, state_dim: int, name: str) -> torch.Tensor:
    mask = torch.ones(state_dim, dtype=torch.bool) if flags is None \
        else torch.as_tensor(list(flags), dtype=torch.bool)
    if mask.shape != (state_dim,):
        raise ValueError(f"{name} must have one entry per state dimension")
    return mask


def _nll(mean: torch.Tensor, logvar: torch.Tensor, target: torch.Tensor,
         columns: torch.Tensor) -> torch.Tensor:
    """Gaussian negative log-likelihood (up to a constant) over the predicted `columns`,
    averaged over members, rows and columns."""
    err = (mean - target).index_select(-1, columns)
    lv = logvar.index_select(-1, columns)
    return torch.mean(err ** 2 * torch.exp(-lv) + lv)


def train_ensemble(dataset: Dataset, config: TrainConfig, *,
                   model_action: Callable[[np.ndarray], np.ndarray] = lambda a: a,
                   model_inputs: Sequence[bool] | None = None,
                   model_targets: Sequence[bool] | None = None,
                   progress: bool = True) -> tuple[EnsembleModel, list[float], list[float],
                                                   int, float, list[float]]:
    """Fit an `EnsembleModel` of `config.ensemble` members (see the module docstring).

    Returns the model, the train and validation losses per epoch (train: the NLL;
    validation: the MSE of the average mean, normalised units), the best epoch, the seconds
    it took and the validation RMSE per state entry in raw units (`mbrl.model.TrainResult`'s
    fields, in order). Raises
    `TrainingError` when no epoch reaches a finite validation loss.
    """
    if len(dataset) < 2:
        raise ValueError("the dataset needs at least two transitions")
    started = time.perf_counter()
    generator, states, actions, deltas = seeded_tensors(dataset, config, model_action)
    model = EnsembleModel(states.shape[1], actions.shape[1], config.hidden, config.activation,
                          members=config.ensemble, model_inputs=model_inputs,
                          model_targets=model_targets)
    columns = torch.nonzero(~model.held).reshape(-1)
    if columns.numel() == 0:
        raise ValueError("model_targets leaves no state entry to predict")
    raw_in = model.inputs(states, actions)
    val_idx, train_idx = split(len(states), config, generator)
    for data, mean, std in ((raw_in[train_idx], model.in_mean, model.in_std),
                            (deltas[train_idx], model.out_mean, model.out_std)):
        centre, scale = centre_and_scale(data, config.normalise == "robust")
        mean.copy_(centre)
        std.copy_(scale)
    x = (raw_in - model.in_mean) / model.in_std
    y = (deltas - model.out_mean) / model.out_std
    x_train, y_train, x_val, y_val = x[train_idx], y[train_idx], x[val_idx], y[val_idx]
    n_train, members = len(x_train), config.ensemble
    # each member's bootstrap of the training split, drawn once
    boot = torch.randint(0, n_train, (members, n_train), generator=generator)

    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr,
                                 weight_decay=config.weight_decay)

    def train_epoch() -> float:
        perm = torch.randperm(n_train, generator=generator)
        total = 0.0
        for start in range(0, n_train, config.batch_size):
            rows = boot[:, perm[start:start + config.batch_size]]  # (B, batch)
            mean, logvar = model.heads(x_train[rows])
            loss = _nll(mean, logvar, y_train[rows], columns) \
                + LOGVAR_PENALTY * (model.max_logvar.sum() - model.min_logvar.sum())
            optimiser.zero_grad(set_to_none=True)
            loss.backward()  # type: ignore[no-untyped-call]
            optimiser.step()
            total += loss.item() * rows.shape[1]
        return total / n_train

    def validate() -> float:
        mean, _ = model.heads(x_val.expand(members, -1, -1))
        return float(torch.mean((mean.mean(0) - y_val).index_select(-1, columns) ** 2))

    train_curve, val_curve, best_epoch = fit_epochs(model, config, train_epoch, validate,
                                                    progress)
    with torch.no_grad():
        pred = model.average_predict(states[val_idx], actions[val_idx])
        rmse = torch.sqrt(torch.mean((pred - states[val_idx] - deltas[val_idx]) ** 2, dim=0))
    return (model, train_curve, val_curve, best_epoch, time.perf_counter() - started,
            [float(r) for r in rmse])


# -- checkpoints --------------------------------------------------------------------------------
def expected_shapes(arch: dict[str, Any], n_selected: int) -> dict[str, tuple[int, ...]]:
    """The state_dict shapes of `EnsembleModel(**arch)` feeding `n_selected` state inputs."""
    state_dim, action_dim, b = arch["state_dim"], arch["action_dim"], arch["members"]
    n_in = n_selected + action_dim
    shapes: dict[str, tuple[int, ...]] = {}
    width = n_in
    for i, h in enumerate([*arch["hidden"], 2 * state_dim]):
        shapes[f"net.{2 * i}.weight"] = (b, width, h)
        shapes[f"net.{2 * i}.bias"] = (b, 1, h)
        width = h
    shapes.update({"max_logvar": (state_dim,), "min_logvar": (state_dim,),
                   "input_index": (n_selected,), "held": (state_dim,), "in_mean": (n_in,),
                   "in_std": (n_in,), "out_mean": (state_dim,), "out_std": (state_dim,)})
    return shapes


def check_input_index(state: dict[str, torch.Tensor], state_dim: int,
                      bad: Callable[[str], CheckpointError]) -> list[int]:
    """The state entries a checkpoint's `input_index` selects (distinct, in order), or
    `bad(why)`; for both kinds of model (`mbrl.model.load_checkpoint`)."""
    index = state.get("input_index")
    if index is None or index.ndim != 1 or index.dtype != torch.int64:
        raise bad("`input_index` must be a 1-D integer tensor")
    selected: list[int] = sorted(set(index.tolist()))
    if selected != index.tolist() or not all(0 <= i < state_dim for i in selected):
        raise bad(f"`input_index` must list distinct state entries 0..{state_dim - 1} in order")
    return selected


def check_state(state: dict[str, torch.Tensor], expected: dict[str, tuple[int, ...]],
                bad: Callable[[str], CheckpointError], not_weights: tuple[str, ...]) -> None:
    """The state_dict holds exactly the `expected` keys and shapes, and every tensor but
    `not_weights` finite floats; else `bad(why)`. For both kinds of model."""
    if set(state) != set(expected):
        gone, extra = sorted(set(expected) - set(state)), sorted(set(state) - set(expected))
        raise bad("; ".join(([f"missing {', '.join(gone)}"] if gone else [])
                            + ([f"unexpected {', '.join(extra)}"] if extra else [])))
    for key, shape in expected.items():
        if tuple(state[key].shape) != shape:
            raise bad(f"`{key}` has shape {tuple(state[key].shape)}, the architecture needs "
                      f"{shape}")
        if key not in not_weights and not (state[key].is_floating_point()
                                           and bool(torch.isfinite(state[key]).all())):
            raise bad(f"`{key}` holds values that are not finite numbers")


def from_checkpoint(arch: dict[str, Any], state: dict[str, torch.Tensor],
                    bad: Callable[[str], CheckpointError]) -> EnsembleModel:
    """The model of a checked ensemble payload (`mbrl.model.load_checkpoint` has checked the
    common fields); `bad(why)` is the error for anything else wrong."""
    members = arch.get("members")
    if not (isinstance(members, int) and not isinstance(members, bool) and members >= 2):
        raise bad("`architecture.members` must be a whole number of at least 2")
    held = state.get("held")
    selected = check_input_index(state, arch["state_dim"], bad)
    if held is None or held.dtype != torch.bool:
        raise bad("`held` must be a boolean tensor")
    check_state(state, expected_shapes(arch, len(selected)), bad, ("input_index", "held"))
    if bool(held.all()):
        raise bad("`held` leaves no state entry predicted")
    if not (bool((state["in_std"] > 0).all()) and bool((state["out_std"] > 0).all())):
        raise bad("the normalisers' standard deviations must be positive")
    inputs = [i in set(selected) for i in range(arch["state_dim"])]
    model = EnsembleModel(arch["state_dim"], arch["action_dim"], arch["hidden"],
                          arch["activation"], members=members, model_inputs=inputs,
                          model_targets=(~held).tolist())
    model.load_state_dict(state)
    model.eval()
    return model


__all__ = ["LOGVAR_PENALTY", "EnsembleLinear", "EnsembleModel", "check_input_index", "check_state",
           "expected_shapes",
           "from_checkpoint", "train_ensemble"]
