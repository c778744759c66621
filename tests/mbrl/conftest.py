"""Shared set-up for the mbrl tests: one torch thread (the models are tiny and the CI box has two
cores shared with xdist workers; more threads only add synchronisation)."""

import torch

torch.set_num_threads(1)
