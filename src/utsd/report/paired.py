"""Paired comparisons of teachers: the claims a reviewer reads.

Runs pair by (seed, held-out student): student i of seed k has the same seed under every
teacher. The paired difference of teacher A against teacher B on a measure is, per seed, the mean
over the students both taught of (A − B), and then the mean of those per-seed differences with
a 95% Student-t interval over seeds. An interval that spans zero is reported as "no difference
detected", never as "equal".
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

MEASURES = ("sequence_length", "final_test_score")


def mean_interval(values: np.ndarray, level: float = 0.95) -> dict[str, float]:
    """Mean and its two-sided Student-t interval: x̄ ± t_{(1+level)/2, n−1} · s / √n
    (a single value has no interval: low = high = the value)."""
    from scipy import stats

    x = np.asarray(values, dtype=float)
    mean = float(x.mean())
    if x.size < 2:
        return {"mean": mean, "low": mean, "high": mean, "n": int(x.size)}
    half = float(stats.t.ppf((1 + level) / 2, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
    return {"mean": mean, "low": mean - half, "high": mean + half, "n": int(x.size)}


def detected(interval: dict[str, float]) -> bool:
    """True where the interval excludes zero (never for a single seed, which has none)."""
    if interval.get("n", 2) < 2:
        return False
    return interval["low"] > 0 or interval["high"] < 0


def format_interval(iv: dict[str, float] | None, digits: int) -> str:
    """A paired difference as the report prints it: mean [low, high], ": no difference
    detected" where the interval spans zero, and no interval for a single seed."""
    if iv is None:
        return "—"
    if iv.get("n", 2) < 2:
        return f"{iv['mean']:+.{digits}f} (one seed: no interval)"
    text = f"{iv['mean']:+.{digits}f} [{iv['low']:+.{digits}f}, {iv['high']:+.{digits}f}]"
    return text if detected(iv) else text + ": no difference detected"


def _by_seed_and_student(runs: list[dict[str, Any]], teacher: str) -> dict[int, dict[Any, dict]]:
    out: dict[int, dict[Any, dict]] = defaultdict(dict)
    for r in runs:
        if r["teacher"] == teacher:
            seed = int(r.get("teacher_seed", r.get("seed", 0)))
            out[seed][r.get("student_index", r.get("student_label"))] = r
    return out


def paired_difference(
    runs: list[dict[str, Any]], teacher: str, reference: str, measure: str
) -> dict[str, float] | None:
    """Teacher − reference on ``measure``, paired by (seed, student); None without pairs."""
    a, b = _by_seed_and_student(runs, teacher), _by_seed_and_student(runs, reference)
    per_seed = []
    for seed in sorted(set(a) & set(b)):
        shared = sorted(set(a[seed]) & set(b[seed]), key=str)
        if shared:
            per_seed.append(
                np.mean([float(a[seed][s][measure]) - float(b[seed][s][measure]) for s in shared])
            )
    return mean_interval(np.asarray(per_seed)) if per_seed else None


def paired_against(runs: list[dict[str, Any]], teachers: list[str], reference: str) -> dict:
    """Every other teacher's paired differences against ``reference`` on both measures."""
    return {
        t: {m: paired_difference(runs, t, reference, m) for m in MEASURES}
        for t in teachers
        if t != reference
    }


def paired_tables(runs: list[dict[str, Any]], teachers: list[str]) -> list[dict]:
    """The report's paired comparisons: every teacher against the reference teacher, and, where
    that is not the human sequence, against the human sequence too (the fixed curriculum a user
    would otherwise follow)."""
    references = [reference_teacher(teachers)]
    if references[0] != "human" and "human" in teachers:
        references.append("human")
    return [{"reference": r, "against": paired_against(runs, teachers, r)} for r in references]


def reference_teacher(teachers: list[str]) -> str:
    """The teacher the others are compared with: the meta-teacher where it is in the report,
    else the human sequence, else the first."""
    for name in ("meta", "human"):
        if name in teachers:
            return name
    return teachers[0]
