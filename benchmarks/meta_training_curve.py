"""Training curve of a teacher from a ``utsd train-teacher`` directory (``metrics.jsonl``).

Prints, per window of episodes: mean teacher return, mean sequence length, the fraction of
episodes that reached competence, mean final test score, and the mean entropy of the policy;
then the same per student algorithm, and the wall time the episodes took.

    python benchmarks/meta_training_curve.py runs/meta-bitflip-s0 --window 10
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np


def load_rows(directory: Path) -> list[dict]:
    return [
        json.loads(line)
        for line in (directory / "metrics.jsonl").read_text().splitlines()
        if line.strip()
    ]


def summarize(rows: list[dict]) -> str:
    ret = np.mean([r["return"] for r in rows])
    length = np.mean([r["sequence_length"] for r in rows])
    comp = np.mean([r["terminated"] for r in rows])
    test = np.mean([r["final_test_score"] for r in rows])
    ent = np.mean([r.get("entropy", np.nan) for r in rows])
    return (
        f"return {ret:7.2f}  length {length:5.2f}  competent {comp:4.2f}  "
        f"final test {test:5.3f}  entropy {ent:4.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directory", type=Path)
    parser.add_argument("--window", type=int, default=10)
    args = parser.parse_args()
    rows = sorted(load_rows(args.directory), key=lambda r: r["episode"])
    print(f"{len(rows)} episodes, {rows[-1]['teacher_steps'] if rows else 0} teacher steps")
    for start in range(0, len(rows), args.window):
        chunk = rows[start : start + args.window]
        print(f"episodes {start:4d}-{start + len(chunk) - 1:4d}: {summarize(chunk)}")
    by_algo: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        by_algo[r["student"].split("-")[0]].append(r)
    for algo, chunk in sorted(by_algo.items()):
        print(f"{algo:>4} ({len(chunk):3d} episodes): {summarize(chunk)}")
    # wall_seconds is per episode (a parallel batch's wall time divided by its size).
    print(f"wall time of the episodes: {sum(r['wall_seconds'] for r in rows) / 60:.1f} min")
    last = rows[-min(len(rows), args.window) :]
    print("last sequences:")
    for r in last:
        print(
            f"  {r['student']:<28} {r['sequence']} "
            f"({'competent' if r['terminated'] else 'not competent'}, test "
            f"{r['final_test_score']:.3f})"
        )


if __name__ == "__main__":
    main()
