"""The Student protocol: anything a teacher can train on θ and measure.

Teachers touch students only through this protocol, so any learner can be taught — a
stable-baselines3 agent, utsd's batched PPO/DQN, or an algorithm of your own (see
docs/architecture.md, "How to add a student backend"). A student must implement ``learn``,
``act``, ``steps_trained`` and ``save``; ``value`` (for the regret estimates of PLR⊥ and ACCEL)
and ``load`` are optional. ``learn`` continues training the same model (no re-creation per task);
``evaluate`` runs every requested θ in one batched rollout.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence

import numpy as np

from utsd.domains.base import EnvFamily, PolicyFn, RolloutResult, Theta
from utsd.errors import UTSDError
from utsd.students.spec import StudentSpec


class Student(abc.ABC):
    """A learner trained by a teacher, one environment θ at a time."""

    family: EnvFamily
    spec: StudentSpec

    @abc.abstractmethod
    def learn(self, theta: Theta, steps: int) -> int:
        """Train on θ for ``steps`` environment steps; return the steps actually taken."""

    @abc.abstractmethod
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Greedy actions for a batch of observations ``(N, *obs_shape)``."""

    @property
    @abc.abstractmethod
    def steps_trained(self) -> int:
        """Environment steps trained so far, pre-training included."""

    @abc.abstractmethod
    def save(self, path: str) -> None:
        """Save the student's weights and state."""

    def load(self, path: str) -> None:
        """Restore the weights written by :meth:`save` (optional)."""
        raise UTSDError(f"student {self.spec.algo} cannot load saved weights")

    #: True where :meth:`value` is implemented.
    has_value: bool = False
    #: True for a simulated student (``simulator:SIM``): its transitions are never data.
    simulated: bool = False

    def value(self, obs: np.ndarray) -> np.ndarray:
        """V(s) (actor-critic) or max_a Q(s, a) (value-based) per observation, shape (N,); the
        regret estimates of PLR⊥ and ACCEL need it."""
        raise UTSDError(
            f"student {self.spec.to_string()} has no value function; regret "
            "estimates need V(s) or Q(s, a)"
        )

    def policy(self) -> PolicyFn:
        """The current greedy policy as a batched function obs -> actions."""
        return self.act

    def rollout(self, thetas: Sequence[Theta], episodes: int, seed: int) -> RolloutResult:
        """Greedy episodes on every θ, all in one batched rollout."""
        return self.family.rollout(self.policy(), thetas, episodes, seed)

    def evaluate(self, thetas: Sequence[Theta], episodes: int, seed: int) -> np.ndarray:
        """Normalized score in [0, 1] per θ (Enc_i(π) of eq. 4 on a validation set)."""
        return self.family.score(self.rollout(thetas, episodes, seed))
