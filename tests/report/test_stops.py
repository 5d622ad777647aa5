"""Stops checked on the test set: a run that ended at validation competence, counted as a false
stop when some test θ is still below 1 − ε."""

from utsd.report.stops import is_test_competent, validation_stops, validation_stops_lines


def _run(teacher, terminated, scores, **extra):
    return {
        "teacher": teacher,
        "terminated": terminated,
        "final_test_scores_per_theta": scores,
        **extra,
    }


def test_competence_on_the_test_set_uses_the_validation_rule():
    assert is_test_competent({"1": 1.0, "12": 0.95}, 0.05)
    assert not is_test_competent({"1": 1.0, "12": 0.9499}, 0.05)
    assert is_test_competent({"1": 0.9}, 0.1)


def test_false_stops_are_counted_with_the_theta_they_missed():
    runs = [
        _run("qd", True, {"1": 1.0, "11": 0.91, "12": 0.93}),
        _run("qd", True, {"1": 1.0, "11": 0.99, "12": 0.94}),
        _run("qd", True, {"1": 1.0, "11": 0.99, "12": 0.99}),
        _run("qd", False, {"1": 0.2, "11": 0.0, "12": 0.0}),  # never stopped: not counted
        _run("qd", True, {"1": 0.2}, stop_at_competence=False),  # trained past competence
        _run("human", False, {"1": 1.0}),
    ]
    table = validation_stops(runs, ["human", "qd"], 0.05)
    assert table == {
        "qd": {
            "stops": 3,
            "test_competent": 1,
            "false_stops": 2,
            "lowest_missed": 0.91,
            "missed_thetas": {"11": 1, "12": 2},
        }
    }
    lines = "\n".join(validation_stops_lines(table, 0.05))
    assert "| qd | 3 | 1 | 2 | 0.910 | 11 (1), 12 (2) |" in lines
    assert validation_stops(runs[3:4], ["qd"], 0.05) is None
    assert validation_stops_lines(None, 0.05) == []


def test_the_reports_epsilon_is_the_comparisons_then_the_familys():
    from utsd.report.build import mdp_epsilon
    from utsd.teacher_mdp import TeacherMDPConfig

    assert mdp_epsilon({"mdp": {"epsilon": 0.2}}, "lunar") == 0.2
    assert mdp_epsilon({"mdp": {"track_test": "final"}}, "lunar") == 0.1  # the family's default
    assert mdp_epsilon({}, "no_such_domain") == TeacherMDPConfig.epsilon
    assert mdp_epsilon({}) == TeacherMDPConfig.epsilon
