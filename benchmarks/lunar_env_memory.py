"""Heap a Lunar-Lander env keeps: gymnasium's stock env against utsd's, in the same run.

Two causes, both measured on glibc's heap in use (``mallinfo2().uordblks``):

- **Resets.** pybox2d leaks the shape of every fixture definition it is given
  (utsd/domains/lunar_env.py, module docstring); the stock ``LunarLander.reset`` makes 14 such
  fixtures. utsd's env keeps the shapes owned by their definitions during its own ``reset``.
  Each env is reset ``--resets`` times after ``--warmup`` resets: heap kept and process time
  per reset.
- **Dropped envs.** An env and its contact listener form a cycle, so an env dropped after use
  waits for Python's cyclic collector with its Box2D world allocated. ``--rollouts`` evaluation
  rollouts (the family's six validation θ × ``--episodes`` fresh envs, random actions) run with
  the collector off, once with the stock ``close`` and once with utsd's, which frees the world:
  heap kept per rollout.

Then both envs are stepped with the same seeded random actions to check that they stay
identical.

    python benchmarks/lunar_env_memory.py            # 20,000 resets, 4 rollouts of 6 × 20
    python benchmarks/lunar_env_memory.py --resets 2000 --json
"""

from __future__ import annotations

import argparse
import gc
import json
import time
from contextlib import contextmanager

import gymnasium as gym
import numpy as np

from utsd.domains import make_family
from utsd.domains.lunar_env import ThetaLunarLander, make_lunar_env
from utsd.runtime.memory import heap_info


def _heap_in_use() -> int:
    info = heap_info()
    if info is None:
        raise SystemExit("this benchmark reads glibc's mallinfo2; it is not available here")
    return info["in_use"]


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


@contextmanager
def _stock_close(stock: bool):
    """utsd's env with gymnasium's own ``close`` for the block (the world left to the GC)."""
    ours = ThetaLunarLander.__dict__["close"]
    if stock:
        ThetaLunarLander.close = ThetaLunarLander.__mro__[1].close
    try:
        yield
    finally:
        ThetaLunarLander.close = ours


def measure_rollouts(rollouts: int, episodes: int, stock: bool) -> dict:
    """Heap kept per evaluation rollout of fresh envs, with the cyclic collector off."""
    family = make_family("utsd.domains.lunar:LunarFamily")
    thetas = family.default_validation_set()
    rng = np.random.default_rng(0)

    def policy(obs: np.ndarray) -> np.ndarray:
        return rng.integers(0, 4, size=len(obs))

    with _stock_close(stock):
        gc.collect()
        gc.disable()
        try:
            family.rollout(policy, thetas, episodes, seed=0)
            before = _heap_in_use()
            for k in range(rollouts):
                family.rollout(policy, thetas, episodes, seed=1 + k)
            after = _heap_in_use()
        finally:
            gc.enable()
            gc.collect()
    return {
        "envs_per_rollout": len(thetas) * episodes,
        "mib_per_rollout": round((after - before) / rollouts / 2**20, 2),
        "kib_per_env": round((after - before) / rollouts / (len(thetas) * episodes) / 1024, 1),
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
    ap.add_argument("--rollouts", type=int, default=4, help="rollouts measured (default 4)")
    ap.add_argument("--episodes", type=int, default=20, help="envs per θ a rollout (default 20)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    args = ap.parse_args(argv)
    result = {
        "resets": args.resets,
        "stock": measure(gym.make("LunarLander-v3"), args.resets, args.warmup),
        "utsd": measure(make_lunar_env(13.0, 0.6), args.resets, args.warmup),
        "rollouts": args.rollouts,
        "stock_close": measure_rollouts(args.rollouts, args.episodes, stock=True),
        "utsd_close": measure_rollouts(args.rollouts, args.episodes, stock=False),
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
    for name in ("stock_close", "utsd_close"):
        row = result[name]
        print(
            f"{name}: {row['mib_per_rollout']} MiB kept per rollout of "
            f"{row['envs_per_rollout']} envs ({row['kib_per_env']} KiB per env), collector off"
        )
    print(f"same trajectories: {result['same_trajectories']} (3,000 random-action steps)")
    return result


if __name__ == "__main__":
    main()
