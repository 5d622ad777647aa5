"""The C heap of a long training process: keep glibc from holding memory it has freed.

A teacher's training round on Lunar-Lander allocates and frees many mid-sized blocks
(observation batches, rollouts, evaluation arrays) between the Box2D environments' small,
long-lived ones. glibc serves blocks below its mmap threshold from its heap, and raises that
threshold as mmapped blocks are freed (up to 32 MB), so that mid-sized blocks soon all come from
the heap; the space they free between live small blocks can then neither be returned nor always
reused, and the heap grows: in a small meta training of 16 DQN 128x128 students more than half
of it was free (``malloc_stats``). A fixed threshold of 64 KiB serves those blocks
by mmap, returned to the system when freed: it changes no number and, measured in one run with
glibc's default (``python benchmarks/training_memory.py``; docs/results.md, "Performance"),
lowers the peak at the same process time. Off glibc (macOS, musl) it is a no-op.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os

from utsd.errors import UTSDError

#: glibc's ``M_MMAP_THRESHOLD`` parameter of ``mallopt``.
M_MMAP_THRESHOLD = -3
#: Blocks of this many bytes and more are mmapped (``UTSD_MALLOC_MMAP_THRESHOLD`` overrides
#: it; 0 keeps glibc's own dynamic threshold).
DEFAULT_MMAP_THRESHOLD = 64 * 1024


@functools.cache
def _glibc():
    """The process's C library where it has glibc's ``mallopt``."""
    try:
        lib = ctypes.CDLL(ctypes.util.find_library("c") or None)
    except OSError:
        return None
    return lib if hasattr(lib, "mallopt") else None


def configure_heap() -> bool:
    """Set glibc's mmap threshold (:data:`DEFAULT_MMAP_THRESHOLD` unless
    ``UTSD_MALLOC_MMAP_THRESHOLD`` says otherwise); whether it was set."""
    text = os.environ.get("UTSD_MALLOC_MMAP_THRESHOLD", str(DEFAULT_MMAP_THRESHOLD))
    try:
        threshold = int(text)
    except ValueError:
        raise UTSDError(
            f"UTSD_MALLOC_MMAP_THRESHOLD must be a whole number of bytes (0: glibc's own), "
            f"not {text!r}"
        ) from None
    lib = _glibc()
    if lib is None or threshold <= 0:
        return False
    return bool(lib.mallopt(M_MMAP_THRESHOLD, threshold))


class _MallInfo2(ctypes.Structure):
    """glibc's ``struct mallinfo2`` (glibc 2.33 and later)."""

    _fields_ = [
        (name, ctypes.c_size_t)
        for name in (
            *("arena", "ordblks", "smblks", "hblks", "hblkhd"),
            *("usmblks", "fsmblks", "uordblks", "fordblks", "keepcost"),
        )
    ]


def heap_info() -> dict[str, int] | None:
    """glibc's heap now, in bytes: ``arena`` (the heap's size), ``in_use`` (allocated from it),
    ``free`` (free in it) and ``mmapped`` (blocks served by mmap); None off glibc or before
    2.33 (no ``mallinfo2``). For benchmarks and tests of what a process keeps."""
    lib = _glibc()
    if lib is None or not hasattr(lib, "mallinfo2"):
        return None
    lib.mallinfo2.restype = _MallInfo2
    info = lib.mallinfo2()
    return {
        "arena": int(info.arena),
        "in_use": int(info.uordblks),
        "free": int(info.fordblks),
        "mmapped": int(info.hblkhd),
    }
