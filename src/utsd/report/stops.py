"""Stops checked on the test set: does the validation set end sequences at test competence?

A sequence ends when the student is competent on every *validation* environment,
Enc_i ≥ 1 − ε for all i (the teacher MDP's termination; paper §"Teacher MDP"). The validation
set is smaller than the test set (the QD set), so a run may stop while some test θ is still below
1 − ε: a false stop. For each teacher, over its runs that stopped: how many were competent on
every test θ at the stop (the final test scores per θ), and the lowest test score of a θ among
those that were not (how near a miss is).
"""

from __future__ import annotations

from typing import Any

from utsd.report.past_competence import is_past_competence


def is_test_competent(scores_per_theta: dict[str, float], epsilon: float) -> bool:
    """Competent on the test set: every θ's score ≥ 1 − ε (the validation rule, on the test)."""
    return all(float(v) >= 1.0 - epsilon for v in scores_per_theta.values())


def validation_stops(
    runs: list[dict[str, Any]], teachers: list[str], epsilon: float
) -> dict[str, Any] | None:
    """Per teacher: ``stops`` (runs that ended at validation competence), ``test_competent``
    (of those, competent on the test set too), ``false_stops``, ``lowest_missed`` (the lowest
    per-θ test score among the false stops, None without any) and ``missed_thetas`` (θ as
    recorded → false stops it was below 1 − ε in); None when no run stopped with
    its per-θ test scores recorded."""
    out: dict[str, Any] = {}
    for name in teachers:
        stopped = [
            r
            for r in runs
            if r["teacher"] == name
            and r.get("terminated")
            and not is_past_competence(r)
            and r.get("final_test_scores_per_theta")
        ]
        if not stopped:
            continue
        missed = [
            r["final_test_scores_per_theta"]
            for r in stopped
            if not is_test_competent(r["final_test_scores_per_theta"], epsilon)
        ]
        below: dict[str, int] = {}
        for m in missed:
            for theta, v in m.items():
                if float(v) < 1.0 - epsilon:
                    below[theta] = below.get(theta, 0) + 1
        out[name] = {
            "stops": len(stopped),
            "test_competent": len(stopped) - len(missed),
            "false_stops": len(missed),
            "lowest_missed": min((min(map(float, m.values())) for m in missed), default=None),
            "missed_thetas": below,
        }
    return out or None


def validation_stops_lines(table: dict[str, Any] | None, epsilon: float) -> list[str]:
    """The report's section on stops checked against the test set (empty without stops)."""
    if not table:
        return []
    lines = [
        "",
        "## Stops checked on the test set",
        "",
        "A sequence ends when every validation score is ≥ 1 − ε "
        f"(ε = {epsilon:g}). Of the runs that ended so: how many were competent on every test "
        "θ at that point too; a false stop left some test θ below 1 − ε (the lowest such "
        "score, and each θ below 1 − ε with its number of false stops). A θ of the validation "
        "set can miss too: the test set is measured on other episodes.",
        "",
        "| teacher | stops | competent on the test set too | false stops | lowest test score "
        "of a false stop | θ below 1 − ε (false stops) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, d in table.items():
        low = "—" if d["lowest_missed"] is None else f"{d['lowest_missed']:.3f}"
        missed = d.get("missed_thetas") or {}
        where = ", ".join(f"{t} ({n})" for t, n in sorted(missed.items(), key=_order)) or "—"
        lines.append(
            f"| {name} | {d['stops']} | {d['test_competent']} | {d['false_stops']} | {low} "
            f"| {where} |"
        )
    return lines


def _order(item: tuple[str, int]) -> tuple[int, float, str]:
    """θ in numeric order where they are numbers (Bit-Flipping's m), else as written."""
    try:
        return (0, float(item[0]), "")
    except ValueError:
        return (1, 0.0, item[0])
