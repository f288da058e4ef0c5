"""Shared test set-up: the thread policy (two torch threads, idle OpenMP threads asleep), before torch loads."""

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import torch  # noqa: E402

torch.set_num_threads(2)
