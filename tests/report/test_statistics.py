"""The report's statistics against independent computations on fixed arrays."""

from __future__ import annotations

import numpy as np
import pytest

from utsd.report.aggregate import rliable_intervals
from utsd.report.paired import (
    detected,
    mean_interval,
    paired_difference,
    paired_tables,
    reference_teacher,
)


def test_mean_interval_is_the_student_t_interval():
    iv = mean_interval(np.array([1.0, 2.0, 3.0, 4.0]))
    half = 3.182446305284263 * np.std([1, 2, 3, 4], ddof=1) / 2  # t_{0.975, 3} · s / √4
    assert iv["mean"] == 2.5 and iv["n"] == 4
    assert iv["low"] == pytest.approx(2.5 - half) and iv["high"] == pytest.approx(2.5 + half)
    assert detected(iv) and not detected(mean_interval(np.array([-1.0, 1.0, 0.5])))
    assert mean_interval(np.array([3.0])) == {"mean": 3.0, "low": 3.0, "high": 3.0, "n": 1}


def _run(teacher, seed, student, length, score):
    return {
        "teacher": teacher,
        "teacher_seed": seed,
        "student_index": student,
        "sequence_length": length,
        "final_test_score": score,
    }


def test_paired_difference_pairs_by_seed_and_student():
    runs = [_run("a", k, i, 5 + k + i, 0.5) for k in range(3) for i in range(2)]
    runs += [_run("b", k, i, 7 + k + i + (i == 1) * k, 0.5) for k in range(3) for i in range(2)]
    runs.append(_run("b", 9, 0, 12, 0.0))  # a seed only b has: not paired
    d = paired_difference(runs, "a", "b", "sequence_length")
    # per seed: mean over students of a − b = (−2 + (−2 − k)) / 2 = −2 − k/2 for k = 0, 1, 2
    assert d["n"] == 3 and d["mean"] == pytest.approx(-2.5)
    assert paired_difference(runs, "a", "b", "final_test_score")["mean"] == 0.0
    assert reference_teacher(["dr", "human", "meta"]) == "meta"
    assert reference_teacher(["dr", "human"]) == "human"


def test_paired_tables_add_the_human_sequence_as_a_second_reference_beside_meta():
    runs = [
        _run(t, k, i, length + k, 0.5)
        for t, length in (("meta", 6), ("human", 8), ("dr", 9))
        for k in range(3)
        for i in range(2)
    ]
    tables = paired_tables(runs, ["human", "dr", "meta"])
    assert [t["reference"] for t in tables] == ["meta", "human"]
    assert list(tables[0]["against"]) == ["human", "dr"]
    assert list(tables[1]["against"]) == ["dr", "meta"]
    assert tables[1]["against"]["meta"]["sequence_length"]["mean"] == pytest.approx(-2.0)
    # without the meta-teacher the human sequence is the one reference
    assert [t["reference"] for t in paired_tables(runs, ["human", "dr"])] == ["human"]
    assert [t["reference"] for t in paired_tables(runs, ["dr", "meta"])] == ["meta"]


def test_iqm_and_optimality_gap_match_an_independent_computation():
    from scipy import stats

    matrix = np.array([[0.1, 0.9, 1.0, 0.4], [0.7, 0.2, 0.95, 1.0], [0.3, 0.8, 0.6, 0.0]])
    iv = rliable_intervals({"t": {"score_matrix": matrix.tolist()}}, reps=200)["t"]
    assert iv["iqm"] == pytest.approx(stats.trim_mean(matrix.reshape(-1), 0.25))
    assert iv["optimality_gap"] == pytest.approx(np.mean(np.maximum(1.0 - matrix, 0.0)))
    assert iv["iqm_low"] <= iv["iqm"] <= iv["iqm_high"]
