"""The extension points: registries of families, student backends and teachers, each a name →
factory map with one registry line, and the protocols checked once with a clear error."""

from __future__ import annotations

import numpy as np
import pytest

from utsd.domains import FAMILIES, make_family
from utsd.errors import UTSDError
from utsd.experiments.run import RunConfig, execute_run
from utsd.runtime.registry import Registry
from utsd.students import (
    STUDENT_BACKENDS,
    Student,
    StudentBackend,
    check_student,
    make_student,
    parse_spec,
    register_backend,
)
from utsd.teachers import TEACHERS, LearningTeacher, Teacher, make_teacher, register_teacher

TINY = {"budget": 64, "horizon": 2, "eval_episodes": 5}


def test_registry_names_the_known_entries_and_bad_options():
    reg: Registry[dict] = Registry("widget")
    reg.register("a", dict)
    assert reg.names() == ["a"] and "a" in reg and len(reg) == 1
    with pytest.raises(UTSDError, match="unknown widget 'b'; choose one of: a"):
        reg.get("b")
    with pytest.raises(UTSDError, match="widget 'a': bad option"):
        reg.make("a", 1, 2, 3)
    with pytest.raises(UTSDError, match="no ':'"):
        reg.register("x:y", dict)


def test_domains_by_name_or_import_path():
    assert "bitflip" in FAMILIES
    assert make_family("utsd.domains.bitflip:BitFlipFamily", n_bits=4).n_bits == 4
    with pytest.raises(UTSDError, match="unknown domain 'nope'; choose one of: .*bitflip"):
        make_family("nope")
    with pytest.raises(UTSDError, match="cannot import domain"):
        make_family("no_such_module:Family")


class ConstantStudent(Student):
    """A student of a backend of our own: it always flips bit 0 and learns by counting."""

    def __init__(self, family, spec):
        self.family, self.spec, self._steps = family, spec, 0

    def learn(self, theta, steps):
        self._steps += int(steps)
        return int(steps)

    def act(self, obs):
        return np.zeros(len(obs), dtype=np.int64)

    @property
    def steps_trained(self):
        return self._steps

    def save(self, path):
        pass


def _check_constant(family, spec):
    if spec.algo != "constant":
        raise UTSDError(f"the constant backend trains 'constant' students, not {spec.algo!r}")


def test_a_student_backend_of_our_own_is_one_registry_line(tmp_path, bitflip):
    assert STUDENT_BACKENDS.names()[:2] == ["sb3", "batched"]
    with pytest.raises(UTSDError, match="unknown student backend 'constant'"):
        check_student(bitflip, parse_spec("constant"), "constant")
    register_backend(StudentBackend("constant", _check_constant, ConstantStudent))
    try:
        student = make_student(bitflip, parse_spec("constant"), "constant")
        assert student.learn(np.array([1.0]), 10) == 10 and not student.has_value
        with pytest.raises(UTSDError, match="no value function"):
            student.value(np.zeros((1, 36)))
        with pytest.raises(UTSDError, match="not 'ppo'"):
            check_student(bitflip, parse_spec("ppo"), "constant")
        # every command takes it: a whole run with the human sequence
        cfg = RunConfig(
            teacher="human", student="constant", student_backend="constant", mdp=dict(TINY)
        )
        summary = execute_run(cfg, str(tmp_path / "run"), progress=False)
        assert summary["sequence"] == [1, 2] and summary["student_steps"] == 128
    finally:
        STUDENT_BACKENDS._factories.pop("constant")


class Hardest(Teacher):
    """Always the last θ of the teacher range."""

    def __init__(self, family):
        self.family = family

    def act(self, obs, info):
        return self.family.encode(self.family.bounds("teacher")[1])


class HalfLearning(LearningTeacher):
    """Says it learns, but implements nothing of the protocol."""

    def act(self, obs, info):
        return 0


def test_a_teacher_of_our_own_is_one_registry_line(tmp_path):
    register_teacher("hardest", Hardest)
    try:
        cfg = RunConfig(teacher="hardest", student="ppo", mdp=dict(TINY))
        summary = execute_run(cfg, str(tmp_path / "run"), progress=False)
        assert summary["sequence"] == [12, 12]
    finally:
        TEACHERS._factories.pop("hardest")


def test_a_learning_teacher_is_checked_against_the_protocol_once(bitflip):
    with pytest.raises(
        UTSDError,
        match="missing build, episode_record, learn_from, load, "
        "load_policy_state, policy_state, save",
    ):
        register_teacher("half", HalfLearning)
    assert "half" not in TEACHERS
    for name in ("meta", "single-task", "paired", "minimax"):
        assert isinstance(make_teacher(name, bitflip), LearningTeacher)
    with pytest.raises(UTSDError, match="unknown teacher 'nope'; choose one of"):
        make_teacher("nope", bitflip)
