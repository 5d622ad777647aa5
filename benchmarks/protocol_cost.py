"""Where a comparison's time goes, per stage, from its directory alone: the teacher trainings
(sum of ``metrics.jsonl``'s per-episode seconds) per teacher, and the held-out runs
(``summary.json``'s seconds; a lockstep block's time shared among its runs) per held-out student
or per teacher. Each time is that of the one process that did the work, so on N cores the wall
time of the whole comparison is about their sum / N when the cores stay busy.

    python benchmarks/protocol_cost.py results/compare-bitflip-full
    python benchmarks/protocol_cost.py results/compare-bitflip-headline --teachers human,dr,meta
    python benchmarks/protocol_cost.py results/compare-lunar-full --clock process --runs-by teacher

``--clock process`` counts each row's ``process_seconds`` instead (the process's own CPU time,
unaffected by other jobs on the machine), falling back to its wall seconds where a row kept none.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
from collections import defaultdict

from utsd.report.aggregate import cost_seconds


def seconds(row: dict, clock: str = "wall") -> float:
    """A row's time on ``clock``: its wall seconds, or the report's process time
    (:func:`utsd.report.aggregate.cost_seconds`, wall seconds where the row kept none)."""
    return cost_seconds(row) if clock == "process" else float(row.get("wall_seconds", 0.0))


def training_seconds(root: str, clock: str = "wall") -> dict[str, list[float]]:
    """Per trained teacher, the seconds of each seed's training on ``clock``."""
    out: dict[str, list[float]] = defaultdict(list)
    for path in sorted(glob.glob(os.path.join(root, "train", "*", "seed*", "metrics.jsonl"))):
        teacher = path.split(os.sep)[-3]
        with open(path) as fh:
            rows = [json.loads(line) for line in fh if line.strip()]
        out[teacher].append(sum(seconds(r, clock) for r in rows))
    return out


def run_seconds(root: str, clock: str = "wall") -> dict[tuple[str, str], list[float]]:
    """Per (teacher, held-out student), the seconds of each run on ``clock``."""
    out: dict[tuple[str, str], list[float]] = defaultdict(list)
    for path in sorted(glob.glob(os.path.join(root, "runs", "*", "seed*", "*", "summary.json"))):
        parts = path.split(os.sep)
        with open(path) as fh:
            summary = json.load(fh)
        # a lockstep block's runs each record the block's time: count a share of it per run
        share = seconds(summary, clock) / int(summary.get("lockstep_members", 1))
        out[(parts[-4], parts[-2].split("-", 1)[1])].append(share)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", help="a utsd compare directory")
    ap.add_argument(
        "--teachers", default="", help="comma-separated teachers to count (default: all)"
    )
    ap.add_argument(
        "--clock", choices=("wall", "process"), default="wall", help="time counted (default: wall)"
    )
    ap.add_argument(
        "--runs-by",
        choices=("student", "teacher"),
        default="student",
        help="group the held-out runs by student or by teacher (default: student)",
    )
    args = ap.parse_args(argv)
    train = training_seconds(args.root, args.clock)
    runs = run_seconds(args.root, args.clock)
    if args.teachers:
        keep = set(args.teachers.split(","))
        train = {t: v for t, v in train.items() if t in keep}
        runs = {k: v for k, v in runs.items() if k[0] in keep}
    total = 0.0
    print(f"{'stage':46s} {'n':>4s} {'mean s':>8s} {'sum min':>8s}")
    for teacher, secs in sorted(train.items(), key=lambda kv: -sum(kv[1])):
        total += sum(secs)
        print(f"{'train ' + teacher:46s} {len(secs):>4d} {sum(secs) / len(secs):>8.0f} "
              f"{sum(secs) / 60:>8.1f}")  # fmt: skip
    groups: dict[str, list[float]] = defaultdict(list)
    for (teacher, student), secs in runs.items():
        groups[teacher if args.runs_by == "teacher" else student] += secs
    for name, secs in sorted(groups.items(), key=lambda kv: -sum(kv[1])):
        total += sum(secs)
        print(f"{'runs of ' + name:46s} {len(secs):>4d} {sum(secs) / len(secs):>8.1f} "
              f"{sum(secs) / 60:>8.1f}")  # fmt: skip
    print(f"{'total (' + args.clock + ' minutes)':46s} {'':>4s} {'':>8s} {total / 60:>8.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
