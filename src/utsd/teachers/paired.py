"""PAIRED (Dennis et al. 2020, "Emergent Complexity and Zero-shot Transfer via Unsupervised
Environment Design").

The adversary (:mod:`utsd.teachers.adversary`) proposes θ; the protagonist (the student being
taught) and an antagonist — a second student of the same spec, built by
``ctx.make_student`` — both train on θ with the same per-step budget B; the adversary is
rewarded with the regret

    regret(θ) = max_τ V^θ(τ_antagonist) − E_τ V^θ(τ_protagonist),

estimated from greedy evaluation episodes of both students on θ after training (the same
episodes for both). In lockstep training (``utsd train-teacher`` with the batched backend) the
antagonists of a whole batch are one batched population, trained together
(:meth:`companion_training`). The antagonist's training steps are the price of the method and are
reported in ``summary.json``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from utsd.domains.base import Theta
from utsd.errors import UTSDError
from utsd.students.base import Student
from utsd.teachers.adversary import AdversaryTeacher
from utsd.teachers.base import TeachingContext


def paired_regret(antagonist_returns: np.ndarray, protagonist_returns: np.ndarray) -> float:
    """PAIRED's regret: the antagonist's best return minus the protagonist's mean return."""
    return float(np.max(antagonist_returns) - np.mean(protagonist_returns))


class PAIREDTeacher(AdversaryTeacher):
    """An adversary rewarded with the antagonist–protagonist regret."""

    name = "paired"
    #: Ask/tell: the protagonist's (the student's) and the antagonist's evaluation returns on θ
    #: after each trained there; the user trains the antagonist, a second student of the spec.
    told_returns = ("student", "antagonist")

    def begin(self, ctx: TeachingContext) -> None:
        if ctx.make_student is None:
            raise UTSDError(
                "paired needs a way to build the antagonist (a second student of the "
                "same spec); the run loop did not provide one"
            )
        super().begin(ctx)
        self.antagonist = ctx.make_student(int(ctx.rng.integers(2**31 - 1)))
        self._antagonist_sequence_steps = 0
        self.regrets: list[float] = []

    def companion_training(self, theta: Theta) -> list[tuple[Student, int]]:
        """The antagonist trains on θ with the protagonist's budget."""
        return [(self.antagonist, self.ctx.config.budget)]

    def adversary_reward(self, theta: Theta) -> float:
        self._antagonist_sequence_steps += int(self.antagonist.learn(theta, self.ctx.config.budget))
        seed = int(self.ctx.rng.integers(2**31 - 1))
        regret = paired_regret(
            self.evaluate_returns(self.antagonist, theta, seed),
            self.evaluate_returns(self.ctx.student, theta, seed),
        )
        self.regrets.append(regret)
        return regret

    def reward_from_returns(self, returns: dict[str, np.ndarray]) -> float:
        regret = paired_regret(returns["antagonist"], returns["student"])
        self.regrets.append(regret)
        return regret

    def extra_summary(self) -> dict[str, Any]:
        return {
            **super().extra_summary(),
            "antagonist_steps": self.antagonist.steps_trained,
            "antagonist_sequence_steps": self._antagonist_sequence_steps,
            "regrets": list(self.regrets),
        }
