"""Do the two student backends teach the held-out students alike? Two comparisons of the same
teachers, seeds and students, one per backend (``utsd compare --student-backend``), per
held-out student: competent runs, mean sequence length, final test score, and the difference
between the backends with a 95% Welch interval ("no difference detected" where it spans zero),
plus the competent counts with Fisher's exact test and the wall time per run. Each backend may
be several comparison directories joined by commas (more seeds of the same protocol).

    S="ppo:net=128x128;ppo:lr=2e-3,pretrain=10000;dqn:net=32x32"
    for be in batched sb3; do
      utsd compare --config configs/bitflip/compare_full.yaml --teachers human --seeds 5 \\
        --students "$S" --student-backend $be --workers 1 \\
        --out results/backend-equivalence-bitflip/$be
    done
    python benchmarks/backend_equivalence.py results/backend-equivalence-bitflip/batched \\
        results/backend-equivalence-bitflip/sb3
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np
from scipy import stats

from utsd.report.aggregate import load_runs


def welch(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """mean(a) − mean(b) and its 95% Welch interval."""
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    diff = float(a.mean() - b.mean())
    se = float(np.sqrt(va + vb))
    if se == 0.0:
        return diff, diff, diff
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    half = float(stats.t.ppf(0.975, df)) * se
    return diff, diff - half, diff + half


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("first", help="comparison directories of the first backend (DIR[,DIR...])")
    ap.add_argument("second", help="comparison directories of the second backend")
    args = ap.parse_args(argv)
    by = {}
    for name, roots in (("first", args.first), ("second", args.second)):
        groups = defaultdict(list)
        for root in roots.split(","):
            for r in load_runs(root):
                groups[f"{r['teacher']} teaching {r['student_label']}"].append(r)
        by[name] = groups
    for label in sorted(by["first"]):
        a, b = by["first"][label], by["second"].get(label, [])
        if len(a) < 2 or len(b) < 2:
            continue
        print(f"{label} ({len(a)} and {len(b)} runs)")
        for key, what in (("final_test_score", "final test"), ("sequence_length", "length")):
            x = np.array([r[key] for r in a], float)
            y = np.array([r[key] for r in b], float)
            diff, lo, hi = welch(x, y)
            verdict = "no difference detected" if lo <= 0 <= hi else "differ"
            print(
                f"  {what:10s} {x.mean():.3f} ± {x.std(ddof=1):.3f} vs {y.mean():.3f} ± "
                f"{y.std(ddof=1):.3f}: {diff:+.3f} [{lo:+.3f}, {hi:+.3f}] ({verdict})"
            )
        ca, cb = sum(r["terminated"] for r in a), sum(r["terminated"] for r in b)
        wa = np.mean([r["wall_seconds"] for r in a])
        wb = np.mean([r["wall_seconds"] for r in b])
        p = stats.fisher_exact([[ca, len(a) - ca], [cb, len(b) - cb]])[1]
        print(
            f"  competent  {ca}/{len(a)} vs {cb}/{len(b)} (Fisher's exact p = {p:.3f}); "
            f"wall per run {wa:.1f} s vs {wb:.1f} s"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
