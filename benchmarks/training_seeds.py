"""One teacher over several independently trained checkpoints: sequence length and final test
score per training seed and across training seeds, from comparison directories alone.

Each DIR is a ``utsd compare`` output whose runs of ``--teacher`` used one trained checkpoint
(``--teacher-checkpoint TEACHER=...``). Per DIR: the mean over its (seed × held-out student) runs;
across DIRs: mean ± sd of those means (the paper's "over 5 seeds of teacher training"). Also the
mean per held-out student across DIRs.

    python benchmarks/training_seeds.py --teacher meta runs/compare-bitflip \\
        runs/compare-bitflip-meta-s1 runs/compare-bitflip-meta-s2
"""

from __future__ import annotations

import argparse
import re
import sys
from collections import defaultdict

import numpy as np

from utsd.report.aggregate import load_runs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="+", help="comparison directories, one per training seed")
    ap.add_argument("--teacher", default="meta")
    ap.add_argument("--only", default="", help="keep held-out students whose spec contains this")
    ap.add_argument(
        "--exclude", default="", help="drop held-out students whose spec contains this (e.g. dqn)"
    )
    args = ap.parse_args(argv)
    per_dir, per_student = [], defaultdict(list)
    print(f"teacher {args.teacher}")
    print(f"{'comparison':40s} {'runs':>4s} {'length':>14s} {'final test':>16s} {'competent':>9s}")
    for d in args.dirs:
        runs = [
            r
            for r in load_runs(d)
            if r["teacher"] == args.teacher
            and args.only in r["student"]
            and not (args.exclude and args.exclude in r["student"])
        ]
        if not runs:
            print(f"{d}: no runs of {args.teacher}", file=sys.stderr)
            return 2
        lengths = np.array([r["sequence_length"] for r in runs], dtype=float)
        finals = np.array([r["final_test_score"] for r in runs], dtype=float)
        competent = np.mean([bool(r.get("terminated")) for r in runs])
        per_dir.append((lengths.mean(), finals.mean()))
        for r in runs:
            per_student[re.sub(r",seed=\d+", "", r["student"])].append(
                (r["sequence_length"], r["final_test_score"])
            )
        print(
            f"{d:40s} {len(runs):4d} {lengths.mean():6.2f} ± {lengths.std(ddof=1):5.2f} "
            f"{finals.mean():7.3f} ± {finals.std(ddof=1):5.3f} {competent:9.0%}"
        )
    means = np.array(per_dir)
    sd = means.std(axis=0, ddof=1) if len(means) > 1 else np.zeros(2)
    print(
        f"\nover {len(means)} training seeds (mean ± sd of the per-seed means): "
        f"length {means[:, 0].mean():.2f} ± {sd[0]:.2f}, "
        f"final test {means[:, 1].mean():.3f} ± {sd[1]:.3f}"
    )
    print("\nper held-out student (all runs of all training seeds):")
    for student, rows in sorted(per_student.items()):
        arr = np.array(rows, dtype=float)
        print(
            f"  {student}\n    n={len(arr):3d}  length {arr[:, 0].mean():5.2f}  "
            f"final test {arr[:, 1].mean():.3f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
