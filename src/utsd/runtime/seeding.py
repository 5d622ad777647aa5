"""Seeding and per-process setup."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
from collections.abc import Callable, Iterator, Mapping
from typing import Any, TypeVar

import numpy as np

F = TypeVar("F", bound=Callable[..., Any])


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


#: The seeding scheme of new runs: every key of :func:`derive_seed` hashed whole.
SEEDING = 2
#: The scheme of a config, session or file that names none: records made before schemes were
#: versioned used it, and keep it so that they rerun exactly.
LEGACY_SEEDING = 1
SEEDING_SCHEMES = {
    1: "a string key's first 8 bytes only (records made before seeding schemes)",
    2: "every key hashed whole, with its type and length",
}
#: Overrides the scheme of runs that are not given one (``utsd run`` without ``--config``,
#: ``train-teacher``, ``validation-set``, ``fixed-search``): ``UTSD_SEEDING=1`` reruns a
#: record of one of them made before schemes were versioned.
SEEDING_ENV = "UTSD_SEEDING"

_scheme: int | None = None


def check_seeding(value: Any, source: str = "seeding") -> int:
    """``value`` as a seeding scheme (one of :data:`SEEDING_SCHEMES`), else a UTSDError."""
    from utsd.errors import UTSDError

    if isinstance(value, str) and value.strip().isdigit():
        value = int(value.strip())
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        value = None
    if value not in SEEDING_SCHEMES:
        raise UTSDError(
            f"{source}: unknown seeding scheme; choose one of: "
            + "; ".join(f"{k} ({text})" for k, text in SEEDING_SCHEMES.items())
        )
    return int(value)


def default_seeding() -> int:
    """The scheme a new run gets where nothing names one: :data:`SEEDING`, or ``UTSD_SEEDING``."""
    raw = os.environ.get(SEEDING_ENV, "").strip()
    return check_seeding(raw, SEEDING_ENV) if raw else SEEDING


def recorded_seeding(record: Mapping[str, Any] | None, source: str = "seeding") -> int:
    """The scheme a stored config, session or file was made with: its ``seeding`` key, and
    :data:`LEGACY_SEEDING` where it has none."""
    if not isinstance(record, Mapping) or record.get("seeding") is None:
        return LEGACY_SEEDING
    return check_seeding(record["seeding"], source)


def seeding_scheme() -> int:
    """The scheme :func:`derive_seed` uses in this process now."""
    return _scheme if _scheme is not None else default_seeding()


def set_seeding_scheme(scheme: int | None) -> None:
    """Make ``scheme`` this process's (None: back to :func:`default_seeding`). Each command
    sets it once from its resolved config; executors hand it to their workers with each job."""
    global _scheme
    _scheme = None if scheme is None else check_seeding(scheme)


@contextlib.contextmanager
def using_seeding(scheme: int | None) -> Iterator[int]:
    """Use ``scheme`` inside the block (None: keep the current one), then restore the scheme
    that was in force before."""
    global _scheme
    before = _scheme
    if scheme is not None:
        set_seeding_scheme(scheme)
    try:
        yield seeding_scheme()
    finally:
        _scheme = before


def seeded_by_config(fn: F) -> F:
    """Run ``fn(config, ...)`` under ``config.seeding``'s scheme (an entry point: ``utsd run``,
    ``compare``, ``transfer``), restoring the process's scheme afterwards."""

    @functools.wraps(fn)
    def wrapper(config: Any, *args: Any, **kwargs: Any) -> Any:
        with using_seeding(getattr(config, "seeding", None)):
            return fn(config, *args, **kwargs)

    return wrapper  # type: ignore[return-value]


def _key_bytes(key: int | str) -> bytes:
    """One key, typed and length-prefixed, so that no two key tuples encode alike."""
    if isinstance(key, str):
        tag, data = b"s", key.encode("utf-8")
    elif isinstance(key, (int, np.integer)) and not isinstance(key, (bool, np.bool_)):
        tag, data = b"i", str(int(key)).encode("ascii")
    else:
        raise TypeError(f"derive_seed keys are ints and strings, not {type(key).__name__}")
    return tag + len(data).to_bytes(4, "little") + data


def derive_seed(seed: int, *keys: int | str) -> int:
    """A reproducible child seed of ``seed`` for a named purpose (student, teacher, ...), in
    [0, 2³¹), under the process's seeding scheme (:func:`seeding_scheme`).

    Scheme 2 hashes the seed and every key whole (SHA-256 of their typed, length-prefixed
    bytes), so different purposes cannot share a seed by construction. Scheme 1, that of
    records made before schemes were versioned, kept only a string key's first 8 bytes
    ("transfer" and "transfer-run" gave one seed); it is kept so those records rerun exactly.
    """
    from utsd.errors import UTSDError

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise UTSDError(f"seed={seed!r} must be a non-negative integer")
    if seeding_scheme() == LEGACY_SEEDING:
        words = [int(seed)] + [
            k if isinstance(k, int) else int.from_bytes(k.encode()[:8], "little") for k in keys
        ]
        return int(np.random.SeedSequence(words).generate_state(1)[0] & 0x7FFFFFFF)
    data = b"utsd-seed/2" + b"".join(_key_bytes(k) for k in (int(seed), *keys))
    return int.from_bytes(hashlib.sha256(data).digest()[:4], "little") & 0x7FFFFFFF
