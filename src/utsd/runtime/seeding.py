"""Seeding and per-process setup."""

from __future__ import annotations

import os

import numpy as np


def setup_process(threads: int | None = None) -> None:
    """Set torch's thread count once per process, and flush denormal floats to zero.

    Student networks are tiny: one thread is fastest, and two processes with two threads each
    slow each other down many-fold on a 2-core machine. ``UTSD_TORCH_THREADS`` overrides it.
    Adam's first moment of a weight whose gradient is often exactly zero (a dead ReLU unit, a
    Q-value of an action not taken) decays by β₁ = 0.9 a step into the denormal range, where
    every arithmetic operation on it is many times slower on x86 CPUs; flushing them to zero
    (values below 1.2e-38) changes no result that matters and made DQN students 1.25× faster.
    glibc's mmap threshold is left as glibc sets it unless ``UTSD_MALLOC_MMAP_THRESHOLD`` fixes
    it (:func:`~utsd.runtime.memory.configure_heap`).
    """
    import torch

    from utsd.runtime.memory import configure_heap

    configure_heap()

    n = threads or int(os.environ.get("UTSD_TORCH_THREADS", "1"))
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
    torch.set_flush_denormal(True)


def derive_seed(seed: int, *keys: int | str) -> int:
    """A reproducible child seed of ``seed`` for a named purpose (student, teacher, ...)."""
    words = [int(seed)] + [
        k if isinstance(k, int) else int.from_bytes(k.encode()[:8], "little") for k in keys
    ]
    return int(np.random.SeedSequence(words).generate_state(1)[0] & 0x7FFFFFFF)
