"""Training past competence: the paper's over-fitting claim (§"Lunar-Lander Domain", Figures 7
and 8: a student that goes on training after it is competent generalizes worse, and stopping at
validation competence prevents that).

Runs made with ``stop_at_competence: false`` train to H and record the step of first
competence and the test score there (:meth:`utsd.experiments.run.SequenceRecord.past_competence`).
For each teacher, over its runs that became competent: the test score at first competence, after
H environments, and their paired difference (after H − at competence; per seed the mean over
held-out students, then a 95% Student-t interval over seeds, as in :mod:`utsd.report.paired`).
A negative interval is over-fitting detected; one that spans zero is no difference detected.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from utsd.report.paired import format_interval, mean_interval


def is_past_competence(run: dict[str, Any]) -> bool:
    """True for a run that trained past competence."""
    return run.get("stop_at_competence") is False


def past_competence(runs: list[dict[str, Any]], teachers: list[str]) -> dict[str, Any] | None:
    """Per teacher: runs, competent runs, mean step of first competence, mean test score at
    first competence and after H, and the paired difference; None without such runs."""
    rows = [r for r in runs if is_past_competence(r)]
    if not rows:
        return None
    out: dict[str, Any] = {}
    for name in teachers:
        mine = [r for r in rows if r["teacher"] == name]
        if not mine:
            continue
        pairs = [
            r
            for r in mine
            if r.get("competent_at") is not None
            and r.get("competent_test_score") is not None
            and r.get("final_test_score") is not None
        ]
        per_seed: dict[int, list[float]] = defaultdict(list)
        for r in pairs:
            seed = int(r.get("teacher_seed", r.get("seed", 0)))
            per_seed[seed].append(float(r["final_test_score"]) - float(r["competent_test_score"]))
        diffs = np.array([np.mean(v) for _, v in sorted(per_seed.items())])
        out[name] = {
            "runs": len(mine),
            "competent_runs": len(pairs),
            "competent_at_mean": _mean([r["competent_at"] for r in pairs]),
            "test_at_competence_mean": _mean([r["competent_test_score"] for r in pairs]),
            "test_after_h_mean": _mean([r["final_test_score"] for r in pairs]),
            "test_after_h_all_mean": _mean(
                [r["final_test_score"] for r in mine if r.get("final_test_score") is not None]
            ),
            "difference": mean_interval(diffs) if diffs.size else None,
        }
    return out


def _mean(values: list[Any]) -> float | None:
    return float(np.mean(values)) if values else None


def _fmt(value: float | None, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def past_competence_lines(table: dict[str, Any] | None, horizon: int) -> list[str]:
    """The report's section on training past competence (empty without such runs)."""
    if not table:
        return []
    lines = [
        "",
        "## Training past competence (over-fitting)",
        "",
        f"These runs went on to H = {horizon} after the student first became competent "
        "(`stop_at_competence: false`), so every sequence above has H environments and the "
        "competent column counts none. Over the runs that became competent: the test score at "
        "first competence (where the run would have stopped) and after H, and after H − at "
        "competence (per seed the mean over students; 95% Student-t interval over seeds; "
        "negative = over-fitting).",
        "",
        "| teacher | competent runs | first competent at | test at competence | test after H "
        "| after H − at competence [95% CI] | test after H, all runs |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, d in table.items():
        diff = format_interval(d["difference"], 3)
        lines.append(
            f"| {name} | {d['competent_runs']}/{d['runs']} | {_fmt(d['competent_at_mean'], 2)} | "
            f"{_fmt(d['test_at_competence_mean'])} | {_fmt(d['test_after_h_mean'])} | {diff} | "
            f"{_fmt(d['test_after_h_all_mean'])} |"
        )
    return lines
