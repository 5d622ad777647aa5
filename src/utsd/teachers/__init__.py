"""Teachers: one file per algorithm, all behind the :class:`Teacher` protocol; their registry
lines are here."""

from __future__ import annotations

from typing import Any

from utsd.domains.base import EnvFamily
from utsd.runtime.registry import Registry
from utsd.teachers.accel import ACCELTeacher
from utsd.teachers.alp_gmm import ALPGMMTeacher
from utsd.teachers.base import (
    LearningTeacher,
    Teacher,
    TeachingContext,
    Transition,
    check_learning_teacher,
)
from utsd.teachers.direct import DirectTeacher
from utsd.teachers.dr import DRTeacher
from utsd.teachers.fixed import FixedBestTeacher, FixedTeacher
from utsd.teachers.minimax import MinimaxTeacher
from utsd.teachers.paired import PAIREDTeacher
from utsd.teachers.pearl import PEARLTeacher
from utsd.teachers.plr import PLRTeacher
from utsd.teachers.single_task import SingleTaskTeacher

#: Teacher factories by name: ``factory(family, **options) -> Teacher``.
TEACHERS: Registry[Teacher] = Registry("teacher")
TEACHERS.register("human", FixedTeacher)
TEACHERS.register("fixed", FixedTeacher)
TEACHERS.register("fixed-best", FixedBestTeacher)
TEACHERS.register("dr", DRTeacher)
TEACHERS.register("direct", DirectTeacher)
TEACHERS.register("alp-gmm", ALPGMMTeacher)
TEACHERS.register("minimax", MinimaxTeacher)
TEACHERS.register("paired", PAIREDTeacher)
TEACHERS.register("plr", PLRTeacher)
TEACHERS.register("accel", ACCELTeacher)
TEACHERS.register("meta", PEARLTeacher)
TEACHERS.register("single-task", SingleTaskTeacher)


def register_teacher(name: str, factory: Any) -> None:
    """Make a teacher available under ``name``; a trainable one is checked against the
    :class:`LearningTeacher` protocol here, once."""
    check_learning_teacher(name, factory)
    TEACHERS.register(name, factory)


def is_trainable(name: str) -> bool:
    """True for teachers that learn across students (trained by ``utsd train-teacher``)."""
    return bool(getattr(TEACHERS.get(name), "trainable", False))


def make_teacher(name: str, family: EnvFamily, **options: Any) -> Teacher:
    """Build a teacher by name; unknown names and options raise :class:`UTSDError`."""
    check_learning_teacher(name, TEACHERS.get(name))
    teacher = TEACHERS.make(name, family, **options)
    teacher.name = name
    return teacher


__all__ = [
    "Teacher",
    "LearningTeacher",
    "TeachingContext",
    "Transition",
    "FixedTeacher",
    "DRTeacher",
    "TEACHERS",
    "is_trainable",
    "make_teacher",
    "register_teacher",
]
