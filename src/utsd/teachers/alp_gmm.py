"""ALP-GMM (Portelas et al., CoRL 2019), the most used automatic-curriculum teacher.

It samples θ where the student's *absolute learning progress* (ALP) is high: every trained θ
gets ALP = |c(θ) − c(θ′)|, the change of competence between θ and the nearest θ′ trained
before it; a Gaussian mixture is fitted to the (θ, ALP) points and the next θ is drawn from a
component chosen with probability proportional to its mean ALP; a fraction of θ is drawn
uniformly, for exploration.

Choices for the teacher-MDP setting, where a student sees at most H environments (12 on
Bit-Flipping) rather than thousands of episodes, documented in docs/architecture.md:

- competence c(θ) is the student's normalized score on θ after it trained there, measured with
  ``eval_episodes`` greedy episodes (counted as evaluation-only rollouts, like PAIRED's);
- the first ``bootstrap`` θ (at least 2) are uniform, and the mixture is refitted after every
  environment on all of this student's points (the original refits every 250 episodes on a
  window of them);
- the number of components, 1..``max_components`` (at most one per two points), is chosen by
  AIC, as in TeachMyAgent's implementation;
- θ is normalized to [0, 1] per dimension for the mixture; integer θ are rounded.

ALP-GMM learns nothing across students: it starts afresh for each one.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from utsd.domains.base import EnvFamily, Theta
from utsd.errors import UTSDError
from utsd.teachers.base import Teacher, TeachingContext, Transition


def absolute_learning_progress(
    theta: np.ndarray, competence: float, past_thetas: np.ndarray, past_competence: np.ndarray
) -> float:
    """ALP(θ) = |c(θ) − c(θ′)| with θ′ the nearest earlier θ (Portelas et al. 2019, eq. 1);
    0 for the first θ."""
    if len(past_thetas) == 0:
        return 0.0
    nearest = int(np.argmin(np.linalg.norm(past_thetas - theta, axis=1)))
    return float(abs(competence - past_competence[nearest]))


def fit_mixture(points: np.ndarray, max_components: int, seed: int):
    """The Gaussian mixture over (θ, ALP) points with the lowest AIC, 1..max_components."""
    from sklearn.mixture import GaussianMixture

    best, best_aic = None, np.inf
    for k in range(1, max(1, min(max_components, len(points) // 2)) + 1):
        gmm = GaussianMixture(k, covariance_type="full", reg_covar=1e-4, random_state=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # convergence warnings on a handful of points
            gmm.fit(points)
        aic = gmm.aic(points)
        if aic < best_aic:
            best, best_aic = gmm, aic
    return best


def sample_from_mixture(gmm, dim: int, rng: np.random.Generator) -> np.ndarray:
    """A θ (normalized) from the component chosen with probability ∝ its mean ALP."""
    alp = np.clip(gmm.means_[:, -1], 0.0, None) + 1e-6
    k = int(rng.choice(len(alp), p=alp / alp.sum()))
    theta = rng.multivariate_normal(gmm.means_[k, :dim], gmm.covariances_[k][:dim, :dim])
    return np.clip(theta, 0.0, 1.0)


class ALPGMMTeacher(Teacher):
    """ALP-GMM over the family's teacher range (see the module docstring)."""

    name = "alp-gmm"
    #: Ask/tell: the student's competence on each asked θ after training there (its normalized
    #: score, or its evaluation returns); without it the teacher samples uniformly.
    told_returns = ("student",)

    def __init__(
        self,
        family: EnvFamily,
        random_ratio: float = 0.2,
        bootstrap: int = 2,
        max_components: int = 4,
        eval_episodes: int = 16,
    ):
        if not (isinstance(random_ratio, (int, float)) and 0.0 <= random_ratio <= 1.0):
            raise UTSDError(f"alp-gmm random_ratio={random_ratio!r} must be in [0, 1]")
        for key, val, least in (
            ("bootstrap", bootstrap, 2),  # a mixture needs two points
            ("max_components", max_components, 1),
            ("eval_episodes", eval_episodes, 1),
        ):
            if isinstance(val, bool) or not isinstance(val, int) or val < least:
                raise UTSDError(f"alp-gmm {key}={val!r} must be an integer ≥ {least}")
        self.family = family
        self.random_ratio = float(random_ratio)
        self.bootstrap = bootstrap
        self.max_components = max_components
        self.eval_episodes = eval_episodes

    # ----------------------------------------------------------------- θ ↔ [0, 1]
    def _normalize(self, theta: Theta) -> np.ndarray:
        low, high = np.asarray(self.family.theta_low, float), np.asarray(self.family.theta_high)
        return (np.asarray(theta, float) - low) / np.where(high > low, high - low, 1.0)

    def _denormalize(self, x: np.ndarray) -> Theta:
        low, high = np.asarray(self.family.theta_low, float), np.asarray(self.family.theta_high)
        theta = low + x * (high - low)
        return self.family.validate(np.round(theta) if self.family.integer_theta else theta)

    # ----------------------------------------------------------------- the protocol
    def begin(self, ctx: TeachingContext) -> None:
        super().begin(ctx)
        self.thetas: list[np.ndarray] = []
        self.competence: list[float] = []
        self.alp: list[float] = []
        self.counts = {"evaluation_only_rollouts": 0, "evaluation_only_env_steps": 0}

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        rng = self.ctx.rng
        explore = rng.random() < self.random_ratio
        if len(self.thetas) < self.bootstrap or explore:
            return self.family.encode(self.family.sample(rng))
        points = np.column_stack([np.array(self.thetas), np.array(self.alp)])
        gmm = fit_mixture(points, self.max_components, int(rng.integers(2**31 - 1)))
        x = sample_from_mixture(gmm, self.family.theta_dim, rng)
        return self.family.encode(self._denormalize(x))

    def observe(self, transition: Transition) -> None:
        theta = self.family.decode(transition.action)
        seed = int(self.ctx.rng.integers(2**31 - 1))
        result = self.ctx.student.rollout([theta], self.eval_episodes, seed)
        self.counts["evaluation_only_rollouts"] += 1
        self.counts["evaluation_only_env_steps"] += int(result.lengths.sum())
        self._record(theta, float(np.asarray(self.family.score(result))[0]))

    def observe_returns(self, transition: Transition, returns: dict[str, list[float]]) -> None:
        """Ask/tell: the told values are the competence on the asked θ (their mean)."""
        self._record(self.family.decode(transition.action), float(np.mean(returns["student"])))

    def _record(self, theta: Theta, competence: float) -> None:
        x = self._normalize(theta)
        past = np.array(self.thetas).reshape(len(self.thetas), len(x))
        self.alp.append(absolute_learning_progress(x, competence, past, np.array(self.competence)))
        self.thetas.append(x)
        self.competence.append(competence)

    def extra_summary(self) -> dict[str, Any]:
        return {**self.counts, "alp": list(self.alp), "competence": list(self.competence)}
