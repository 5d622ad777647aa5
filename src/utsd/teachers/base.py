"""The Teacher protocol and the context a teacher gets for each training sequence.

A teacher is ``begin`` (a new student), ``act`` (the next environment), ``observe`` (the
resulting teacher-MDP transition) and ``end`` (the sequence is over: learn from it). Teachers that
learn across students (meta, single-task, PAIRED, Minimax) implement :class:`LearningTeacher`:
what ``utsd train-teacher`` needs to collect episodes with copies of the acting policy in worker
processes or lockstep batches, learn from them, and checkpoint the result.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from utsd.domains.base import EnvFamily, Theta
from utsd.errors import UTSDError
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
    #: Ask/tell (:func:`utsd.load_teacher`): True for teachers that need the student itself
    #: (its value function, evaluation rollouts: PLR⊥, ACCEL), which a student trained outside
    #: utsd does not offer; ask/tell refuses them.
    needs_student: bool = False
    #: Ask/tell: the evaluation returns on each asked θ, by role, that this teacher learns from
    #: when they are told (:meth:`observe_returns`), e.g. ``("student",)`` for Minimax; without
    #: them it acts without learning. Empty for teachers that learn from scores alone.
    told_returns: tuple[str, ...] = ()

    def begin(self, ctx: TeachingContext) -> None:
        """Start a new sequence for ``ctx.student``."""
        self.ctx = ctx

    @abc.abstractmethod
    def act(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        """The teacher action (decoded by the family into the next θ)."""

    def observe(self, transition: Transition) -> None:
        """See the outcome of the last action."""

    def observe_returns(self, transition: Transition, returns: dict[str, list[float]]) -> None:
        """Ask/tell: see the outcome of the last action together with the evaluation returns
        of :attr:`told_returns` that the user measured on its θ (instead of the teacher
        evaluating students itself)."""
        self.observe(transition)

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


class LearningTeacher(Teacher):
    """A teacher that learns across students; ``utsd train-teacher`` trains it.

    The training loop builds the networks for the validation-set size (:meth:`build`), ships
    the acting policy to actors (:meth:`policy_state` → :meth:`load_policy_state` in a fresh
    copy, each with its own exploration seed), lets each actor design one sequence and return it
    as plain data (:meth:`episode_record`), and learns from the records in the main process
    (:meth:`learn_from`). ``training`` is True while it is trained (it explores); a teacher
    loaded from a policy-only checkpoint (``policy_only``) acts but cannot learn.
    """

    trainable = True
    #: True while ``utsd train-teacher`` trains it (it explores and learns in ``end``).
    training: bool = False
    #: True once loaded from a policy-only checkpoint: it acts, but learning raises.
    policy_only: bool = False

    @abc.abstractmethod
    def build(self, validation_size: int) -> None:
        """Create the networks for a validation set of ``validation_size`` environments."""

    @abc.abstractmethod
    def policy_state(self) -> Any:
        """What an actor needs to act like this teacher (picklable: weights, context)."""

    @abc.abstractmethod
    def load_policy_state(self, state: Any, seed: int) -> None:
        """Become an actor with ``state`` and exploration seed ``seed``."""

    @abc.abstractmethod
    def episode_record(self) -> Any:
        """The sequence just designed, as plain data for :meth:`learn_from`."""

    @abc.abstractmethod
    def learn_from(self, records: list[Any]) -> dict[str, float]:
        """Store the actors' records and update; return the update's metrics."""

    @abc.abstractmethod
    def save(self, directory: str, policy_only: bool = False) -> None:
        """Write a checkpoint (safetensors + JSON); ``policy_only`` only where
        ``policy_checkpoints`` is True."""

    @abc.abstractmethod
    def load(self, directory: str) -> None:
        """Restore a checkpoint written by :meth:`save`."""


#: Members of :class:`LearningTeacher` a learning teacher must implement.
LEARNING_API = tuple(sorted(LearningTeacher.__abstractmethods__))


def check_learning_teacher(name: str, factory: Any) -> None:
    """Raise :class:`UTSDError` unless a teacher that says it learns implements every member of
    :class:`LearningTeacher`."""
    if not getattr(factory, "trainable", False):
        return
    missing = sorted(getattr(factory, "__abstractmethods__", ()))
    if not isinstance(factory, type) or not issubclass(factory, LearningTeacher):
        missing = [m for m in LEARNING_API if not callable(getattr(factory, m, None))] or [
            "(it must subclass utsd.teachers.LearningTeacher)"
        ]
    if missing:
        raise UTSDError(
            f"teacher {name!r} is trainable but does not implement the "
            f"LearningTeacher protocol: missing {', '.join(missing)}"
        )
