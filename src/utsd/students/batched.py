"""The population-batched student backend: utsd's own PPO and DQN, many students at once.

``make_population(family, spec, seeds)`` builds the population for ``spec.algo``:
:class:`~utsd.students.batched_ppo.PPOPopulation` or
:class:`~utsd.students.batched_dqn.DQNPopulation`, both on the shared mechanics of
:mod:`utsd.students.batched_core`. Each learns like the stable-baselines3 algorithm of the same
spec (tests/students/test_students_batched.py) and trains a whole population in the torch calls
SB3 spends on one student.
"""

from __future__ import annotations

from collections.abc import Sequence

from utsd.domains.base import EnvFamily
from utsd.errors import UTSDError
from utsd.students.backends import StudentBackend
from utsd.students.batched_core import BatchedPopulation, BatchedStudent
from utsd.students.batched_dqn import DQNPopulation, check_dqn_spec
from utsd.students.batched_ops import batched_adam_step, clip_coefficients
from utsd.students.batched_ppo import PPOPopulation, check_ppo_spec
from utsd.students.ppo_ops import (
    clipped_surrogate_loss,
    gae_advantages,
    normalize_advantages,
    towers_forward,
)
from utsd.students.spec import StudentSpec

#: Algorithms the batched backend trains, with their population class and spec check.
BATCHED_ALGORITHMS = {
    "ppo": (PPOPopulation, check_ppo_spec),
    "dqn": (DQNPopulation, check_dqn_spec),
}

__all__ = [
    "BATCHED_ALGORITHMS",
    "BATCHED_BACKEND",
    "make_batched_student",
    "BatchedPopulation",
    "BatchedStudent",
    "DQNPopulation",
    "PPOPopulation",
    "batched_adam_step",
    "check_batched_spec",
    "clip_coefficients",
    "clipped_surrogate_loss",
    "gae_advantages",
    "make_population",
    "normalize_advantages",
    "towers_forward",
]


def check_batched_spec(family: EnvFamily, spec: StudentSpec) -> None:
    """Raise :class:`UTSDError` unless this backend can train ``spec`` on ``family``."""
    algo = spec.algo.lower()
    if algo not in BATCHED_ALGORITHMS:
        raise UTSDError(
            f"the batched student backend supports {' and '.join(BATCHED_ALGORITHMS)}"
            f" only, not {spec.algo!r}"
        )
    BATCHED_ALGORITHMS[algo][1](family, spec)


def make_population(
    family: EnvFamily, spec: StudentSpec, seeds: Sequence[int]
) -> BatchedPopulation:
    """A population of students of ``spec``, one per seed."""
    check_batched_spec(family, spec)
    return BATCHED_ALGORITHMS[spec.algo.lower()][0](family, spec, seeds)


def make_batched_student(family: EnvFamily, spec: StudentSpec) -> BatchedStudent:
    """One student of the batched backend: a population of one."""
    return make_population(family, spec, [spec.seed]).member(0)


BATCHED_BACKEND = StudentBackend(
    "batched",
    check=check_batched_spec,
    make_student=make_batched_student,
    make_population=make_population,
    description="utsd's population-batched PPO and DQN: learns like SB3's, many students at once",
)
