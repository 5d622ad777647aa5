"""glibc heap settings of long training processes (runtime/memory.py)."""

import subprocess
import sys

import pytest

from utsd.errors import UTSDError
from utsd.runtime.memory import _glibc, configure_heap

needs_glibc = pytest.mark.skipif(_glibc() is None, reason="glibc's mallopt is not available")

# In a fresh process: how many mmapped blocks one 100 KB malloc adds (glibc starts with a
# 128 KB threshold, so by default none; with utsd's 64 KiB threshold, one).
PROBE = """
import ctypes, sys
class Info(ctypes.Structure):
    _fields_ = [(n, ctypes.c_int) for n in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
                 "uordblks", "fordblks", "keepcost")]
lib = ctypes.CDLL("libc.so.6")
lib.mallinfo.restype = Info
lib.malloc.restype = ctypes.c_void_p
if sys.argv[1] == "on":
    from utsd.runtime.memory import configure_heap
    assert configure_heap()
before = lib.mallinfo().hblks
block = lib.malloc(100_000)
print(lib.mallinfo().hblks - before)
lib.free(ctypes.c_void_p(block))
"""


def _mmapped_blocks(mode: str) -> int:
    out = subprocess.run(
        [sys.executable, "-c", PROBE, mode], capture_output=True, text=True, check=True
    )
    return int(out.stdout.split()[-1])


@needs_glibc
def test_mid_sized_blocks_are_mmapped_after_configure_heap():
    assert _mmapped_blocks("off") == 0
    assert _mmapped_blocks("on") == 1


@needs_glibc
def test_threshold_override(monkeypatch):
    monkeypatch.setenv("UTSD_MALLOC_MMAP_THRESHOLD", "0")
    assert configure_heap() is False  # 0: glibc's own threshold is kept
    monkeypatch.setenv("UTSD_MALLOC_MMAP_THRESHOLD", "64k")
    with pytest.raises(UTSDError, match="UTSD_MALLOC_MMAP_THRESHOLD must be a whole number"):
        configure_heap()
    monkeypatch.delenv("UTSD_MALLOC_MMAP_THRESHOLD")
    assert configure_heap() is True


def test_heap_info_reads_glibc_s_heap_or_says_it_cannot():
    from utsd.runtime.memory import heap_info

    info = heap_info()
    if info is None:
        pytest.skip("not glibc 2.33+")
    assert set(info) == {"arena", "in_use", "free", "mmapped"}
    assert all(isinstance(v, int) and v >= 0 for v in info.values())
    assert info["in_use"] > 0
    keep = [bytes(4000) for _ in range(2000)]  # 8 MB in blocks below any mmap threshold
    assert heap_info()["in_use"] > info["in_use"] + 7_000_000
    del keep
