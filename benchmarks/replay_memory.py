"""Peak memory of a batched DQN population's replay buffers: rows allocated empty against zeroed.

``PopulationReplay`` (students/dqn_ops.py) stores every member's transitions in one stacked
tensor that doubles as it fills. This benchmark fills ``--members`` buffers, one transition per
member per call as a population's env step does (n_envs = 1), up to ``--transitions`` each, in
two fresh processes: once with today's buffer (rows from ``torch.empty``, committed only when
written) and once with a buffer that zeroes every row it allocates (the earlier behaviour,
defined here as the baseline). It prints each mode's peak resident set above the process's
start (VmHWM − VmRSS before the buffer) and the ratio, measured in the same run.

The defaults are the worst case of a Bit-Flipping PAIRED round: 32 DQN 128x128 students
(protagonists and antagonists of one spec) of 5,000 pre-training steps plus H = 12
environments of B = 5,000 steps each, 36-dimensional observations.

    python benchmarks/replay_memory.py
    python benchmarks/replay_memory.py --members 16 --transitions 20000 --json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time

import numpy as np
import torch

from utsd.runtime.memory import proc_status_mib
from utsd.students.dqn_ops import PopulationReplay


class ZeroedReplay(PopulationReplay):
    """The baseline: every allocated row is zeroed (so every page is written at once)."""

    allocate = staticmethod(torch.zeros)


def fill(mode: str, members: int, transitions: int, obs_dim: int, capacity: int) -> dict:
    """Fill one mode's buffers in this (fresh) process; its memory and time."""
    torch.set_num_threads(1)
    base = proc_status_mib("VmRSS")["VmRSS"]
    cls = ZeroedReplay if mode == "zeroed" else PopulationReplay
    replay = cls(members, obs_dim, capacity)
    rng = np.random.default_rng(0)
    everyone = np.arange(members)
    obs = rng.random((members, 1, obs_dim), dtype=np.float32)
    actions = np.zeros((members, 1), dtype=np.int64)
    rewards = np.zeros((members, 1), dtype=np.float32)
    start = time.perf_counter()
    for _ in range(transitions):
        replay.add(everyone, obs, obs, actions, rewards, rewards)
    seconds = time.perf_counter() - start
    sample = replay.sample(everyone, rng.random((members, 32)))
    assert sample[0].shape == (members, 32, obs_dim)
    status = proc_status_mib("VmRSS", "VmHWM")
    return {
        "mode": mode,
        "rows": replay.rows,
        "written_mib": round(members * transitions * replay.width * 4 / 2**20, 1),
        "peak_mib": round(status["VmHWM"] - base, 1),
        "rss_mib": round(status["VmRSS"] - base, 1),
        "seconds": round(seconds, 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--members", type=int, default=32)
    parser.add_argument("--transitions", type=int, default=65_000, help="per member")
    parser.add_argument("--obs-dim", type=int, default=36)
    parser.add_argument("--capacity", type=int, default=1_000_000, help="per member")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    if proc_status_mib("VmRSS") is None:
        parser.error("this benchmark reads /proc/self/status (Linux only)")
    ctx = mp.get_context("spawn")
    rows = []
    for mode in ("zeroed", "empty"):
        with ctx.Pool(1) as pool:
            rows.append(
                pool.apply(
                    fill, (mode, args.members, args.transitions, args.obs_dim, args.capacity)
                )
            )
    zeroed, empty = rows
    out = {
        "members": args.members,
        "transitions": args.transitions,
        "modes": rows,
        "peak_ratio": round(empty["peak_mib"] / zeroed["peak_mib"], 3),
        "time_ratio": round(empty["seconds"] / zeroed["seconds"], 3),
    }
    if args.json:
        print(json.dumps(out, indent=1))
        return
    print(f"{args.members} buffers x {args.transitions:,} transitions (peak above start, MiB)")
    for r in rows:
        print(
            f"  {r['mode']:6s}  rows {r['rows']:>9,}  written {r['written_mib']:7.1f}  "
            f"peak {r['peak_mib']:7.1f}  resident {r['rss_mib']:7.1f}  {r['seconds']:6.2f} s"
        )
    print(f"  empty / zeroed: peak {out['peak_ratio']}x, time {out['time_ratio']}x")


if __name__ == "__main__":
    main()
