"""Students: the Student protocol, specs, and the stable-baselines3 backend."""

from utsd.students.base import Student
from utsd.students.sb3 import SB3Student, make_student
from utsd.students.spec import ALGORITHMS, StudentSpec, parse_spec, resolve_algorithm

__all__ = ["Student", "SB3Student", "make_student", "ALGORITHMS", "StudentSpec", "parse_spec",
           "resolve_algorithm"]
