"""Heap kept per Lunar-Lander reset: gymnasium's stock env against utsd's, in the same run.

pybox2d leaks the shape of every fixture definition it is given (utsd/domains/lunar_env.py,
module docstring); the stock ``LunarLander.reset`` makes 14 such fixtures. utsd's env keeps the
shapes owned by their definitions during its own ``reset`` and ``step``. For each env this
resets it ``--resets`` times after ``--warmup`` resets and reports glibc's heap in use
(``mallinfo2().uordblks``) before and after, per reset, and the process time per reset; then
steps both with the same seeded random actions and checks that they stay identical.

    python benchmarks/lunar_reset_memory.py            # 20,000 resets each
    python benchmarks/lunar_reset_memory.py --resets 2000 --json
"""

from __future__ import annotations

import argparse
import ctypes
import json
import time

import gymnasium as gym
import numpy as np

from utsd.domains.lunar_env import make_lunar_env

_FIELDS = ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks")


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in (*_FIELDS, "fordblks", "keepcost")]


def _heap_in_use() -> int:
    libc = ctypes.CDLL("libc.so.6")
    libc.mallinfo2.restype = _MallInfo2
    return int(libc.mallinfo2().uordblks)


def measure(env: gym.Env, resets: int, warmup: int) -> dict:
    """Heap bytes kept and process seconds per reset, after ``warmup`` resets."""
    env.reset(seed=0)
    for _ in range(warmup):
        env.reset()
    before, start = _heap_in_use(), time.process_time()
    for _ in range(resets):
        env.reset()
    seconds, after = time.process_time() - start, _heap_in_use()
    return {
        "heap_before_mib": round(before / 2**20, 2),
        "heap_after_mib": round(after / 2**20, 2),
        "bytes_per_reset": round((after - before) / resets, 1),
        "process_us_per_reset": round(1e6 * seconds / resets, 1),
    }


def same_trajectories(steps: int = 3000, seed: int = 5) -> bool:
    """Stock and utsd envs at the stock powers, same seeds and actions: identical steps."""
    stock, ours = gym.make("LunarLander-v3"), make_lunar_env(13.0, 0.6)
    actions = np.random.default_rng(seed).integers(0, 4, size=steps)
    stock.reset(seed=seed)
    ours.reset(seed=seed)
    for a in actions:
        a_step, b_step = stock.step(int(a)), ours.step(int(a))
        if not (np.array_equal(a_step[0], b_step[0]) and a_step[1:4] == b_step[1:4]):
            return False
        if a_step[2] or a_step[3]:
            stock.reset()
            ours.reset()
    return True


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--resets", type=int, default=20000, help="resets measured (default 20000)")
    ap.add_argument("--warmup", type=int, default=300, help="resets before (default 300)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    args = ap.parse_args(argv)
    result = {
        "resets": args.resets,
        "stock": measure(gym.make("LunarLander-v3"), args.resets, args.warmup),
        "utsd": measure(make_lunar_env(13.0, 0.6), args.resets, args.warmup),
        "same_trajectories": same_trajectories(),
    }
    if args.json:
        print(json.dumps(result, indent=1))
        return result
    for name in ("stock", "utsd"):
        row = result[name]
        print(
            f"{name:5}: {row['bytes_per_reset']} bytes kept per reset "
            f"(heap {row['heap_before_mib']} -> {row['heap_after_mib']} MiB), "
            f"{row['process_us_per_reset']} µs per reset"
        )
    print(f"same trajectories: {result['same_trajectories']} ({args.resets} resets each)")
    return result


if __name__ == "__main__":
    main()
