"""glibc heap settings of long training processes (runtime/memory.py)."""

import os
import subprocess
import sys

import pytest

from utsd.errors import UTSDError
from utsd.runtime.memory import _glibc, configure_heap

needs_glibc = pytest.mark.skipif(_glibc() is None, reason="glibc's mallopt is not available")

# In a fresh process: how many of 400 live 100 KB blocks glibc mmaps (it starts with a 128 KB
# threshold, so by default none; with a fixed 64 KiB threshold, every one that the heap's free
# top, large after big imports, cannot hold).
PROBE = """
import ctypes, sys
class Info(ctypes.Structure):
    _fields_ = [(n, ctypes.c_int) for n in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
                 "uordblks", "fordblks", "keepcost")]
lib = ctypes.CDLL("libc.so.6")
lib.mallinfo.restype = Info
lib.malloc.restype = ctypes.c_void_p
if sys.argv[1] == "default":
    from utsd.runtime.memory import configure_heap
    assert not configure_heap()
if sys.argv[1] in ("lunar", "bitflip"):  # the domain's family.yaml decides
    from utsd.domains import make_family
    make_family(sys.argv[1])
if sys.argv[1] == "on":  # utsd's earlier setting, now opt-in
    import os
    os.environ["UTSD_MALLOC_MMAP_THRESHOLD"] = "65536"
    from utsd.runtime.memory import configure_heap
    assert configure_heap()
before = lib.mallinfo().hblks
blocks = [lib.malloc(100_000) for _ in range(400)]
print(lib.mallinfo().hblks - before)
for block in blocks:
    lib.free(ctypes.c_void_p(block))
"""


def _mmapped_blocks(mode: str) -> int:
    out = subprocess.run(
        [sys.executable, "-c", PROBE, mode], capture_output=True, text=True, check=True
    )
    return int(out.stdout.split()[-1])


@needs_glibc
def test_mid_sized_blocks_are_mmapped_only_with_a_fixed_threshold():
    assert _mmapped_blocks("off") == 0
    assert _mmapped_blocks("on") > 300
    assert _mmapped_blocks("default") == 0  # utsd's default leaves glibc's threshold alone


@needs_glibc
def test_make_family_sets_the_heap_its_domain_asks_for():
    """Lunar-Lander's family.yaml fixes a 64 KiB threshold; Bit-Flipping keeps glibc's."""
    assert _mmapped_blocks("lunar") > 200
    assert _mmapped_blocks("bitflip") == 0


def test_family_yaml_heap_is_checked():
    from utsd.domains.defaults import FamilyDefaults

    assert FamilyDefaults.from_mapping({"heap": {"mmap_threshold": 65536}}, "f").heap == {
        "mmap_threshold": 65536
    }
    assert FamilyDefaults.from_mapping({}, "f").heap == {}
    for bad in ({"mmap_threshold": -1}, {"mmap_threshold": "64k"}, {"threshold": 1}):
        with pytest.raises(UTSDError, match="f: heap takes mmap_threshold"):
            FamilyDefaults.from_mapping({"heap": bad}, "f")
    with pytest.raises(UTSDError, match="heap must be a mapping"):
        FamilyDefaults.from_mapping({"heap": 65536}, "f")


@needs_glibc
def test_threshold_argument_and_its_override(monkeypatch):
    monkeypatch.delenv("UTSD_MALLOC_MMAP_THRESHOLD", raising=False)
    assert configure_heap(None) is False and configure_heap(0) is False
    monkeypatch.setenv("UTSD_MALLOC_MMAP_THRESHOLD", "0")
    assert configure_heap(65536) is False  # the variable wins over the domain
    monkeypatch.setenv("UTSD_MALLOC_MMAP_THRESHOLD", "131072")
    assert configure_heap(None) is True


@needs_glibc
def test_threshold_override(monkeypatch):
    monkeypatch.setenv("UTSD_MALLOC_MMAP_THRESHOLD", "0")
    assert configure_heap() is False  # 0: glibc's own threshold is kept
    monkeypatch.setenv("UTSD_MALLOC_MMAP_THRESHOLD", "64k")
    with pytest.raises(UTSDError, match="UTSD_MALLOC_MMAP_THRESHOLD must be a whole number"):
        configure_heap()
    monkeypatch.setenv("UTSD_MALLOC_MMAP_THRESHOLD", "65536")
    assert configure_heap() is True
    monkeypatch.delenv("UTSD_MALLOC_MMAP_THRESHOLD")
    assert configure_heap() is False  # the default: glibc's own
    monkeypatch.setenv("UTSD_MALLOC_TRIM", "yes")
    with pytest.raises(UTSDError, match="UTSD_MALLOC_TRIM must be 1"):
        configure_heap()


# In a fresh process: resident KiB after freeing 200 MiB of heap blocks kept apart by small live
# ones (so that free() cannot return them: they are inside the heap), then after trim_heap().
TRIM_PROBE = """
import ctypes, sys
from utsd.runtime.memory import proc_status_mib, trim_heap
lib = ctypes.CDLL("libc.so.6")
lib.malloc.restype = ctypes.c_void_p
big, small = [], []
for _ in range(2000):  # 100 KB blocks stay below glibc's initial 128 KB mmap threshold
    block = lib.malloc(100_000)
    ctypes.memset(block, 1, 100_000)
    big.append(block)
    small.append(lib.malloc(64))
for block in big:
    lib.free(ctypes.c_void_p(block))
freed = proc_status_mib("VmRSS")["VmRSS"]
released = trim_heap()
print(freed, proc_status_mib("VmRSS")["VmRSS"], released)
"""


@needs_glibc
@pytest.mark.parametrize("trim", ["1", "0"])
def test_trim_heap_returns_free_pages_inside_the_heap(trim):
    env = {**os.environ, "UTSD_MALLOC_TRIM": trim}
    out = subprocess.run(
        [sys.executable, "-c", TRIM_PROBE], capture_output=True, text=True, check=True, env=env
    )
    freed, after, released = out.stdout.split()
    if trim == "1":
        assert released == "True" and float(freed) - float(after) > 150  # MiB
    else:
        assert released == "False" and abs(float(freed) - float(after)) < 5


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


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="no /proc")
def test_proc_status_mib_reads_this_process():
    import numpy as np

    from utsd.runtime.memory import proc_status_mib

    before = proc_status_mib("VmRSS", "VmHWM")
    block = np.ones(64 * 2**20 // 8)  # 64 MiB, every page written
    after = proc_status_mib("VmRSS", "VmHWM")
    assert set(before) == set(after) == {"VmRSS", "VmHWM"}
    assert after["VmRSS"] - before["VmRSS"] > 50
    assert after["VmHWM"] >= after["VmRSS"] > 0
    assert proc_status_mib("NoSuchLine") == {}
    assert proc_status_mib("VmRSS", pid=2**30) is None
    from utsd.runtime.memory import peak_rss_mib

    assert peak_rss_mib() == pytest.approx(proc_status_mib("VmHWM")["VmHWM"], abs=1)
    del block
