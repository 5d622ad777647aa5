"""What one teacher-training round costs under different teacher settings, measured in the same
run: for each value of one teacher option (default ``updates_per_episode`` 100 and 25), one
round of 16 episodes (one lockstep batch of 16 PPO students, the full Bit-Flipping protocol's
training settings, the domain's QD validation set), the settings alternating over ``--repeats``.
A first round's students are the same under every value (the teacher learns after the round),
so the difference is the teacher's own learning. Prints wall and CPU seconds per round and
each value's ratio to the first.

    python benchmarks/round_cost.py --teacher meta --option updates_per_episode --values 100,25
"""

from __future__ import annotations

import argparse
import tempfile
import time

from utsd.experiments.train import TrainConfig, train_teacher

MDP = {"budget": 5000, "horizon": 12, "epsilon": 0.05, "eval_episodes": 100, "step_cost": 0.2}


def one_round(teacher: str, options: dict, seed: int) -> tuple[float, float]:
    """Wall and CPU seconds of one 16-episode training round."""
    config = TrainConfig(
        teacher=teacher,
        teacher_options=options,
        episodes=16,
        checkpoint_every=16,
        student_backend="batched",
        batch_students=16,
        workers=1,
        domain="bitflip",
        validation="default",
        seed=seed,
        mdp=MDP,
    )
    with tempfile.TemporaryDirectory() as tmp:
        wall, cpu = time.perf_counter(), time.process_time()
        train_teacher(config, f"{tmp}/train", progress=False, tensorboard=False)
        return time.perf_counter() - wall, time.process_time() - cpu


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--teacher", default="meta", help="a SAC teacher (default meta)")
    ap.add_argument("--option", default="updates_per_episode", help="teacher option to vary")
    ap.add_argument("--values", default="100,25", help="its values, comma-separated")
    ap.add_argument("--repeats", type=int, default=1, help="rounds per value (default 1)")
    ap.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    args = ap.parse_args(argv)
    values = [int(v) for v in args.values.split(",")]
    times: dict[int, list[tuple[float, float]]] = {v: [] for v in values}
    for _ in range(args.repeats):
        for v in values:
            times[v].append(one_round(args.teacher, {args.option: v}, args.seed))
    base_cpu = sum(c for _, c in times[values[0]]) / args.repeats
    print(f"{args.teacher}, one round of 16 episodes, {args.option} = value:")
    for v in values:
        wall = sum(w for w, _ in times[v]) / args.repeats
        cpu = sum(c for _, c in times[v]) / args.repeats
        print(f"  {v:>6}: {wall:7.1f} s wall, {cpu:7.1f} s CPU, CPU ratio {cpu / base_cpu:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
