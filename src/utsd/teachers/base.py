"""The Teacher protocol and the context a teacher gets for each training sequence.

A teacher is ``begin`` (a new student), ``act`` (the next environment), ``observe`` (the
resulting teacher-MDP transition) and ``end`` (the sequence is over: learn from it). Teachers that
learn across students (meta, PAIRED, Minimax) also ``save``/``load``.
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Any, Callable

import numpy as np

from utsd.domains.base import EnvFamily, Theta
from utsd.students.base import Student
from utsd.teacher_mdp import TeacherMDPConfig


@dataclasses.dataclass
class TeachingContext:
    """What a teacher may use while it designs one student's sequence.

    ``make_student(seed)`` builds another student of the same spec (PAIRED's antagonist);
    ``validation_set`` and ``config`` are the teacher MDP's.
    """

    family: EnvFamily
    student: Student
    config: TeacherMDPConfig
    validation_set: list[Theta]
    rng: np.random.Generator
    make_student: Callable[[int], Student] | None = None


@dataclasses.dataclass
class Transition:
    """One teacher-MDP step (s, a, r, s′) plus its flags and info."""

    obs: np.ndarray
    action: Any
    reward: float
    next_obs: np.ndarray
    terminated: bool
    truncated: bool
    info: dict[str, Any]


class Teacher(abc.ABC):
    """Designs a training sequence, one environment at a time."""

    #: Registry name.
    name: str = "teacher"
    #: True for teachers that learn across students and so are trained by ``utsd train-teacher``
    #: and saved as checkpoints (safetensors weights + JSON state, never pickle).
    trainable: bool = False
    #: ``save(directory, policy_only=True)`` writes a checkpoint with just what acting needs
    #: (``utsd compact``), which ``load`` accepts.
    policy_checkpoints: bool = False

    def begin(self, ctx: TeachingContext) -> None:
        """Start a new sequence for ``ctx.student``."""
        self.ctx = ctx

    @abc.abstractmethod
    def act(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        """The teacher action (decoded by the family into the next θ)."""

    def observe(self, transition: Transition) -> None:
        """See the outcome of the last action."""

    def companion_training(self, theta: Theta) -> list[tuple[Student, int]]:
        """Students other than ``ctx.student`` that observing a step on θ will train, each with
        its step budget (PAIRED's antagonist); none for most teachers.

        A runner that steps many sequences in lockstep may train these together beforehand
        (one batched ``learn``); the teacher's own ``learn`` call then finds the work done.
        """
        return []

    def end(self) -> dict[str, float]:
        """The sequence is over; update and return metrics (empty for non-learning teachers)."""
        return {}

    def save(self, directory: str) -> None:
        """Write the teacher's learned state into ``directory`` (trainable teachers)."""
        raise TypeError(f"teacher {self.name!r} has no learned state to save")

    def load(self, directory: str) -> None:
        """Restore the state written by :meth:`save`; a corrupt checkpoint raises UTSDError."""
        raise TypeError(f"teacher {self.name!r} has no learned state to load")

    def extra_summary(self) -> dict[str, Any]:
        """Teacher-specific numbers for ``summary.json`` (e.g. evaluation-only rollouts)."""
        return {}
