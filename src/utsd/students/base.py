"""The Student protocol: anything a teacher can train on θ and measure.

Teachers touch students only through this protocol. ``learn`` continues training the same model
(no re-creation per task); ``evaluate`` runs every requested θ in one batched rollout.
"""

from __future__ import annotations

import abc
from typing import Sequence

import numpy as np

from utsd.domains.base import EnvFamily, PolicyFn, RolloutResult, Theta
from utsd.students.spec import StudentSpec


class Student(abc.ABC):
    """A learner trained by a teacher, one environment θ at a time."""

    family: EnvFamily
    spec: StudentSpec

    @abc.abstractmethod
    def learn(self, theta: Theta, steps: int) -> int:
        """Train on θ for ``steps`` environment steps; return the steps actually taken."""

    @abc.abstractmethod
    def policy(self) -> PolicyFn:
        """The current greedy policy as a batched function obs -> actions."""

    @property
    @abc.abstractmethod
    def steps_trained(self) -> int:
        """Environment steps trained so far, pre-training included."""

    def rollout(self, thetas: Sequence[Theta], episodes: int, seed: int) -> RolloutResult:
        """Greedy episodes on every θ, all in one batched rollout."""
        return self.family.rollout(self.policy(), thetas, episodes, seed)

    def evaluate(self, thetas: Sequence[Theta], episodes: int, seed: int) -> np.ndarray:
        """Normalized score in [0, 1] per θ (Enc_i(π) of eq. 4 on a validation set)."""
        return self.family.score(self.rollout(thetas, episodes, seed))

    @abc.abstractmethod
    def save(self, path: str) -> None:
        """Save the student's weights and state."""
