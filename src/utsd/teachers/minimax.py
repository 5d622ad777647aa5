"""Minimax adversarial environment design (Morimoto & Doya 2005; Pinto et al. 2017), as the
PAIRED paper's baseline: the same adversary as PAIRED, rewarded with the negative return of the
protagonist on θ (greedy evaluation episodes after it trained there), so it proposes the
environments the student does worst on — whether or not they can be solved.
"""

from __future__ import annotations

import numpy as np

from utsd.domains.base import Theta
from utsd.teachers.adversary import AdversaryTeacher


def minimax_reward(protagonist_returns: np.ndarray) -> float:
    """Minimax's adversary reward: −E_τ V^θ(τ_protagonist)."""
    return -float(np.mean(protagonist_returns))


class MinimaxTeacher(AdversaryTeacher):
    """An adversary rewarded with the protagonist's negative return."""

    name = "minimax"
    #: Ask/tell: the student's evaluation returns on θ after it trained there.
    told_returns = ("student",)

    def adversary_reward(self, theta: Theta) -> float:
        seed = int(self.ctx.rng.integers(2**31 - 1))
        return minimax_reward(self.evaluate_returns(self.ctx.student, theta, seed))

    def reward_from_returns(self, returns: dict[str, np.ndarray]) -> float:
        return minimax_reward(returns["student"])
