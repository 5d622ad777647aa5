"""Teachers: one file per algorithm, all behind the :class:`Teacher` protocol."""

from __future__ import annotations

from typing import Any, Callable

from utsd.domains.base import EnvFamily
from utsd.errors import UTSDError, unknown_name
from utsd.teachers.accel import ACCELTeacher
from utsd.teachers.base import Teacher, TeachingContext, Transition
from utsd.teachers.dr import DRTeacher
from utsd.teachers.fixed import FixedTeacher
from utsd.teachers.minimax import MinimaxTeacher
from utsd.teachers.paired import PAIREDTeacher
from utsd.teachers.pearl import PEARLTeacher
from utsd.teachers.plr import PLRTeacher
from utsd.teachers.single_task import SingleTaskTeacher

#: Teacher factories by name: ``factory(family, **options) -> Teacher``.
TEACHERS: dict[str, Callable[..., Teacher]] = {
    "human": FixedTeacher,
    "fixed": FixedTeacher,
    "dr": DRTeacher,
    "minimax": MinimaxTeacher,
    "paired": PAIREDTeacher,
    "plr": PLRTeacher,
    "accel": ACCELTeacher,
    "meta": PEARLTeacher,
    "single-task": SingleTaskTeacher,
}


def make_teacher(name: str, family: EnvFamily, **options: Any) -> Teacher:
    """Build a teacher by name; unknown names and options raise :class:`UTSDError`."""
    if name not in TEACHERS:
        raise unknown_name("teacher", name, list(TEACHERS))
    try:
        teacher = TEACHERS[name](family, **options)
    except TypeError as exc:
        raise UTSDError(f"teacher {name!r}: bad option ({exc})") from None
    teacher.name = name
    return teacher


__all__ = ["Teacher", "TeachingContext", "Transition", "FixedTeacher", "DRTeacher", "TEACHERS",
           "make_teacher"]
