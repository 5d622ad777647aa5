"""Seeding and per-process setup."""

from __future__ import annotations

import os

import numpy as np


def setup_process(threads: int | None = None) -> None:
    """Set torch's thread count once per process.

    Student networks are tiny: one thread is fastest, and two processes with two threads each
    slow each other down many-fold on a 2-core machine. ``UTSD_TORCH_THREADS`` overrides it.
    """
    import torch

    n = threads or int(os.environ.get("UTSD_TORCH_THREADS", "1"))
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)


def derive_seed(seed: int, *keys: int | str) -> int:
    """A reproducible child seed of ``seed`` for a named purpose (student, teacher, ...)."""
    words = [int(seed)] + [k if isinstance(k, int) else int.from_bytes(k.encode()[:8], "little")
                           for k in keys]
    return int(np.random.SeedSequence(words).generate_state(1)[0] & 0x7FFFFFFF)
