"""Students: the Student protocol, specs, populations and the student backends.

The backends' registry lines are here: ``sb3`` (stable-baselines3, any algorithm) and
``batched`` (utsd's population-batched PPO and DQN) and ``simulator:SIM`` (students simulated
by a fitted student simulator).
"""

from utsd.students.backends import (
    STUDENT_BACKENDS,
    StudentBackend,
    check_student,
    get_backend,
    make_student,
    register_backend,
)
from utsd.students.base import Student
from utsd.students.batched import BATCHED_BACKEND
from utsd.students.sb3 import ALGORITHMS, SB3_BACKEND, SB3Student, resolve_algorithm
from utsd.students.simulated import SIMULATOR_BACKEND
from utsd.students.spec import StudentSpec, parse_spec

register_backend(SB3_BACKEND)
register_backend(BATCHED_BACKEND)
register_backend(SIMULATOR_BACKEND)

__all__ = [
    "Student",
    "StudentBackend",
    "STUDENT_BACKENDS",
    "SB3Student",
    "check_student",
    "get_backend",
    "make_student",
    "register_backend",
    "ALGORITHMS",
    "StudentSpec",
    "parse_spec",
    "resolve_algorithm",
]
