"""Training past competence (``stop_at_competence: false``, the paper's over-fitting question):
the run is the stopping run up to its first competent state, goes on to H, and records the test
score at first competence, on one student (TeacherMDP) and in lockstep (VecTeacherMDP)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from utsd.cli import main
from utsd.errors import UTSDError
from utsd.experiments.lockstep import teach_lockstep
from utsd.experiments.run import run_sequence
from utsd.students import make_student, parse_spec
from utsd.teacher_mdp import TeacherMDP, TeacherMDPConfig
from utsd.teachers import make_teacher

TINY = "ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1"
#: {m = 1}: a few hundred steps make the tiny student competent on it
EASY = [np.array([1.0])]


def _config(stop: bool, track_test="final") -> TeacherMDPConfig:
    return TeacherMDPConfig(
        budget=512,
        horizon=5,
        eval_episodes=10,
        track_test=track_test,
        stop_at_competence=stop,
    )


def _mdp(bitflip, stop: bool) -> TeacherMDP:
    spec = parse_spec(TINY, bitflip.student_defaults)
    return TeacherMDP(
        bitflip, lambda s: make_student(bitflip, spec.with_seed(s)), EASY, _config(stop)
    )


def _steps(mdp: TeacherMDP) -> list[tuple]:
    mdp.reset(seed=0)
    out = []
    for _ in range(mdp.config.horizon):
        obs, reward, term, trunc, info = mdp.step(0)
        out.append((obs, reward, term, trunc, info.get("test_score")))
        if term or trunc:
            break
    return out


def test_the_mdp_goes_on_to_h_and_measures_the_first_competent_state(bitflip):
    stopped, past = _steps(_mdp(bitflip, True)), _steps(_mdp(bitflip, False))
    c = len(stopped)
    assert stopped[-1][2] and c < 5, "the stopping run must reach competence before H"
    assert len(past) == 5 and past[-1][3] and not any(s[2] for s in past)
    for a, b in zip(stopped, past[:c]):  # the same run up to first competence
        assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert past[c - 1][4] == stopped[-1][4]  # the test score where the stopping run ended
    # "final": the test set is measured at first competence and at H, nowhere else
    measured = [i + 1 for i, s in enumerate(past) if s[4] is not None]
    assert measured == sorted({c, 5})


def _human_run(bitflip, stop: bool) -> dict:
    spec = parse_spec(TINY, bitflip.student_defaults).with_seed(3)
    student = make_student(bitflip, spec)
    teacher = make_teacher("fixed", bitflip, sequence=[[1]] * 5)
    return run_sequence(bitflip, teacher, student, _config(stop), 0, validation_set=EASY)


def test_a_run_past_competence_records_where_the_stopping_run_ended(bitflip):
    stopped, past = _human_run(bitflip, True), _human_run(bitflip, False)
    assert stopped["terminated"] and stopped["sequence_length"] < 5
    assert "competent_at" not in stopped  # a stopping run keeps the record's keys
    assert past["stop_at_competence"] is False and past["sequence_length"] == 5
    assert not past["terminated"]
    assert past["competent_at"] == stopped["sequence_length"]
    assert past["competent_test_score"] == stopped["final_test_score"]
    assert past["final_test_score"] is not None


def test_lockstep_members_record_first_competence_too(bitflip):
    spec = parse_spec("ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1", bitflip.student_defaults)
    out = {}
    for stop in (True, False):
        out[stop] = teach_lockstep(
            bitflip,
            spec,
            [11, 12],
            lambda i: make_teacher("fixed", bitflip, sequence=[[1]] * 5),
            [0, 1],
            _config(stop, track_test=True),
            EASY,
        )
    assert any(a["terminated"] for a, _ in out[True]), "a member must reach competence"
    for (a, _), (b, _) in zip(out[True], out[False]):
        assert b["sequence_length"] == 5
        expected = a["sequence_length"] if a["terminated"] else None
        assert b["competent_at"] == expected
        if expected is not None:
            assert b["competent_test_score"] == pytest.approx(a["final_test_score"])
            assert b["test_scores"][:expected] == pytest.approx(a["test_scores"])


def test_stop_at_competence_must_be_a_bool():
    with pytest.raises(UTSDError, match="stop_at_competence"):
        TeacherMDPConfig(budget=10, horizon=2, stop_at_competence="no")


def test_utsd_run_past_competence_flag(tmp_path):
    out = tmp_path / "run"
    result = CliRunner().invoke(
        main,
        [
            "run",
            "--domain",
            "bitflip",
            "--student",
            TINY,
            "--sequence",
            "1,1,1",
            "--budget",
            "512",
            "--horizon",
            "3",
            "--eval-episodes",
            "5",
            "--past-competence",
            "--out",
            str(out),
            "--no-progress",
        ],
    )
    assert result.exit_code == 0, result.output
    assert "trained past competence to H" in result.output
    assert "competent after" in result.output or "never competent" in result.output
