"""The C heap of a long training process: return what glibc has freed, at the right cost.

A teacher's training round allocates and frees many mid-sized blocks (observation batches,
rollouts, evaluation arrays). glibc serves blocks below its mmap threshold from its heap, and
raises that threshold as mmapped blocks are freed (up to 32 MB), so that mid-sized blocks soon
all come from the heap; on Lunar-Lander the space they free between the Box2D environments'
small, long-lived blocks is free but still resident.

Two settings, measured per domain in one run (``python benchmarks/training_memory.py``;
docs/results.md, "Performance"):

- :func:`trim_heap` after every teacher step hands the heap's free pages back to the system
  (``malloc_trim(0)``): milliseconds a step, no measured cost; ``UTSD_MALLOC_TRIM=0`` turns it
  off.
- A fixed mmap threshold (:func:`configure_heap`; a domain's ``heap: {mmap_threshold: N}`` in
  its ``family.yaml``, or ``UTSD_MALLOC_MMAP_THRESHOLD``) serves blocks of N bytes and more by
  mmap once the heap's free top is used up, so they do not stay in the heap, but pays fresh,
  zeroed pages for them at every allocation. Lunar-Lander keeps 64 KiB: 0.93x the process time
  and 0.95x the peak of glibc's own threshold. On Bit-Flipping, whose students' arrays are
  nearly all such blocks, the same setting (utsd's default for every domain until 2026-12-25)
  made a PAIRED round take 1.56x the process time of glibc's own, a quarter to a third of it in
  the kernel, for the same training; that domain leaves glibc's threshold alone.

Off glibc (macOS, musl) both are no-ops.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
import resource

from utsd.errors import UTSDError

#: glibc's ``M_MMAP_THRESHOLD`` parameter of ``mallopt``.
M_MMAP_THRESHOLD = -3


@functools.cache
def _glibc():
    """The process's C library where it has glibc's ``mallopt``."""
    try:
        lib = ctypes.CDLL(ctypes.util.find_library("c") or None)
    except OSError:
        return None
    return lib if hasattr(lib, "mallopt") else None


def _trim_enabled() -> bool:
    """``UTSD_MALLOC_TRIM``: 1 (the default) or 0, else one clear error."""
    text = os.environ.get("UTSD_MALLOC_TRIM", "1")
    if text not in ("0", "1"):
        raise UTSDError(f"UTSD_MALLOC_TRIM must be 1 (trim, the default) or 0, not {text!r}")
    return text == "1"


def configure_heap(threshold: int | None = None) -> bool:
    """Fix glibc's mmap threshold at ``threshold`` bytes (a domain's ``heap.mmap_threshold``;
    None or 0: leave glibc's own dynamic one); ``UTSD_MALLOC_MMAP_THRESHOLD`` overrides it
    (0: glibc's own). Whether a threshold was set: once set, glibc's dynamic threshold is off
    for the rest of the process. Also checks ``UTSD_MALLOC_TRIM`` once, so that a bad value
    stops a command at its start."""
    _trim_enabled()
    text = os.environ.get("UTSD_MALLOC_MMAP_THRESHOLD")
    if text is None:
        text = str(threshold or 0)
    try:
        value = int(text)
    except ValueError:
        raise UTSDError(
            f"UTSD_MALLOC_MMAP_THRESHOLD must be a whole number of bytes (0: glibc's own), "
            f"not {text!r}"
        ) from None
    lib = _glibc()
    if lib is None or value <= 0:
        return False
    return bool(lib.mallopt(M_MMAP_THRESHOLD, value))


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


def proc_status_mib(*keys: str, pid: int | str = "self") -> dict[str, float] | None:
    """Memory lines of ``/proc/<pid>/status`` in MiB, e.g. ``proc_status_mib("VmRSS",
    "VmHWM")`` -> ``{"VmRSS": 412.3, "VmHWM": 530.1}`` (the kernel reports KiB); None where
    there is no such file (off Linux, or the process has ended). VmHWM is the peak resident
    set of that process alone: ``getrusage``'s ru_maxrss survives fork + exec, so a spawned
    worker would report its parent's peak if that was larger. For benchmarks and tests."""
    wanted = set(keys)
    found: dict[str, float] = {}
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                name, _, rest = line.partition(":")
                if name in wanted:
                    found[name] = int(rest.split()[0]) / 1024
    except (OSError, ValueError, IndexError):
        return None
    return found


def peak_rss_mib() -> float:
    """This process's peak resident memory in MiB: Linux's VmHWM (a spawned worker's own
    peak; :func:`proc_status_mib`), else ``getrusage``'s ru_maxrss (KiB on Linux)."""
    status = proc_status_mib("VmHWM")
    if status:
        return status["VmHWM"]
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def trim_heap() -> bool:
    """Hand the free pages of glibc's heap back to the system (``malloc_trim(0)``: the free
    top of the heap, and every whole free page inside it); whether any memory was released.
    Teacher MDPs call it after every step: it takes milliseconds, and a step trains students
    for seconds to minutes. ``UTSD_MALLOC_TRIM=0`` turns it off; off glibc it is a no-op."""
    lib = _glibc()
    if not _trim_enabled() or lib is None or not hasattr(lib, "malloc_trim"):
        return False
    return bool(lib.malloc_trim(0))
