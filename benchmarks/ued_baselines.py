"""UED baselines on the paper's protocol: sequence length and final test score per teacher.

Each teacher designs one training sequence for each seed's default student (the family's
calibrated PPO unless ``--student`` says otherwise), on the paper's Bit-Flipping settings
(budget B = 5000 steps per environment, horizon H = 12, 100 evaluation episodes per validation
and test env, competent when every validation score ≥ 1 − ε) — the same protocol, student
seeds and validation set as ``utsd run``. The table reports, per teacher, the sequence length
(mean ± sd over seeds; H when the student never became competent), the final normalized test
score, the evaluation-only rollouts a teacher spent (PLR⊥/ACCEL level scoring, PAIRED/Minimax
rewards) and the antagonist's training steps (PAIRED).

PAIRED and Minimax start from a fresh adversary for every seed unless ``--checkpoint
NAME=DIR`` loads one trained by ``utsd train-teacher``; their learning stays on, as in the
paper. Runs are written one JSON per (teacher, seed) under ``--out`` and skipped when present,
so an interrupted benchmark resumes.

    python benchmarks/ued_baselines.py --seeds 5 --out ued_bench
    python benchmarks/ued_baselines.py --seeds 0,1 --teachers plr,accel --budget 1000
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

import numpy as np

from utsd.domains import make_family
from utsd.experiments.run import run_sequence
from utsd.runtime import derive_seed, setup_process, write_json_atomic
from utsd.students import make_student, parse_spec
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import make_teacher

DEFAULT_TEACHERS = "human,dr,plr,accel,paired,minimax"


def parse_seeds(text: str) -> list[int]:
    """``5`` means seeds 0..4; ``0,3`` lists them."""
    return [int(s) for s in text.split(",")] if "," in text else list(range(int(text)))


def run_one(teacher_name: str, seed: int, args: argparse.Namespace) -> dict[str, Any]:
    family = make_family(args.domain)
    spec = parse_spec(args.student, family.student_defaults).with_seed(derive_seed(seed, "student"))
    config = TeacherMDPConfig(
        budget=args.budget, horizon=args.horizon, eval_episodes=args.eval_episodes
    )
    teacher = make_teacher(teacher_name, family)
    if teacher_name in args.checkpoints:
        teacher.load(args.checkpoints[teacher_name])
    student = make_student(family, spec)
    return run_sequence(
        family,
        teacher,
        student,
        config,
        seed,
        make_student_fn=lambda s: make_student(family, spec.with_seed(s)),
    )


def summarize(rows: list[dict[str, Any]]) -> dict[str, float]:
    lengths = np.array([r["sequence_length"] for r in rows], dtype=float)
    tests = np.array([r["final_test_score"] for r in rows], dtype=float)

    def sd(x):
        return float(x.std(ddof=1)) if len(x) > 1 else 0.0

    return {
        "n": len(rows),
        "length_mean": float(lengths.mean()),
        "length_sd": sd(lengths),
        "test_mean": float(tests.mean()),
        "test_sd": sd(tests),
        "competent": int(sum(r["terminated"] for r in rows)),
        "eval_rollouts": float(np.mean([r.get("evaluation_only_rollouts", 0) for r in rows])),
        "antagonist_steps": float(np.mean([r.get("antagonist_sequence_steps", 0) for r in rows])),
        "wall": float(np.mean([r["wall_seconds"] for r in rows])),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", default="5", help="a count (0..N−1) or a comma list")
    p.add_argument("--teachers", default=DEFAULT_TEACHERS)
    p.add_argument("--domain", default="bitflip")
    p.add_argument("--student", default="ppo")
    p.add_argument("--budget", type=int, default=5000)
    p.add_argument("--horizon", type=int, default=12)
    p.add_argument("--eval-episodes", type=int, default=100)
    p.add_argument(
        "--checkpoint",
        action="append",
        default=[],
        metavar="NAME=DIR",
        help="load a trained adversary for teacher NAME",
    )
    p.add_argument("--out", required=True, help="directory for one JSON per (teacher, seed)")
    args = p.parse_args(argv)
    args.checkpoints = dict(c.split("=", 1) for c in args.checkpoint)
    setup_process()
    os.makedirs(args.out, exist_ok=True)
    teachers = [t for t in args.teachers.split(",") if t]
    results: dict[str, list[dict[str, Any]]] = {t: [] for t in teachers}
    for seed in parse_seeds(args.seeds):
        for name in teachers:
            path = os.path.join(args.out, f"{name}-seed{seed}.json")
            if os.path.exists(path):
                with open(path) as fh:
                    results[name].append(json.load(fh))
                continue
            start = time.perf_counter()
            summary = run_one(name, seed, args)
            write_json_atomic(path, summary)
            results[name].append(summary)
            print(
                f"{name:>8} seed {seed}: length {summary['sequence_length']:>2}, test "
                f"{summary['final_test_score']:.3f}, sequence {summary['sequence']}, "
                f"{time.perf_counter() - start:.0f} s",
                flush=True,
            )
    print()
    print(
        f"{'teacher':>8}  {'n':>2}  {'length':>12}  {'final test':>13}  {'competent':>9}  "
        f"{'eval-only':>9}  {'antag. steps':>12}  {'s/run':>5}"
    )
    for name in teachers:
        s = summarize(results[name])
        print(
            f"{name:>8}  {s['n']:>2}  {s['length_mean']:>5.2f} ± {s['length_sd']:<4.2f}  "
            f"{s['test_mean']:>6.3f} ± {s['test_sd']:<5.3f}  {s['competent']:>4}/{s['n']:<4}  "
            f"{s['eval_rollouts']:>9.1f}  {s['antagonist_steps']:>12.0f}  {s['wall']:>5.0f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
