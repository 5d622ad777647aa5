"""The report's per-held-out-student table: each (teacher, student) cell over seeds alone."""

import pytest

from utsd.report.per_student import per_student, per_student_lines


def run(teacher, seed, idx, length, final, terminated):
    return {
        "teacher": teacher,
        "teacher_seed": seed,
        "student_index": idx,
        "student": f"s{idx}",
        "student_label": f"s{idx}",
        "sequence_length": length,
        "final_test_score": final,
        "terminated": terminated,
        "run_dir": f"{teacher}{seed}{idx}",
    }


RUNS = [
    run("a", 0, 0, 2, 1.0, True),
    run("a", 1, 0, 4, 0.6, False),
    run("a", 0, 1, 4, 0.2, False),
    run("a", 1, 1, 4, 0.4, False),
    run("b", 0, 0, 3, 0.9, True),
]


def test_cells_are_taken_over_seeds_per_student():
    table = per_student(RUNS, ["a", "b"])
    assert table["students"] == ["0-s0", "1-s1"]
    a0 = table["teachers"]["a"]["0-s0"]
    assert a0["runs"] == 2 and a0["competent_runs"] == 1
    assert a0["final_test_mean"] == pytest.approx(0.8)
    assert a0["final_test_sd"] == pytest.approx(0.2828427, rel=1e-6)
    assert a0["sequence_length_mean"] == pytest.approx(3.0)
    assert table["teachers"]["a"]["1-s1"]["final_test_mean"] == pytest.approx(0.3)
    # a teacher that never taught a student has no cell, and one run has no spread
    assert "1-s1" not in table["teachers"]["b"]
    assert table["teachers"]["b"]["0-s0"]["final_test_sd"] == 0.0


def test_markdown_has_a_column_per_student_and_a_dash_for_missing_cells():
    lines = per_student_lines(per_student(RUNS, ["a", "b"]))
    header = next(line for line in lines if line.startswith("| teacher |"))
    assert header == "| teacher | 0-s0 | 1-s1 |"
    row_a = next(line for line in lines if line.startswith("| a |"))
    assert "0.800 ± 0.283 · 3.0 · 1/2" in row_a and "0.300 ± 0.141 · 4.0 · 0/2" in row_a
    row_b = next(line for line in lines if line.startswith("| b |"))
    assert row_b.endswith("| — |")


def test_one_student_adds_no_table():
    one = [r for r in RUNS if r["student_index"] == 0]
    assert per_student_lines(per_student(one, ["a", "b"])) == []


def test_paired_cells_against_the_reference_pair_by_seed_within_a_student():
    runs = RUNS + [run("b", 1, 0, 4, 0.4, False)]  # b now taught s0 in seeds 0 and 1
    table = per_student(runs, ["a", "b"], reference="b")
    assert table["reference"] == "b"
    diff = table["teachers"]["a"]["0-s0"]["final_test_vs_reference"]
    # seed 0: 1.0 − 0.9, seed 1: 0.6 − 0.4
    assert diff["n"] == 2 and diff["mean"] == pytest.approx(0.15)
    assert diff["low"] < 0.15 < diff["high"]
    assert table["teachers"]["a"]["1-s1"]["final_test_vs_reference"] is None  # b never taught s1
    assert "final_test_vs_reference" not in table["teachers"]["b"]["0-s0"]
    lines = per_student_lines(table)
    row = next(line for line in lines if line.startswith("| a | +"))
    assert row.startswith("| a | +0.150 [") and row.endswith("| — |")


def test_length_differences_are_shown_only_where_lengths_differ():
    runs = RUNS + [run("b", 1, 0, 4, 0.4, False)]
    table = per_student(runs, ["a", "b"], reference="b")
    length = table["teachers"]["a"]["0-s0"]["sequence_length_vs_reference"]
    assert length["mean"] == pytest.approx(((2 - 3) + (4 - 4)) / 2)
    text = "\n".join(per_student_lines(table))
    assert "sequence length teacher − b" in text
    same = [dict(r, sequence_length=4) for r in runs]
    text = "\n".join(per_student_lines(per_student(same, ["a", "b"], reference="b")))
    assert "final test score teacher − b" in text and "sequence length teacher − b" not in text


def test_the_reference_alone_has_no_difference_tables():
    alone = [r for r in RUNS if r["teacher"] == "a"]
    lines = per_student_lines(per_student(alone, ["a"], "a"))
    assert any(line.startswith("| a |") for line in lines)
    assert not any("teacher − a" in line for line in lines)
