"""Per held-out student: which students a teacher helps, and which it does not.

The main table averages over held-out students within a seed, which hides a teacher that is
good for one student and bad for another (the paper's point is adaptation to each student).
Here each (teacher, student) cell is taken over the seeds alone: the mean final test score
± its sd over seeds, the mean sequence length, and how many of the seeds' runs became
competent. Computed from ``summary.json`` files alone, like the rest of the report.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from utsd.report.aggregate import student_key
from utsd.report.paired import format_interval, paired_difference

#: the paired differences against the reference kept per cell (measure -> key)
MEASURE_KEYS = {
    "final_test_score": "final_test_vs_reference",
    "sequence_length": "sequence_length_vs_reference",
}


def per_student(
    runs: list[dict[str, Any]], teachers: list[str], reference: str | None = None
) -> dict[str, Any]:
    """``{"students": [...], "reference": ..., "teachers": {teacher: {student: cell}}}`` with
    each cell holding ``runs``, ``final_test_mean``, ``final_test_sd`` (0 for one run),
    ``sequence_length_mean``, ``competent_runs`` and, for a teacher other than ``reference``,
    ``final_test_vs_reference`` and ``sequence_length_vs_reference``: its final test score
    (sequence length) minus the reference's on this student, paired by seed, with a 95%
    Student-t interval over seeds (report/paired.py); students a teacher never taught have no
    cell."""
    cells: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        cells[r["teacher"]][student_key(r)].append(r)
    students = sorted({student_key(r) for r in runs})
    out: dict[str, dict[str, Any]] = {}
    for teacher in teachers:
        row = {}
        for student, group in sorted(cells.get(teacher, {}).items()):
            finals = np.array([r["final_test_score"] for r in group], dtype=float)
            row[student] = {
                "runs": len(group),
                "final_test_mean": float(finals.mean()),
                "final_test_sd": float(finals.std(ddof=1)) if finals.size > 1 else 0.0,
                "sequence_length_mean": float(np.mean([r["sequence_length"] for r in group])),
                "competent_runs": int(sum(bool(r["terminated"]) for r in group)),
            }
            if reference is not None and teacher != reference:
                mine = [r for r in runs if student_key(r) == student]
                for measure, key in MEASURE_KEYS.items():
                    row[student][key] = paired_difference(mine, teacher, reference, measure)
        out[teacher] = row
    return {"students": students, "reference": reference, "teachers": out}


def per_student_lines(table: dict[str, Any] | None) -> list[str]:
    """The report's markdown table: one row per teacher, one column per held-out student,
    each cell ``final test ± sd · length · competent k/n``."""
    if not table or len(table.get("students", [])) < 2:
        return []  # one student: the main table already says it
    students = table["students"]
    lines = [
        "",
        "Per held-out student (over seeds): final normalized test score ± sd, mean sequence "
        "length, competent runs:",
        "",
        "| teacher | " + " | ".join(students) + " |",
        "| --- |" + " --- |" * len(students),
    ]
    for teacher, row in table["teachers"].items():
        cells = []
        for s in students:
            c = row.get(s)
            cells.append(
                "—"
                if c is None
                else f"{c['final_test_mean']:.3f} ± {c['final_test_sd']:.3f} · "
                f"{c['sequence_length_mean']:.1f} · {c['competent_runs']}/{c['runs']}"
            )
        lines.append(f"| {teacher} | " + " | ".join(cells) + " |")
    ref = table.get("reference")
    if ref is None or set(table["teachers"]) <= {ref}:
        return lines  # no reference, or no teacher besides it to pair with
    for key, what, digits in (
        ("final_test_vs_reference", "final test score", 3),
        ("sequence_length_vs_reference", "sequence length", 2),
    ):
        diffs = [
            (c or {}).get(key)
            for t, row in table["teachers"].items()
            if t != ref
            for c in row.values()
        ]
        if key.startswith("sequence") and all(d is None or d["mean"] == 0 for d in diffs):
            continue  # every length the same (e.g. no run competent): nothing to pair
        lines += [
            "",
            f"Per held-out student, {what} teacher − {ref} (paired by seed; 95% Student-t "
            "interval over seeds):",
            "",
            f"| teacher − {ref} | " + " | ".join(students) + " |",
            "| --- |" + " --- |" * len(students),
        ]
        for teacher, row in table["teachers"].items():
            if teacher != ref:
                cells = [format_interval((row.get(s) or {}).get(key), digits) for s in students]
                lines.append(f"| {teacher} | " + " | ".join(cells) + " |")
    return lines
