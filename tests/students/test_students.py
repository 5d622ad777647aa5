import numpy as np
import pytest
import yaml

from utsd.errors import UTSDError
from utsd.students import SB3Student, StudentSpec, check_student, make_student, parse_spec


def test_parse_cli_spec_with_family_defaults(bitflip):
    spec = parse_spec("ppo:net=128x128,lr=3e-4,pretrain=5000", bitflip.student_defaults)
    assert spec.algo == "ppo" and spec.net == (128, 128) and spec.lr == 3e-4
    assert spec.pretrain == 5000
    # keys the text does not set come from the family's calibrated defaults
    for key, val in bitflip.student_defaults("ppo").items():
        if key not in ("net", "lr"):
            assert spec.to_dict()[key] == val
    assert parse_spec(spec.to_string()) == spec


def test_parse_yaml_file_and_mapping(tmp_path, bitflip):
    path = tmp_path / "student.yaml"
    path.write_text(yaml.safe_dump({"algo": "dqn", "net": [32, 32], "lr": 5e-4, "gamma": 0.9}))
    spec = parse_spec(str(path))
    assert spec.algo == "dqn" and spec.net == (32, 32) and spec.hyper["gamma"] == 0.9
    assert parse_spec({"algo": "a2c", "n_steps": 8}).hyper["n_steps"] == 8


@pytest.mark.parametrize(
    "text, needle",
    [
        ("ppo:nett=64", "nett"),
        ("ppo:n_steps=1.5", "n_steps"),
        ("ppo:net=abc", "net"),
        ("ppo:lr=-1", "lr"),
        ("qlearn", "algorithm"),
        ("ppo:pretrain=-5", "pretrain"),
        ("ppo:gamma", "key=value"),
        ("missing.yaml", "does not exist"),
        ("dqn:n_epochs=3", "n_epochs"),
    ],
)
def test_bad_specs_name_the_problem(text, needle, bitflip):
    # the spec parser checks our own keys, the backend that trains it the algorithm's keys
    with pytest.raises(UTSDError, match=needle):
        check_student(bitflip, parse_spec(text))


def test_learn_continues_the_same_model_and_evaluate_is_batched(bitflip):
    spec = parse_spec("ppo:n_envs=4,n_steps=32,batch_size=64,n_epochs=2", bitflip.student_defaults)
    student = make_student(bitflip, spec.with_seed(0))
    model = student.model
    before = student.state_fingerprint()
    taken = student.learn(np.array([2.0]), 256)
    assert taken >= 256 and student.steps_trained == taken
    student.learn(np.array([3.0]), 128)
    assert student.model is model and student.steps_trained >= 384
    assert student.state_fingerprint() != before
    assert student.vec.core.m.tolist() == [3] * 4
    scores = student.evaluate(bitflip.test_set(), 10, seed=0)
    assert scores.shape == (12,) and np.all((0 <= scores) & (scores <= 1))


def test_same_seed_same_student(bitflip):
    spec = parse_spec("ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1", bitflip.student_defaults)
    runs = []
    for _ in range(2):
        s = make_student(bitflip, spec.with_seed(5))
        s.learn(np.array([4.0]), 128)
        runs.append((s.state_fingerprint(), s.evaluate(bitflip.test_set(), 5, 1)))
    assert runs[0][0] == runs[1][0] and np.array_equal(runs[0][1], runs[1][1])


def test_dqn_absolute_exploration_schedule(bitflip):
    spec = parse_spec("dqn:explore_steps=200,learning_starts=10", bitflip.student_defaults)
    student = make_student(bitflip, spec)
    student.learn(np.array([1.0]), 100)
    eps_mid = student.model.exploration_rate
    student.learn(np.array([2.0]), 150)
    assert 0.4 < eps_mid < 0.6  # halfway through 200 absolute steps, not restarted per task
    assert student.model.exploration_rate == pytest.approx(0.05)
    assert student.value(np.zeros((3, 36), np.float32)).shape == (3,)


def test_pretraining_counts_steps(bitflip):
    spec = parse_spec(
        "ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1,pretrain=64", bitflip.student_defaults
    )
    student = SB3Student(bitflip, spec)
    assert student.steps_trained >= 64


def test_negative_steps_rejected(bitflip):
    student = make_student(
        bitflip, parse_spec("ppo:n_envs=2,n_steps=32,batch_size=32", bitflip.student_defaults)
    )
    with pytest.raises(UTSDError, match="steps"):
        student.learn(np.array([1.0]), -1)


def test_spec_object_is_validated():
    with pytest.raises(UTSDError, match="net"):
        StudentSpec(net=(0,))
