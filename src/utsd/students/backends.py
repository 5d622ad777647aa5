"""Student backends: the one place that knows which backends exist.

A backend turns a :class:`~utsd.students.spec.StudentSpec` into a
:class:`~utsd.students.base.Student` for a family. ``check`` rejects a spec the backend cannot
train (by name, before anything is trained); ``make_population``, where a backend has it,
trains many students of one spec at once (lockstep teacher training,
:class:`~utsd.vec_teacher_mdp.VecTeacherMDP`). Add a backend with one file and one
:func:`register_backend` line.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

from utsd.domains.base import EnvFamily
from utsd.runtime.registry import Registry
from utsd.students.base import Student
from utsd.students.spec import StudentSpec


@dataclasses.dataclass(frozen=True)
class StudentBackend:
    """How one backend builds students."""

    name: str
    #: ``check(family, spec)`` raises :class:`UTSDError` unless the backend can train ``spec``.
    check: Callable[[EnvFamily, StudentSpec], None]
    #: ``make_student(family, spec)`` builds one student.
    make_student: Callable[[EnvFamily, StudentSpec], Student]
    #: ``make_population(family, spec, seeds)`` builds one student per seed trained together
    #: (an object with ``learn([θ or None], steps)``, ``member(i)`` and ``evaluate``), or None.
    make_population: Callable[[EnvFamily, StudentSpec, Sequence[int]], Any] | None = None
    description: str = ""
    #: ``bind("NAME:ARG")`` gives the backend for an argument (``simulator:SIM``), where a
    #: backend takes one.
    bind: Callable[[str], StudentBackend] | None = None


STUDENT_BACKENDS: Registry[StudentBackend] = Registry("student backend")


def register_backend(backend: StudentBackend) -> StudentBackend:
    STUDENT_BACKENDS.register(backend.name, backend)  # type: ignore[arg-type]
    return backend


def get_backend(name: str) -> StudentBackend:
    """The backend ``name``, or for ``NAME:ARG`` the backend NAME bound to ARG."""
    if ":" in name:
        base: StudentBackend = STUDENT_BACKENDS.get(name.split(":", 1)[0])  # type: ignore[assignment]
        if base.bind is None:
            from utsd.errors import UTSDError

            raise UTSDError(f"student backend {base.name!r} takes no argument (got {name!r})")
        return base.bind(name)
    return STUDENT_BACKENDS.get(name)  # type: ignore[return-value]


def check_student(family: EnvFamily, spec: StudentSpec, backend: str = "sb3") -> None:
    """Raise :class:`UTSDError` unless ``backend`` can build ``spec`` for ``family``."""
    get_backend(backend).check(family, spec)


def auto_backend(family: EnvFamily, spec: StudentSpec, choice: str = "auto") -> str:
    """``choice``, with ``auto`` resolved: ``batched`` where that backend trains ``spec``, else
    ``sb3``."""
    if choice != "auto":
        return choice
    from utsd.errors import UTSDError

    try:
        check_student(family, spec, "batched")
    except UTSDError:
        return "sb3"
    return "batched"


def make_student(family: EnvFamily, spec: StudentSpec, backend: str = "sb3") -> Student:
    """Build a student for ``family`` from ``spec`` with ``backend``."""
    impl = get_backend(backend)
    impl.check(family, spec)
    return impl.make_student(family, spec)
