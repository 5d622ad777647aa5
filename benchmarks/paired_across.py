"""Paired differences between teachers of two comparison directories made on the same protocol
(same domain, held-out students, seeds and MDP; e.g. a teacher variant compared on its own
against a headline comparison's teachers).

Runs pair by (seed, held-out student index), as in ``utsd report``: student i of seed k has the
same seed in every comparison of the same protocol, which is checked (the student specs, seeds
included, must match). Each argument is DIR:TEACHER[=LABEL]; the first is the one compared.

    python benchmarks/paired_across.py \\
        results/compare-bitflip-adapt-kl0.01:meta=meta-kl0.01 \\
        results/compare-bitflip-headline:single-task results/compare-bitflip-headline:meta

Prints, per teacher: mean sequence length, competent runs, final test score; then, for the
first against each other, the paired differences on length and final test score with 95%
Student-t intervals over seeds ("no difference detected" where the interval spans zero).
``--per-student`` adds the report's per-student tables (utsd.report.per_student) for these
teachers, each other teacher paired with the first on every held-out student.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from utsd.errors import UTSDError
from utsd.report.aggregate import load_runs
from utsd.report.paired import MEASURES, detected, paired_difference
from utsd.report.per_student import per_student, per_student_lines


def _runs(arg: str) -> tuple[str, list[dict]]:
    where, _, teacher = arg.rpartition(":")
    teacher, _, label = teacher.partition("=")
    if not where or not teacher:
        raise UTSDError(f"{arg!r}: expected DIR:TEACHER[=LABEL]")
    runs = [dict(r, teacher=label or teacher) for r in load_runs(where) if r["teacher"] == teacher]
    if not runs:
        raise UTSDError(f"{where} has no runs of teacher {teacher!r}")
    return label or teacher, runs


def _check_same_students(groups: dict[str, list[dict]]) -> None:
    seen: dict[tuple, str] = {}
    for label, runs in groups.items():
        for r in runs:
            key = (int(r["teacher_seed"]), int(r["student_index"]))
            if seen.setdefault(key, r["student"]) != r["student"]:
                raise UTSDError(
                    f"{label}: seed {key[0]} student {key[1]} is {r['student']}, "
                    f"elsewhere {seen[key]}: not the same protocol"
                )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("teachers", nargs="+", help="DIR:TEACHER[=LABEL]; the first is compared")
    ap.add_argument(
        "--per-student", action="store_true", help="also the per-held-out-student tables"
    )
    args = ap.parse_args(argv)
    try:
        groups = dict(_runs(a) for a in args.teachers)
        _check_same_students(groups)
    except UTSDError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"{'teacher':24s} {'runs':>4s} {'length':>7s} {'competent':>9s} {'final test':>10s}")
    for label, runs in groups.items():
        competent = sum(bool(r["terminated"]) for r in runs)
        print(
            f"{label:24s} {len(runs):4d} {np.mean([r['sequence_length'] for r in runs]):7.2f} "
            f"{competent:5d}/{len(runs):<3d} {np.mean([r['final_test_score'] for r in runs]):10.3f}"
        )
    every = [r for runs in groups.values() for r in runs]
    first, *others = groups
    for other in others:
        cells = []
        for measure in MEASURES:
            iv = paired_difference(every, first, other, measure)
            text = f"{iv['mean']:+.3f} [{iv['low']:+.3f}, {iv['high']:+.3f}]"
            cells.append(text if detected(iv) else f"{text}: no difference detected")
        print(f"{first} − {other} (n = {iv['n']} seeds): length {cells[0]}; final test {cells[1]}")
    if args.per_student:
        table = per_student(every, list(groups), reference=first)
        print("\n".join(per_student_lines(table)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
