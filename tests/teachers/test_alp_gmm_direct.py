"""ALP-GMM and the direct (hardest-θ) baseline: the formulas, the sampling, real runs."""

from __future__ import annotations

import numpy as np
import pytest

import utsd
from utsd.errors import UTSDError
from utsd.experiments.run import run_sequence
from utsd.students import make_student, parse_spec
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import make_teacher
from utsd.teachers.alp_gmm import absolute_learning_progress, fit_mixture, sample_from_mixture

TINY = "ppo:net=16x16"
MDP = TeacherMDPConfig(budget=200, horizon=5, eval_episodes=8)


def test_alp_is_the_competence_change_to_the_nearest_earlier_theta():
    past = np.array([[0.0], [0.5], [1.0]])
    competence = np.array([0.9, 0.2, 0.4])
    # nearest earlier θ of 0.55 is 0.5 (competence 0.2)
    assert absolute_learning_progress(np.array([0.55]), 0.7, past, competence) == pytest.approx(0.5)
    assert absolute_learning_progress(np.array([0.95]), 0.1, past, competence) == pytest.approx(0.3)
    assert absolute_learning_progress(np.array([0.3]), 0.5, past[:0], competence[:0]) == 0.0


def test_theta_is_drawn_where_learning_progress_is_high():
    rng = np.random.default_rng(0)
    high = np.column_stack([rng.normal(0.8, 0.03, 20), rng.normal(0.6, 0.02, 20)])
    low = np.column_stack([rng.normal(0.2, 0.03, 20), rng.normal(0.01, 0.005, 20)])
    gmm = fit_mixture(np.vstack([high, low]), max_components=4, seed=0)
    draws = np.array([sample_from_mixture(gmm, 1, rng)[0] for _ in range(400)])
    assert np.mean(np.abs(draws - 0.8) < 0.15) > 0.9
    assert ((draws >= 0) & (draws <= 1)).all()


def run(bitflip, name, seed=0, **options):
    spec = parse_spec(TINY, bitflip.student_defaults)
    teacher = make_teacher(name, bitflip, **options)
    summary = run_sequence(
        bitflip, teacher, make_student(bitflip, spec.with_seed(seed + 1)), MDP, seed
    )
    return teacher, summary


def test_alp_gmm_runs_a_real_sequence_measures_each_theta_and_is_reproducible(bitflip):
    _, summary = run(bitflip, "alp-gmm", seed=4, bootstrap=2, random_ratio=0.0)
    n = summary["sequence_length"]
    assert len(summary["alp"]) == len(summary["competence"]) == n
    assert (
        summary["alp"][0] == 0.0
        and len(summary["sequence"]) == MDP.horizon
        and all(0.0 <= c <= 1.0 for c in summary["competence"])
    )
    assert summary["evaluation_only_rollouts"] == n
    assert all(isinstance(m, int) and 1 <= m <= 12 for m in summary["sequence"])
    _, again = run(bitflip, "alp-gmm", seed=4, bootstrap=2, random_ratio=0.0)
    assert again["sequence"] == summary["sequence"] and again["alp"] == summary["alp"]


@pytest.mark.parametrize(
    "options, match",
    [({"random_ratio": 1.5}, "random_ratio"), ({"bootstrap": 1}, "bootstrap")],
)
def test_alp_gmm_rejects_bad_options(bitflip, options, match):
    with pytest.raises(UTSDError, match=match):
        make_teacher("alp-gmm", bitflip, **options)


def test_direct_gives_the_target_task_every_step(bitflip):
    _, summary = run(bitflip, "direct")
    assert summary["sequence"] == [12] * summary["sequence_length"]
    _, summary = run(bitflip, "direct", theta=[7])
    assert set(summary["sequence"]) == {7}


def test_alp_gmm_in_ask_tell_learns_from_told_competence():
    session = utsd.load_teacher("alp-gmm", domain="bitflip", bootstrap=2).start(seed=0)
    k = len(session.validation_set)
    session.tell([0.0] * k)
    assert session.told_returns == ("student",)
    for c in (0.2, 0.6, 0.9, 0.95):
        session.ask()
        session.tell([c] * k, returns={"student": [c]})
    assert session._teacher.competence == pytest.approx([0.2, 0.6, 0.9, 0.95])
