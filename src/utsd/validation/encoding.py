"""The student policy encoding and the teacher reward (paper §"Student Policy Encoding").

Small pure functions with the paper's names; the teacher MDP composes them.
"""

from __future__ import annotations

import numpy as np


def encode(scores: np.ndarray) -> np.ndarray:
    """Enc(π) (eq. 4): the student's normalized score on each validation env, in a fixed order.

    ``scores[i]`` estimates E_τ∼π[V^{θ_i}(τ)] mapped to [0, 1] by the family's normalization,
    so every element of the encoding lies in [0, 1].
    """
    enc = np.asarray(scores, dtype=np.float32).reshape(-1)
    return np.clip(enc, 0.0, 1.0)


def teacher_reward(encoding: np.ndarray, step_cost: float = 0.0) -> float:
    """Per-step teacher reward r_t = (1/K) Σ_i Enc_i(π_t) − 1 − c, i.e. eq. 5 normalized.

    Eq. 5 sums the validation performance; dividing by the validation-set size K puts it in
    [0, 1] whatever K is, and subtracting 1 makes every step that ends short of competence cost
    the remaining gap. Because the episode terminates once the student is competent, the return
    −Σ_t (1 − mean score_t) is larger for sequences that reach competence in fewer environments
    and that keep the student's validation performance high along the way; a teacher that
    merely prolongs the episode is never paid for it.

    The optional step cost c ≥ 0 charges every environment the same: near competence the gap
    term alone is tiny (a student at 0.98 costs 0.02 a step), so without c a teacher gains
    almost nothing from finishing the last few tasks and ending the sequence early.
    """
    return float(np.mean(encoding) - 1.0 - step_cost)


def is_competent(encoding: np.ndarray, epsilon: float) -> bool:
    """Termination test: the student is optimal on every validation env, Enc_i ≥ 1 − ε ∀ i."""
    return bool(np.all(np.asarray(encoding) >= 1.0 - epsilon))
