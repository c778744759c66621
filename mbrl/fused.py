"""The small ops around a ReLU MLP's hidden matmuls, fused into two compiled row loops.

What goes in: the folded network's arrays (`mbrl.model.FoldedNetwork`: the first layer split
into state and action parts, the last layer as (S, h), their biases) and a batch of states
(N, S) and actions (N, A), all float32 CPU arrays.
What comes out: the next states (N, S): the same affine maps and ReLUs as the folded network,
the hidden-to-hidden products left to torch (MKL's sgemm), everything else in two numba loops
over the rows, each compiled for the network's S and A (a CartPole model: S = 4, A = 1):

- `first_layer(S, A)(state, action, w, bias, out)`: ``out = relu(b + s Ws + a Wa)`` in one
  pass, each row's S + A inputs held in registers and the h1 outputs vectorised (MKL runs a
  K = 5 product far below its rate, and the eager path made three passes over the (N, h1)
  array for it: state product, action product, ReLU);
- `last_layer(S)(hidden, w, bias, state, out)`: ``out = s + (b + W relu(h))`` in one pass,
  the last hidden layer's ReLU applied as it is read, the S dot products of a row summed
  together along h.

Both round differently from MKL (float32 fused multiply-adds in the written order for the
first layer; for the last, the dot products in the vector lanes' partial sums), so values
differ from the eager path by float32 rounding only; `tests/mbrl/test_fused.py` checks both
against a float64 reference. The delta is complete before the state is added, as in the
network (a large state, ACC's position, is rounded once).

numba is an optional dependency (`pip install 'stlc[numba]'`); without it `available()` is
false and `mbrl.model` keeps the eager torch path.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

nb: Any
try:
    import numba as nb
except ImportError:  # pragma: no cover - exercised only without the extra
    nb = None

_JIT: dict[str, Any] = {"nogil": True, "cache": False, "error_model": "numpy",
                        "boundscheck": False}

Kernel = Callable[..., None]


def available() -> bool:
    """Whether numba is installed (the fused kernels can be compiled)."""
    return nb is not None


def _compile(source: str, name: str, fastmath: set[str],
             namespace: dict[str, Any] | None = None) -> Kernel:
    """`name` from `source` (generated for one S, A), compiled with these fastmath flags."""
    namespace = dict(namespace or {})
    exec(compile(source, f"<mbrl.fused.{name}>", "exec"), namespace)
    kernel: Kernel = nb.njit(fastmath=fastmath, **_JIT)(namespace[name])
    return kernel


@functools.cache
def first_layer(n_state: int, n_action: int) -> Kernel:
    """``out (N, h) = relu(bias + state (N, S) @ w[:S] + action (N, A) @ w[S:])``, w (S + A, h).

    Summed in the written order (the bias, then each input's term, as fused multiply-adds).
    """
    inputs = [f"state[r, {k}]" for k in range(n_state)] + \
             [f"action[r, {k}]" for k in range(n_action)]
    loads = "".join(f"        x{k} = {x}\n" for k, x in enumerate(inputs))
    rows = "".join(f"    w{k} = w[{k}]\n" for k in range(len(inputs)))
    terms = "".join(f" + x{k} * w{k}[j]" for k in range(len(inputs)))
    source = (
        "def first_layer(state, action, w, bias, out):\n"
        + rows
        + "    for r in range(out.shape[0]):\n"
        + loads
        + "        row = out[r]\n"
        + "        for j in range(bias.shape[0]):\n"
        + f"            v = bias[j]{terms}\n"
        + "            row[j] = v if not v < 0.0 else 0.0\n")  # NaN stays NaN, as torch.relu
    return _compile(source, "first_layer", {"contract"})


@functools.cache
def last_layer(n_state: int) -> Kernel:
    """``out (N, S) = state + (bias + relu(hidden (N, h)) @ w.T)``, w (S, h).

    The S dot products of a row are summed together, each in partial sums over the vector
    lanes (reassociated: that is what vectorises them); the bias and the state are added after,
    in that order, without reassociation.
    """
    accs = range(n_state)
    init = "".join(f"        a{o} = np.float32(0.0)\n" for o in accs)
    rows = "".join(f"    w{o} = w[{o}]\n" for o in accs)
    fmas = "".join(f"            a{o} += v * w{o}[j]\n" for o in accs)
    dot = (
        "def dots(h, " + ", ".join(f"w{o}" for o in accs) + "):\n"
        + init.replace("        ", "    ")
        + "    for j in range(h.shape[0]):\n"
        + "        v = h[j]\n"
        + "        v = v if not v < 0.0 else np.float32(0.0)\n"
        + fmas.replace("            ", "        ")
        + "    return " + ", ".join(f"a{o}" for o in accs) + ("," if n_state == 1 else "")
        + "\n")
    dots = _compile("import numpy as np\n" + dot, "dots", {"contract", "reassoc"})
    source = (
        "def last_layer(hidden, w, bias, state, out):\n"
        + rows
        + "    for r in range(out.shape[0]):\n"
        + "        d = dots(hidden[r], " + ", ".join(f"w{o}" for o in accs) + ")\n"
        + "".join(f"        out[r, {o}] = state[r, {o}] + (d[{o}] + bias[{o}])\n"
                  for o in accs))
    return _compile(source, "last_layer", {"contract"}, {"dots": dots})
