"""The meta-teacher adapts: on two synthetic kinds of student that need different θ (and look
the same until the teacher has tried something), its posterior separates the kinds and its θ
differ, where the single-task ablation cannot tell them apart (benchmarks/pearl_two_kinds.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "pearl_two_kinds.py"


def load_bench():
    spec = importlib.util.spec_from_file_location("pearl_two_kinds", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_posterior_separates_two_kinds_and_the_chosen_theta_differ():
    bench = load_bench()
    meta = bench.train_and_test("meta", episodes=200, updates=20, students=8, seed=0)
    single = bench.train_and_test("single-task", episodes=200, updates=20, students=8, seed=0)
    for kind in "AB":  # after the first θ, mostly the kind's own good θ
        assert meta[kind]["good_fraction"] >= 0.45, (kind, meta[kind])
    centre = {k: np.mean(meta[k]["posterior_means"], axis=0) for k in "AB"}
    assert np.linalg.norm(centre["A"] - centre["B"]) > 0.5
    mean_length = {name: np.mean(r["A"]["lengths"] + r["B"]["lengths"]) for name, r in
                   (("meta", meta), ("single-task", single))}  # fmt: skip
    assert mean_length["meta"] < mean_length["single-task"] - 0.8, mean_length


def test_the_synthetic_student_learns_only_on_its_kinds_theta():
    bench = load_bench()
    student = bench.KindStudent(None, bench.GOOD["A"])
    student.learn(np.array([12.0]), 5)
    assert student.evaluate([np.array([1.0])] * 2, 1, 0).tolist() == [0.0, 0.0]
    for m in (1, 2, 3):
        student.learn(np.array([float(m)]), 5)
    assert (
        student.evaluate([np.array([6.0])], 1, 0).tolist() == [1.0] and student.steps_trained == 20
    )
