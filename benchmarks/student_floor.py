"""How much of a comparison's teacher-training time is student arithmetic, on this machine.

For every member of the training population it times, here and now, one batched population of
16 students of that spec: its construction (pre-training included), training on one θ for the
protocol's budget B, and one evaluation of the validation and test sets. It then counts, from a
comparison's ``train/*/seed*/metrics.jsonl``, how many student-environments each recorded
training taught (every episode's member and sequence length; twice for PAIRED, whose
antagonists train beside the students) and prints the student cost of each teacher's trainings
at today's speeds beside the recorded training time.

The estimate charges each student-environment 1/16 of its spec's 16-member cost, though a
round's members drop out as they become competent; ``--sizes 8,16,32`` prints the per-student
cost of the population's first member at other sizes, to see how far that holds.

``--check TEACHER`` then replays the first round (16 episodes) of that teacher's seed-0 training
from the comparison's own ``train/TEACHER/seed0/config.yaml``, times it, and prints the
estimate for the same round and whether its sequences and final test scores equal the record's
(the same seed gives the same result on the same machine; a different machine's floating-point
kernels may change the students).

    python benchmarks/student_floor.py results/compare-bitflip-full
    python benchmarks/student_floor.py results/compare-bitflip-full --check minimax
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import json
import os
import tempfile
import time
from collections import defaultdict

import numpy as np
import torch

from utsd.experiments.compare import CompareConfig
from utsd.experiments.train import train_teacher
from utsd.experiments.train_config import load_train_config
from utsd.students.backends import get_backend
from utsd.students.population import load_population

SIZE = 16


def member_costs(
    family, spec, budget: int, validation, eval_episodes: int, size: int = SIZE
) -> dict[str, float]:
    """CPU seconds per student of one ``size``-member population: build (with pre-training),
    one environment of ``budget`` steps, one evaluation of the validation and test sets."""
    backend = get_backend("batched")
    seeds = list(range(size))
    start = time.process_time()
    population = backend.make_population(family, spec, seeds)
    build = time.process_time() - start
    rng = np.random.default_rng(0)
    thetas = [family.sample(rng) for _ in range(size)]
    start = time.process_time()
    population.learn(thetas, budget)
    env = time.process_time() - start
    start = time.process_time()
    population.evaluate(list(validation) + list(family.test_set()), eval_episodes, seed=0)
    evaluate = time.process_time() - start
    return {"build": build / size, "env": env / size, "eval": evaluate / size}


def matmul_rate(members: int, rows: int, width: int, repeats: int = 500) -> float:
    """GFLOP/s of one batched product (members, rows, width) x (members, width, width) plus a
    bias, the shape of a hidden layer of a stacked student population."""
    x, w = torch.randn(members, rows, width), torch.randn(members, width, width)
    b = torch.randn(members, 1, width)
    for _ in range(20):
        torch.baddbmm(b, x, w)
    start = time.process_time()  # CPU time: the rate of the core while this process has it
    for _ in range(repeats):
        torch.baddbmm(b, x, w)
    return 2 * members * rows * width * width * repeats / (time.process_time() - start) / 1e9


def trainings(root: str) -> dict[str, list[dict]]:
    """Per trained teacher, the ``metrics.jsonl`` rows of all its seeds' trainings."""
    out: dict[str, list[dict]] = defaultdict(list)
    for path in sorted(glob.glob(os.path.join(root, "train", "*", "seed*", "metrics.jsonl"))):
        out[path.split(os.sep)[-3]] += read_metrics(path)
    return out


def read_metrics(path: str) -> list[dict]:
    with open(path) as fh:
        return [json.loads(line) for line in fh if line.strip()]


def estimate(rows: list[dict], costs: dict, copies: int) -> float:
    """Seconds of student arithmetic for the episodes ``rows`` at the measured ``costs``."""
    return sum(
        copies
        * (
            costs[r["student"]]["build"]
            + r["sequence_length"] * (costs[r["student"]]["env"] + costs[r["student"]]["eval"])
        )
        for r in rows
    )


def check_round(root: str, teacher: str, costs: dict) -> None:
    """Replay the first round of ``teacher``'s seed-0 training; print time, estimate, equality."""
    source = os.path.join(root, "train", teacher, "seed0")
    config = dataclasses.replace(
        load_train_config(source), episodes=SIZE, checkpoint_every=SIZE, workers=1
    )
    record = read_metrics(os.path.join(source, "metrics.jsonl"))[:SIZE]
    with tempfile.TemporaryDirectory() as tmp:
        wall, cpu = time.perf_counter(), time.process_time()
        train_teacher(config, os.path.join(tmp, "train"), progress=False, tensorboard=False)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        now = read_metrics(os.path.join(tmp, "train", "metrics.jsonl"))
    same_seq = sum(a["sequence"] == b["sequence"] for a, b in zip(now, record))
    same_test = sum(a["final_test_score"] == b["final_test_score"] for a, b in zip(now, record))
    copies = 2 if teacher == "paired" else 1
    print(f"\nfirst round of {teacher} seed 0 ({now[0]['student']}, "
          f"{sum(r['sequence_length'] for r in now)} student-environments): "
          f"{wall:.1f} s wall, {cpu:.1f} s CPU here; "
          f"estimate {estimate(now, costs, copies):.1f} s; "
          f"the record's round {sum(float(r['wall_seconds']) for r in record):.1f} s")  # fmt: skip
    print(f"episodes with the record's sequence: {same_seq} of {len(record)}; "
          f"with its final test score: {same_test} of {len(record)}")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", help="a utsd compare directory with teacher trainings")
    ap.add_argument(
        "--check", default="", help="teacher whose first training round to replay (default: none)"
    )
    ap.add_argument(
        "--sizes", default="", help="other population sizes to time, e.g. 8,32 (default: none)"
    )
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    config = CompareConfig.from_yaml(os.path.join(args.root, "config.yaml"))
    family = config.make_family()
    mdp = {**family.defaults().mdp, **config.mdp}
    validation = config.validation_set(family)
    population = load_population(family, "train", config.population)
    print(f"per student, 16-member batched populations, {mdp['budget']} steps per environment, "
          f"{len(validation)} validation + {len(family.test_set())} test θ × "
          f"{mdp['eval_episodes']} episodes (CPU seconds):")  # fmt: skip
    costs = {}
    for spec in population.members:
        costs[spec.label] = member_costs(
            family, spec, int(mdp["budget"]), validation, int(mdp["eval_episodes"])
        )
        c = costs[spec.label]
        print(f"  {spec.label:34s} build {c['build']:6.2f}  env {c['env']:6.2f}  "
              f"evaluation {c['eval']:6.3f}")  # fmt: skip
    print(f"\n{'teacher':12s} {'students':>8s} {'envs':>7s} {'student min':>12s} "
          f"{'recorded min':>13s}  share of recorded")  # fmt: skip
    total_est = total_rec = 0.0
    for teacher, rows in sorted(trainings(args.root).items()):
        copies = 2 if teacher == "paired" else 1  # PAIRED's antagonists train beside them
        est = estimate(rows, costs, copies) / 60
        rec = sum(float(r.get("wall_seconds", 0.0)) for r in rows) / 60
        total_est, total_rec = total_est + est, total_rec + rec
        envs = copies * sum(r["sequence_length"] for r in rows)
        print(f"{teacher:12s} {copies * len(rows):>8d} {envs:>7d} {est:>12.1f} {rec:>13.1f}  "
              f"{est / rec if rec else float('nan'):.2f}")  # fmt: skip
    print(f"{'total':12s} {'':>8s} {'':>7s} {total_est:>12.1f} {total_rec:>13.1f}  "
          f"{total_est / total_rec:.2f}")  # fmt: skip
    print(f"one core's batched matmul: {matmul_rate(32, 32, 128):.1f} GFLOP/s for DQN 128x128's "
          f"joint forward (32 stacks x 32 rows), {matmul_rate(1, 1024, 128):.1f} as one flat "
          "product of the same size")  # fmt: skip
    for size in filter(None, args.sizes.split(",")):
        spec = population.members[0]
        c = member_costs(family, spec, int(mdp["budget"]), [], 1, int(size))
        print(f"{spec.label} in a population of {size}: env {c['env']:.3f} s per student")
    if args.check:
        check_round(args.root, args.check, costs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
