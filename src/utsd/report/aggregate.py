"""Aggregate run directories into the numbers of the paper's tables and figures.

Everything here is computed from ``summary.json`` files alone, so a report can be rebuilt (and
checked) from run directories at any time.

Averaging order: a teacher's *seed* is one independent run of the whole protocol (its own
trained teacher where it learns, and the same held-out students for every teacher); per seed we
average over the held-out students, then report mean ± sd (tables) or mean ± standard error
(curves) across seeds, as the paper does over its five runs.
"""

from __future__ import annotations

import glob
import os
from collections import defaultdict
from typing import Any

import numpy as np

from utsd.errors import UTSDError
from utsd.runtime.rundir import read_json
from utsd.runtime.seeding import derive_seed


def load_runs(root: str) -> list[dict[str, Any]]:
    """Every ``summary.json`` below ``root/runs`` (or ``root`` itself), sorted by path."""
    base = os.path.join(root, "runs") if os.path.isdir(os.path.join(root, "runs")) else root
    paths = sorted(glob.glob(os.path.join(base, "**", "summary.json"), recursive=True))
    runs = []
    for path in paths:
        summary = read_json(path)
        for key in ("teacher", "sequence_length", "test_scores"):
            if key not in summary:
                raise UTSDError(f"{path} is not a utsd run summary (no {key!r})")
        summary["run_dir"] = os.path.dirname(path)
        runs.append(summary)
    if not runs:
        raise UTSDError(f"no run summaries found under {base}")
    return runs


def adaptation_curve(summary: dict[str, Any], horizon: int) -> np.ndarray:
    """Normalized test score after 0, 1, …, H environments (Figure 5's y-values).

    A sequence that ends early because the student became competent stops training, so its
    last score holds for the remaining steps.
    """
    scores = [summary.get("initial_test_score")] + list(summary["test_scores"])
    if any(s is None for s in scores):
        raise UTSDError(f"{summary.get('run_dir', 'a run')} has no test scores per step")
    out = np.full(horizon + 1, float(scores[-1]))
    n = min(len(scores), horizon + 1)
    out[:n] = scores[:n]
    return out


def teacher_seed(summary: dict[str, Any]) -> int:
    return int(summary.get("teacher_seed", summary.get("seed", 0)))


def has_curve(summary: dict[str, Any]) -> bool:
    """Whether a run measured the test set in every state (``track_test`` true)."""
    scores = [summary.get("initial_test_score")] + list(summary["test_scores"])
    return all(s is not None for s in scores)


def aggregate(runs: list[dict[str, Any]], horizon: int | None = None) -> dict[str, Any]:
    """Per-teacher statistics: sequence length and final test score (mean ± sd over seeds),
    adaptation curves (mean ± s.e. over seeds; None for a teacher with a run that measured the
    test set only at the end) and the per-seed × per-student score matrix."""
    if horizon is None:
        horizon = max(int(r.get("horizon", r["sequence_length"])) for r in runs)
    by_teacher: dict[str, dict[int, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        by_teacher[r["teacher"]][teacher_seed(r)].append(r)
    out: dict[str, Any] = {}
    for teacher, seeds in sorted(by_teacher.items()):
        seed_ids = sorted(seeds)
        lengths = np.array([np.mean([r["sequence_length"] for r in seeds[s]]) for s in seed_ids])
        finals = np.array([np.mean([r["final_test_score"] for r in seeds[s]]) for s in seed_ids])
        tracked = all(has_curve(r) for s in seed_ids for r in seeds[s])
        curves = (
            np.array(
                [
                    np.mean([adaptation_curve(r, horizon) for r in seeds[s]], axis=0)
                    for s in seed_ids
                ]
            )
            if tracked
            else None
        )
        students = sorted({student_key(r) for r in runs if r["teacher"] == teacher})
        matrix = np.full((len(seed_ids), len(students)), np.nan)
        for i, s in enumerate(seed_ids):
            for r in seeds[s]:
                matrix[i, students.index(student_key(r))] = r["final_test_score"]
        n = len(seed_ids)
        out[teacher] = {
            "seeds": seed_ids,
            "runs": sum(len(v) for v in seeds.values()),
            "sequence_length_mean": float(lengths.mean()),
            "sequence_length_sd": float(lengths.std(ddof=1)) if n > 1 else 0.0,
            "final_test_mean": float(finals.mean()),
            "final_test_sd": float(finals.std(ddof=1)) if n > 1 else 0.0,
            "competent_fraction": float(
                np.mean([r["terminated"] for v in seeds.values() for r in v])
            ),
            # the mean length above counts a run that never became competent as H
            "competent_runs": int(sum(r["terminated"] for v in seeds.values() for r in v)),
            "sequence_length_competent_mean": _mean_or_none(
                [r["sequence_length"] for v in seeds.values() for r in v if r["terminated"]]
            ),
            # runs whose sequence ended after t environments, t = 0..H (the figure marks them)
            "sequence_end_counts": np.bincount(
                [min(int(r["sequence_length"]), horizon) for v in seeds.values() for r in v],
                minlength=horizon + 1,
            ).tolist(),
            "curve_mean": None if curves is None else curves.mean(axis=0).tolist(),
            "curve_se": None
            if curves is None
            else (curves.std(axis=0, ddof=1) / np.sqrt(n)).tolist()
            if n > 1
            else [0.0] * (horizon + 1),
            "students": students,
            "score_matrix": matrix.tolist(),
            "wall_seconds": float(sum(run_seconds(r) for v in seeds.values() for r in v)),
            "typical_sequence": _typical_sequence([r for v in seeds.values() for r in v]),
        }
    return out


def cost_seconds(record: dict[str, Any]) -> float:
    """The process time a run summary or training row records: its ``process_seconds`` (CPU
    time of the process that ran it, which a busy machine does not inflate), or, in records
    written before that was kept, its ``wall_seconds``."""
    value = record.get("process_seconds")
    return float(record.get("wall_seconds", 0.0) if value is None else value)


def run_seconds(summary: dict[str, Any]) -> float:
    """A run's own share of the process time it took (:func:`cost_seconds`), divided among
    the ``lockstep_members`` that ran with it in one batched population (each of their
    summaries records the whole batch's time)."""
    members = int(summary.get("lockstep_members", 1) or 1)
    return cost_seconds(summary) / max(members, 1)


def _mean_or_none(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def student_key(summary: dict[str, Any]) -> str:
    """Which held-out student a run taught (its index in the comparison, then its label)."""
    label = summary.get("student_label", summary["student"])
    return f"{summary['student_index']}-{label}" if "student_index" in summary else label


def _typical_sequence(runs: list[dict[str, Any]]) -> list[Any]:
    """The sequence of the run whose length is the median length."""
    ordered = sorted(runs, key=lambda r: (r["sequence_length"], r["run_dir"]))
    return ordered[len(ordered) // 2]["sequence"]


def rliable_intervals(
    stats: dict[str, Any], reps: int = 2000, seed: int = 0
) -> dict[str, dict[str, float]]:
    """IQM and optimality gap of final test scores with stratified-bootstrap 95% CIs (rliable).

    The score matrix of a teacher is (runs = seeds) × (tasks = held-out students), normalized
    scores in [0, 1] with 1 optimal, as rliable expects.

    rliable's stratified bootstrap draws its resamples from NumPy's global generator (it
    ignores ``random_state``), so each teacher's bootstrap runs with the global generator
    seeded from ``seed`` and the teacher's name, and the caller's global state is restored:
    the same runs give the same intervals, whichever other teachers are in the report.
    """
    from rliable import library as rly
    from rliable import metrics

    scores = {
        t: np.nan_to_num(np.asarray(s["score_matrix"], dtype=float)) for t, s in stats.items()
    }

    def both(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_optimality_gap(x)])

    import warnings

    point, interval = {}, {}
    saved = np.random.get_state()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            for t, matrix in scores.items():
                np.random.seed(derive_seed(seed, "bootstrap", t))
                p, i = rly.get_interval_estimates({t: matrix}, both, reps=reps)
                point[t], interval[t] = p[t], i[t]
    finally:
        np.random.set_state(saved)
    return {
        t: {
            "iqm": float(point[t][0]),
            "iqm_low": float(interval[t][0, 0]),
            "iqm_high": float(interval[t][1, 0]),
            "optimality_gap": float(point[t][1]),
            "optimality_gap_low": float(interval[t][0, 1]),
            "optimality_gap_high": float(interval[t][1, 1]),
        }
        for t in scores
    }
