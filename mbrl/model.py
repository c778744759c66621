"""The learned dynamics: a deterministic MLP on normalised (state, action) -> normalised delta.

What goes in: a `Dataset` (states, planner-box actions, next states) and a `TrainConfig`; the
adapter's `model_action` map and `model_inputs` mask.
What comes out: a trained `DynamicsModel` whose `predict(state (N, S), action (N, A))` returns
the next state `(N, S)` in raw units, a loss history (per-epoch train and validation MSE in
normalised units), and a checkpoint file (weights, normalisers, config) that loads with
`torch.load(weights_only=True)`.

Training that never reaches a finite validation loss (a learning rate that blows up, data
that is not finite) raises `TrainingError` instead of saving a model of NaNs. A checkpoint is
read only with weights-only loading and checked against its own architecture (keys, shapes,
finite values) before any layer is built; anything else, a file carrying code included, is a
`CheckpointError` naming the file.

As in the paper: targets are `s' - s`; inputs and targets are standardised with the training
split's mean and std; the loss is the MSE; Adam on random mini-batches; the rest of the data is
a validation split. We stop early when the validation loss has not improved for `patience`
epochs and keep the best epoch's weights. Entries masked out of `model_inputs` (ACC's ever-
growing position) are not fed to the network, but their deltas are still predicted.

Inference (`predict` with autograd off: the planner's `torch.inference_mode`) runs a folded copy
of the network (`FoldedNetwork`): the input normalisation folded into the first layer's weights
and bias (masked-out state entries as zero rows, so no gather), the output unnormalisation into
the last layer's, every intermediate array (the hidden activations, the delta) written into
scratch arrays each thread keeps across calls. Fused (the default where it applies: a ReLU
network, float32 CPU tensors, numba installed, `fused=True`): the hidden-to-hidden layers
`addmm`s and everything around them two compiled row loops (`mbrl.fused`: first layer + ReLU
in one pass; ReLU + last layer + state add in another). Eager (otherwise, or `fused=False`,
`MBRL_PREDICT=eager` in the environment): every layer one `addmm` (the first two: state, then
action) with the activation applied in place. docs/planner.md has what each of these gave. It
is the same affine maps, so values differ from the unfolded network by float rounding only
(tests/mbrl/test_model.py, tests/mbrl/test_fused.py). The copy is rebuilt whenever a weight or
normaliser changes (tensor identities and version counters, read straight from the modules'
tables), so training or `load_state_dict` never leaves it stale; with autograd on, `predict`
runs the unfolded network, whose gradients reach the weights.
"""

from __future__ import annotations

import json
import os
import pickle
import threading
import time
import warnings
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from mbrl import fused as fused_kernels
from mbrl.config import ACTIVATIONS, TrainConfig
from mbrl.data import Dataset
from mbrl.ensemble import (
    EnsembleModel,
    check_input_index,
    check_state,
    from_checkpoint,
    train_ensemble,
)
from mbrl.errors import CheckpointError, TrainingError
from mbrl.fitting import centre_and_scale, fit_epochs, seeded_tensors, split
from stlc import publish

CHECKPOINT_VERSION = 1


_ACTIVATIONS: dict[str, Callable[[], nn.Module]] = {
    "relu": nn.ReLU, "tanh": nn.Tanh, "silu": nn.SiLU,
}
assert tuple(_ACTIVATIONS) == ACTIVATIONS, "mbrl.config.ACTIVATIONS must list these"

_IN_PLACE: dict[str, Callable[[torch.Tensor], torch.Tensor]] = {
    "relu": torch.relu_, "tanh": torch.tanh_,
    "silu": lambda x: torch.nn.functional.silu(x, inplace=True),
}
assert tuple(_IN_PLACE) == ACTIVATIONS


_SCRATCH = threading.local()
"""Per thread: the folded network's intermediate arrays, by (role, shape, dtype, device)."""
_SCRATCH_ENTRIES = 32  # more shapes than this in one thread: start again (a cache, not a leak)


def _scratch(role: int, shape: tuple[int, ...], like: torch.Tensor) -> torch.Tensor:
    """A tensor of `shape` this thread reuses across calls, overwritten by every call.

    Never an inference tensor (made with inference mode off), so `out=` into it works under
    `no_grad` as well as under `inference_mode`; never returned to a caller.
    """
    table: dict[tuple[Any, ...], torch.Tensor] | None = getattr(_SCRATCH, "table", None)
    if table is None:
        table = _SCRATCH.table = {}
    key = (role, shape, like.dtype, like.device)
    tensor = table.get(key)
    if tensor is None:
        if len(table) >= _SCRATCH_ENTRIES:
            table.clear()
        with torch.inference_mode(False):
            tensor = table[key] = torch.empty(shape, dtype=like.dtype, device=like.device)
    return tensor


PREDICT_DEFAULT = "fused"
"""`MBRL_PREDICT` when it is unset: ``eager`` (every layer a torch op) or ``fused``."""


def fused_default() -> bool:
    """Whether new models fuse `predict`'s small ops (`DynamicsModel.fused`): numba installed
    and the environment variable `MBRL_PREDICT` (an A/B switch for whole runs; unset:
    `PREDICT_DEFAULT`) is ``fused``."""
    choice = os.environ.get("MBRL_PREDICT", PREDICT_DEFAULT)
    if choice not in ("fused", "eager"):
        raise ValueError(f"MBRL_PREDICT must be `fused` or `eager`, not `{choice}`")
    return choice == "fused" and fused_kernels.available()


@dataclass(frozen=True)
class FoldedNetwork:
    """`DynamicsModel.predict` with the normalisers folded into the first and last layers.

    `first_state` (S, h1) and `first_action` (A, h1) are the first layer's weights, transposed,
    divided by the input std (zero rows for state entries the network does not see);
    `first_bias` absorbs `-W mean/std`. `hidden` holds the (weight, bias) of the layers between;
    `last` (S, h) and `last_bias` (S,) carry the output std and mean.
    """

    first_state: torch.Tensor
    first_action: torch.Tensor
    first_bias: torch.Tensor
    hidden: tuple[tuple[torch.Tensor, torch.Tensor], ...]
    last: torch.Tensor
    last_bias: torch.Tensor
    activation: Callable[[torch.Tensor], torch.Tensor]
    fused: bool = False
    """ReLU, numba installed and asked for: `predict` runs `mbrl.fused`'s loops on float32 CPU
    inputs (`predict_eager` otherwise)"""

    def predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        if self.fused and state.dtype == torch.float32 and state.device.type == "cpu":
            return self.predict_fused(state, action)
        return self.predict_eager(state, action)

    def predict_fused(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """First layer + ReLU, then ReLU + last layer + state add, as two numba loops over the
        rows; the hidden-to-hidden layers between them torch `addmm`s (MKL)."""
        n, s = state.shape
        x = state.numpy() if state.is_contiguous() else state.contiguous().numpy()
        u = action.numpy() if action.is_contiguous() else action.contiguous().numpy()
        first = self.first_state.shape[1]
        h = _scratch(1, (n, first), state)
        fused_kernels.first_layer(s, u.shape[1])(x, u, self._first_block(), self.first_bias
                                                 .numpy(), h.numpy())
        for i, (weight, bias) in enumerate(self.hidden):
            h = torch.addmm(bias, h, weight.t(), out=_scratch(2 + i, (n, weight.shape[0]), state))
            if i + 1 < len(self.hidden):
                h.relu_()
        # the last hidden layer's ReLU is applied as the last loop reads it (a second ReLU of
        # the first layer's output, where there is no hidden layer, changes nothing)
        out = state.new_empty((n, s))
        fused_kernels.last_layer(s)(h.numpy(), self.last.numpy(), self.last_bias.numpy(), x,
                                    out.numpy())
        return out

    def _first_block(self) -> np.ndarray:
        """The first layer's (S + A, h1) weights as one array, for `mbrl.fused.first_layer`."""
        block: np.ndarray | None = self.__dict__.get("_block")
        if block is None:
            block = torch.cat([self.first_state, self.first_action]).numpy()
            object.__setattr__(self, "_block", block)  # frozen: a cache, not a field
        return block

    def predict_eager(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Every layer a torch `addmm`, the activation in place (any activation, any device)."""
        # Every intermediate goes into this thread's scratch arrays (`out=`); only the result
        # is a new tensor. The first layer stays two products (state, then action): one
        # `addmm` on an (N, S + A) block sums in another order, and that rounding alone changed
        # most fixed-seed plans (docs/planner.md).
        n, s = state.shape
        h = torch.addmm(self.first_bias, state, self.first_state,
                        out=_scratch(1, (n, self.first_state.shape[1]), state))
        h = self.activation(h.addmm_(action, self.first_action))
        for i, (weight, bias) in enumerate(self.hidden):
            h = self.activation(torch.addmm(bias, h, weight.t(),
                                            out=_scratch(2 + i, (n, weight.shape[0]), state)))
        # (S, N) = W h^T + b: as fast as `h W^T` with W a transposed view, 2-3x faster than with
        # a contiguous W^T (MKL's narrow-output case, docs/planner.md). The delta is complete
        # before the state is added, as in the network, so a large state (ACC's position) is
        # rounded once.
        delta = torch.addmm(self.last_bias[:, None], self.last, h.t(),
                            out=_scratch(-1, (self.last.shape[0], n), state))
        # into a row-major result: left to itself, `add` would follow delta^T's column-major
        # layout whenever the state is the planner's expanded start state, and keep it after
        return torch.add(state, delta.t(), out=state.new_empty((n, s)))


class DynamicsModel(nn.Module):
    """`predict(s, a) = s + unnormalise(mlp(normalise([s[inputs], a])))`."""

    input_index: torch.Tensor
    in_mean: torch.Tensor
    in_std: torch.Tensor
    out_mean: torch.Tensor
    out_std: torch.Tensor

    fused: bool
    """`predict` (autograd off) runs `mbrl.fused`'s compiled loops around the hidden matmuls
    where it can (ReLU, float32, CPU); default: `fused_default()`."""

    def __init__(self, state_dim: int, action_dim: int, hidden: Sequence[int] = (200, 200),
                 activation: str = "relu", model_inputs: Sequence[bool] | None = None) -> None:
        super().__init__()
        self.fused = fused_default()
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
        """Next state in raw units, `(N, S)`, for states `(N, S)` and model actions `(N, A)`.

        With autograd off and the weights' dtype, the folded network (`folded`); otherwise the
        layers as trained.
        """
        action = action.to(state.dtype)
        if not torch.is_grad_enabled() and state.dtype == self.in_mean.dtype and self.hidden:
            return self.folded().predict(state, action)
        return self.unfolded_predict(state, action)

    def unfolded_predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """`predict` through the normalisers and `net` as trained (the reference)."""
        x = (self.inputs(state, action.to(state.dtype)) - self.in_mean) / self.in_std
        return state + self.forward(x) * self.out_std + self.out_mean

    def folded(self) -> FoldedNetwork:
        """The network with its normalisers folded in, rebuilt when any weight or buffer has
        changed since the last call (by identity or version counter)."""
        # an inference tensor has no version counter (and cannot change outside inference mode)
        key = (self.fused, *((id(t), -1 if t.is_inference() else t._version)
                             for t in self._tensors()))
        cached = self.__dict__.get("_folded")
        if cached is not None and cached[0] == key:
            folded: FoldedNetwork = cached[1]
            return folded
        with torch.inference_mode(False), torch.no_grad():
            folded = self._fold()
        self.__dict__["_folded"] = (key, folded)  # not a module attribute: never in state_dict
        return folded

    def _tensors(self) -> list[torch.Tensor]:
        """Every parameter and buffer, as `parameters()` and `buffers()` list them, read from
        the modules' own tables: the generic walk cost ~35 µs a `predict` on an idle core, a
        tenth of a 2x64 control step (docs/planner.md)."""
        modules = [self, *self._modules.values(), *self.net._modules.values()]
        return [t for m in modules if m is not None
                for t in (*m._parameters.values(), *m._buffers.values()) if t is not None]

    def _fold(self) -> FoldedNetwork:
        linears = [m for m in self.net if isinstance(m, nn.Linear)]
        first, last = linears[0], linears[-1]
        n_state = self.input_index.numel()
        weight = first.weight / self.in_std  # W diag(1/std)
        bias = first.bias - weight @ self.in_mean  # W ((x - mean)/std) = (W/std) x - W mean/std
        first_state = weight.new_zeros(self.state_dim, weight.shape[0])
        first_state[self.input_index] = weight[:, :n_state].t()
        return FoldedNetwork(
            first_state=first_state,
            first_action=weight[:, n_state:].t().contiguous(),
            first_bias=bias.clone(),
            hidden=tuple((m.weight.detach().clone(), m.bias.detach().clone())
                         for m in linears[1:-1]),
            last=(last.weight * self.out_std[:, None]).contiguous(),
            last_bias=last.bias * self.out_std + self.out_mean,
            activation=_IN_PLACE[self.activation],
            fused=self.fused and self.activation == "relu" and fused_kernels.available())

    def set_normalisers(self, inputs: torch.Tensor, deltas: torch.Tensor,
                        robust: bool = False) -> None:
        """Centre and scale from the training split (`mbrl.fitting.centre_and_scale`: mean
        and standard deviation, or with `robust` median and 1.4826 x MAD)."""
        for data, mean, std in ((inputs, self.in_mean, self.in_std),
                                (deltas, self.out_mean, self.out_std)):
            centre, scale = centre_and_scale(data, robust)
            mean.copy_(centre)
            std.copy_(scale)

    def hold_entries(self, held: torch.Tensor) -> None:
        """Predict no change for the state entries `held` marks: their output rows and
        offsets become exact zeros, so `predict` keeps them at their current value."""
        last = [m for m in self.net if isinstance(m, nn.Linear)][-1]
        with torch.no_grad():
            last.weight[held] = 0.0
            last.bias[held] = 0.0
            self.out_mean[held] = 0.0


@dataclass
class TrainResult:
    model: DynamicsModel | EnsembleModel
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
                model_targets: Sequence[bool] | None = None,
                progress: bool = True) -> TrainResult:
    """Fit a `DynamicsModel` to `dataset` (Adam on the MSE of normalised deltas).

    `model_targets` (one flag per state entry; default all) says which deltas the loss
    covers; the others are held (`DynamicsModel.hold_entries`): the model predicts no change
    there, and their outliers cannot pull the fit. Raises `TrainingError` when no epoch
    reaches a finite validation loss.
    """
    if len(dataset) < 2:
        raise ValueError("the dataset needs at least two transitions")
    if config.ensemble > 1:  # a probabilistic ensemble (PETS), `mbrl.ensemble`
        return TrainResult(*train_ensemble(dataset, config, model_action=model_action,
                                           model_inputs=model_inputs,
                                           model_targets=model_targets, progress=progress))
    started = time.perf_counter()
    generator, states, actions, deltas = seeded_tensors(dataset, config, model_action)

    model = DynamicsModel(states.shape[1], actions.shape[1], config.hidden, config.activation,
                          model_inputs)
    raw_in = model.inputs(states, actions)
    val_idx, train_idx = split(len(states), config, generator)
    model.set_normalisers(raw_in[train_idx], deltas[train_idx], config.normalise == "robust")
    x = (raw_in - model.in_mean) / model.in_std
    y = (deltas - model.out_mean) / model.out_std
    targets = _target_columns(model_targets, states.shape[1])
    if targets is not None:  # the loss sees only the predicted entries
        y = y[:, targets]
    x_train, y_train, x_val, y_val = x[train_idx], y[train_idx], x[val_idx], y[val_idx]

    def output(batch: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = model(batch)
        return out if targets is None else out[:, targets]

    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr,
                                 weight_decay=config.weight_decay)

    def train_epoch() -> float:
        perm = torch.randperm(len(x_train), generator=generator)
        total = 0.0
        for start in range(0, len(perm), config.batch_size):
            batch = perm[start:start + config.batch_size]
            loss = torch.mean((output(x_train[batch]) - y_train[batch]) ** 2)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()  # type: ignore[no-untyped-call]
            optimiser.step()
            total += loss.item() * len(batch)
        return total / len(x_train)

    def validate() -> float:
        return float(torch.mean((output(x_val) - y_val) ** 2))

    train_curve, val_curve, best_epoch = fit_epochs(model, config, train_epoch, validate,
                                                    progress)
    if targets is not None:
        model.hold_entries(~torch.as_tensor(list(model_targets or []), dtype=torch.bool))
    model.eval()
    with torch.no_grad():
        pred = model.predict(states[val_idx], actions[val_idx])
        truth = states[val_idx] + deltas[val_idx]
        rmse = torch.sqrt(torch.mean((pred - truth) ** 2, dim=0))
    return TrainResult(model, train_curve, val_curve, best_epoch,
                       time.perf_counter() - started, [float(r) for r in rmse])


def _target_columns(model_targets: Sequence[bool] | None, state_dim: int) -> torch.Tensor | None:
    """The predicted entries' indices, or None when every entry is predicted (the loss is then
    computed exactly as without the option)."""
    if model_targets is None or all(model_targets):
        if model_targets is not None and len(model_targets) != state_dim:
            raise ValueError("model_targets must have one entry per state dimension")
        return None
    mask = torch.as_tensor(list(model_targets), dtype=torch.bool)
    if mask.shape != (state_dim,):
        raise ValueError("model_targets must have one entry per state dimension")
    if not bool(mask.any()):
        raise ValueError("model_targets leaves no state entry to predict")
    return torch.nonzero(mask).reshape(-1)


def checkpoint_writer(model: DynamicsModel | EnsembleModel,
                      metadata: dict[str, Any]) -> Callable[[Path], None]:
    """`write(path)` saving weights + normalisers (buffers) + the architecture, in plain types
    for weights_only (for `stlc.files.publish` and `mbrl.outputs.publish_stage`)."""
    architecture = model.architecture() if isinstance(model, EnsembleModel) else {
        "state_dim": model.state_dim, "action_dim": model.action_dim,
        "hidden": list(model.hidden), "activation": model.activation}
    payload = {
        "version": CHECKPOINT_VERSION,
        "state_dict": model.state_dict(),
        "architecture": architecture,
        # JSON keeps the metadata to types `weights_only` accepts, whatever the caller put in
        "metadata": json.dumps(metadata),
    }
    return lambda path: torch.save(payload, path)


def save_checkpoint(model: DynamicsModel | EnsembleModel, path: str | Path, *,
                    metadata: dict[str, Any],
                    overwrite: bool = False) -> Path:
    """Write the checkpoint atomically (`stlc.files.publish`): without `overwrite` an existing
    file is never replaced (`OutputError`), and of two concurrent writers exactly one wins."""
    path = Path(path)
    publish(path, checkpoint_writer(model, metadata), overwrite=overwrite)
    return path


_CODE_MARKERS = ("Unsupported global", "unsupported GLOBAL", "call reduce")
"""phrases of torch's weights-only refusals that mean the pickle names a callable (code)"""
_CODE_OPCODES = frozenset({"GLOBAL", "STACK_GLOBAL", "INST", "OBJ", "REDUCE", "NEWOBJ",
                           "NEWOBJ_EX"})


def _raw_pickle_has_code(path: Path, limit: int = 1 << 24) -> bool:
    """Whether `path` is a bare pickle (not torch's zip) whose opcodes import or call
    something; read with `pickletools.genops`, which decodes and never executes."""
    import pickletools

    try:
        with open(path, "rb") as fh:
            raw = fh.read(limit)
        return any(op.name in _CODE_OPCODES for op, _, _ in pickletools.genops(raw))
    except Exception:  # not a pickle at all (random bytes): no code found
        return False


MAX_CHECKPOINT_BYTES = 1 << 30
"""what a checkpoint's records may declare in all (1 GiB: a model of eight 4096-wide hidden
layers is half of it); more is refused before `torch.load` reads anything"""
MAX_PICKLE_BYTES = 16 << 20
"""its pickle (the tables and the metadata, not the tensors: a few KiB) and a file that is no
zip at all (`save_checkpoint` writes only zips)"""


def _check_declared_size(path: Path) -> bool:
    """Refuse a checkpoint whose headers declare more than a model of ours holds, before
    anything is read or inflated: the file's size, then its zip's central directory (every
    record's size and the pickle's). Returns whether it is a zip (one torch can map)."""
    def refuse(declared: int, cap: int, what: str) -> CheckpointError:
        return CheckpointError(f"`{path}`: not a model checkpoint: {what} {declared} bytes, "
                               f"more than a dynamics model of mbrl holds ({cap})")

    size = path.stat().st_size
    if size > MAX_CHECKPOINT_BYTES:
        raise refuse(size, MAX_CHECKPOINT_BYTES, "the file is")
    if not zipfile.is_zipfile(path):
        if size > MAX_PICKLE_BYTES:
            raise refuse(size, MAX_PICKLE_BYTES, "the file is no zip and is")
        return False
    with zipfile.ZipFile(path) as archive:
        infos = archive.infolist()
    declared = sum(info.file_size for info in infos)
    if declared > MAX_CHECKPOINT_BYTES:
        raise refuse(declared, MAX_CHECKPOINT_BYTES, "its records declare")
    pickled = max((i.file_size for i in infos if i.filename.endswith(".pkl")), default=0)
    if pickled > MAX_PICKLE_BYTES:
        raise refuse(pickled, MAX_PICKLE_BYTES, "its pickle declares")
    return True


def _read_payload(path: Path) -> Any:
    try:
        if not path.is_file():
            raise CheckpointError(f"no model at `{path}`" if not path.exists()
                                  else f"`{path}` is not a regular file")
        mappable = _check_declared_size(path)
        with warnings.catch_warnings():  # torch warns about pickle protocols of odd files
            warnings.simplefilter("ignore")
            # mapped, not read: a tensor the checks below refuse (one too many, or too large)
            # never takes memory
            return torch.load(path, map_location="cpu", weights_only=True, mmap=mappable)
    except CheckpointError:
        raise
    except pickle.UnpicklingError as exc:
        # torch's own message advises turning the check off; we never pass that on
        if any(word in str(exc) for word in _CODE_MARKERS) or _raw_pickle_has_code(path):
            raise CheckpointError(f"`{path}`: refused: the file contains code (a pickled "
                                  "object), not just weights") from None
        raise CheckpointError(f"`{path}`: not a model checkpoint (not a PyTorch file, or "
                              "damaged)") from None
    except OSError as exc:
        raise CheckpointError(f"cannot read `{path}`: {exc.strerror or exc}") from None
    except Exception:  # torch.load on a damaged file: EOFError, RuntimeError (zip), ...
        raise CheckpointError(f"`{path}`: not a model checkpoint (empty, truncated or "
                              "damaged)") from None


def _expected_shapes(arch: dict[str, Any], n_selected: int) -> dict[str, tuple[int, ...]]:
    """The state_dict shapes of `DynamicsModel(**arch)` feeding `n_selected` state inputs."""
    state_dim, action_dim, hidden = arch["state_dim"], arch["action_dim"], arch["hidden"]
    n_in = n_selected + action_dim
    shapes: dict[str, tuple[int, ...]] = {}
    width = n_in
    for i, h in enumerate([*hidden, state_dim]):
        shapes[f"net.{2 * i}.weight"] = (h, width)
        shapes[f"net.{2 * i}.bias"] = (h,)
        width = h
    shapes.update({"input_index": (n_selected,), "in_mean": (n_in,), "in_std": (n_in,),
                   "out_mean": (state_dim,), "out_std": (state_dim,)})
    return shapes


def _is_count(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 1


def _check_payload(payload: Any, where: str) -> tuple[dict[str, Any], dict[str, torch.Tensor],
                                                      list[bool] | None, dict[str, Any]]:
    """(architecture, state_dict, model_inputs mask, metadata), or `CheckpointError`; the
    mask is None for an ensemble's payload, whose state `mbrl.ensemble.from_checkpoint`
    checks."""
    bad = _bad(where)

    if not isinstance(payload, dict):
        raise bad(f"it holds a {type(payload).__name__}, not a table")
    missing = [k for k in ("version", "state_dict", "architecture", "metadata")
               if k not in payload]
    if missing:
        raise bad("missing " + ", ".join(f"`{k}`" for k in missing))
    if payload["version"] != CHECKPOINT_VERSION:
        raise bad(f"format version {payload['version']!r}; this mbrl reads "
                  f"{CHECKPOINT_VERSION}")
    arch, state = payload["architecture"], payload["state_dict"]
    if not isinstance(arch, dict) or not isinstance(state, dict) \
            or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise bad("`architecture` and `state_dict` must be tables (of tensors)")
    if not (_is_count(arch.get("state_dim")) and _is_count(arch.get("action_dim"))
            and isinstance(arch.get("hidden"), list)
            and all(_is_count(h) for h in arch["hidden"])):
        raise bad("`architecture` needs positive integers `state_dim`, `action_dim` and a "
                  "list `hidden`")
    if arch.get("activation") not in ACTIVATIONS:
        raise bad(f"unknown activation `{arch.get('activation')}` (known: "
                  f"{', '.join(ACTIVATIONS)})")
    if "members" in arch:  # a probabilistic ensemble (`mbrl.ensemble`)
        return arch, state, None, _metadata(payload, bad)
    selected = check_input_index(state, arch["state_dim"], bad)
    check_state(state, _expected_shapes(arch, len(selected)), bad, ("input_index",))
    if not (bool((state["in_std"] > 0).all()) and bool((state["out_std"] > 0).all())):
        raise bad("the normalisers' standard deviations must be positive")
    metadata = _metadata(payload, bad)
    mask = [i in set(selected) for i in range(arch["state_dim"])]
    return arch, state, mask, metadata


def _bad(where: str) -> Callable[[str], CheckpointError]:
    def bad(why: str) -> CheckpointError:
        return CheckpointError(f"{where}: not a dynamics model checkpoint: {why}")
    return bad


def _metadata(payload: dict[str, Any], bad: Callable[[str], CheckpointError]) -> dict[str, Any]:
    try:
        metadata = json.loads(payload["metadata"])
    except (TypeError, ValueError):
        raise bad("`metadata` is not a JSON string") from None
    if not isinstance(metadata, dict):
        raise bad("`metadata` is not a JSON object")
    return metadata


def load_checkpoint(path: str | Path) -> tuple[DynamicsModel | EnsembleModel, dict[str, Any]]:
    """The model (in eval mode) and the metadata saved with it: a `DynamicsModel`, or an
    `mbrl.ensemble.EnsembleModel` for a checkpoint whose architecture has `members`.

    Read with `torch.load(weights_only=True)` only; a file that is not a checkpoint written by
    `save_checkpoint` (or one that carries code) raises `CheckpointError`.
    """
    path = Path(path)
    arch, state, mask, metadata = _check_payload(_read_payload(path), f"`{path}`")
    if mask is None:
        return from_checkpoint(arch, state, _bad(f"`{path}`")), metadata
    model = DynamicsModel(arch["state_dim"], arch["action_dim"], arch["hidden"],
                          arch["activation"], mask)
    model.load_state_dict(state)
    model.eval()
    return model, metadata


def config_dict(config: TrainConfig) -> dict[str, Any]:
    return asdict(config)


__all__ = ["CheckpointError", "DynamicsModel", "FoldedNetwork", "TrainConfig", "TrainResult",
           "TrainingError", "checkpoint_writer", "load_checkpoint", "save_checkpoint",
           "train_model"]
