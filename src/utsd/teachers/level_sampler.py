"""The level buffer of Prioritized Level Replay (Jiang, Grefenstette & Rocktäschel 2021).

Each level i in the buffer has a score S_i (a regret estimate) and the episode count C_i at
which it was last sampled; c is the number of episodes (samples and insertion attempts) so far.
Replay draws level i with probability

    P(i) = (1 − ρ) P_S(i) + ρ P_C(i),
    P_S(i) ∝ h(S_i)^{1/β},  h(S_i) = 1 / rank(S_i)       (rank prioritization, temperature β)
    P_C(i) ∝ c − C_i                                      (staleness, coefficient ρ)

A step replays with probability p once the buffer is at least ``min_fill_ratio`` full. A new
level enters a free slot, or replaces the level with the lowest replay weight P only when its
score is higher than that level's score. The formulas are pure functions; :class:`LevelBuffer`
holds the state.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from utsd.domains.base import Theta
from utsd.errors import UTSDError


def rank_weights(scores: np.ndarray, temperature: float) -> np.ndarray:
    """P_S(i) = h(S_i)^{1/β} / Σ_j h(S_j)^{1/β} with h(S_i) = 1/rank(S_i) (rank 1 = highest).

    Ties are ranked in buffer order, as a stable sort gives them.
    """
    scores = np.asarray(scores, dtype=float)
    if scores.size == 0:
        return scores
    order = np.argsort(-scores, kind="stable")
    ranks = np.empty(scores.size)
    ranks[order] = np.arange(1, scores.size + 1)
    h = (1.0 / ranks) ** (1.0 / temperature)
    return h / h.sum()


def staleness_weights(last_sampled: np.ndarray, episode_count: int) -> np.ndarray:
    """P_C(i) = (c − C_i) / Σ_j (c − C_j); uniform when no level is stale yet."""
    stale = episode_count - np.asarray(last_sampled, dtype=float)
    if stale.size == 0:
        return stale
    total = stale.sum()
    return stale / total if total > 0 else np.full(stale.size, 1.0 / stale.size)


def replay_weights(score_w: np.ndarray, stale_w: np.ndarray, staleness_coef: float) -> np.ndarray:
    """P = (1 − ρ) P_S + ρ P_C."""
    return (1.0 - staleness_coef) * np.asarray(score_w) + staleness_coef * np.asarray(stale_w)


@dataclasses.dataclass
class LevelBufferConfig:
    """Settings of the level buffer (defaults: docs/architecture.md, "UED baselines")."""

    capacity: int = 4
    temperature: float = 0.3
    staleness_coef: float = 0.3
    replay_prob: float = 0.5
    min_fill_ratio: float = 0.5

    def __post_init__(self) -> None:
        if not isinstance(self.capacity, int) or self.capacity < 1:
            raise UTSDError(f"level buffer capacity={self.capacity!r} must be an integer ≥ 1")
        if not self.temperature > 0:
            raise UTSDError(f"temperature={self.temperature!r} must be > 0")
        for key in ("staleness_coef", "replay_prob", "min_fill_ratio"):
            val = getattr(self, key)
            if not 0.0 <= float(val) <= 1.0:
                raise UTSDError(f"{key}={val!r} must lie in [0, 1]")


class LevelBuffer:
    """A fixed-capacity buffer of levels θ with scores, staleness and per-level extras."""

    def __init__(self, config: LevelBufferConfig | None = None):
        self.config = config or LevelBufferConfig()
        self.thetas: list[Theta] = []
        self.scores = np.zeros(0)
        self.last_sampled = np.zeros(0, dtype=np.int64)
        self.extras: list[dict[str, Any]] = []
        self.episode_count = 0

    def __len__(self) -> int:
        return len(self.thetas)

    @property
    def proportion_filled(self) -> float:
        return len(self) / self.config.capacity

    def weights(self) -> np.ndarray:
        """The replay distribution P over the levels in the buffer."""
        c = self.config
        return replay_weights(
            rank_weights(self.scores, c.temperature),
            staleness_weights(self.last_sampled, self.episode_count),
            c.staleness_coef,
        )

    def should_replay(self, rng: np.random.Generator) -> bool:
        """Replay with probability p once the buffer is at least ``min_fill_ratio`` full."""
        if len(self) == 0 or self.proportion_filled < self.config.min_fill_ratio:
            return False
        return bool(rng.random() < self.config.replay_prob)

    def sample_replay(self, rng: np.random.Generator) -> int:
        """Draw a level index from P and mark it as sampled now."""
        if len(self) == 0:
            raise UTSDError("cannot replay from an empty level buffer")
        idx = int(rng.choice(len(self), p=self.weights()))
        self.episode_count += 1
        self.last_sampled[idx] = self.episode_count
        return idx

    def find(self, theta: Theta) -> int:
        """Index of θ in the buffer, −1 if absent."""
        for i, t in enumerate(self.thetas):
            if np.array_equal(t, theta):
                return i
        return -1

    def update(self, idx: int, score: float, **extras: Any) -> None:
        """Set a level's score (and extras such as ``max_return``) after re-scoring it."""
        self.scores[idx] = float(score)
        self.extras[idx].update(extras)

    def insert(self, theta: Theta, score: float, **extras: Any) -> int:
        """Offer a newly scored level; return its index, or −1 if it was not admitted.

        A level already in the buffer is updated in place (no duplicates). Otherwise it fills a
        free slot, or replaces the lowest-weight level when its score is strictly higher than
        that level's score.
        """
        theta = np.asarray(theta, dtype=float).copy()
        self.episode_count += 1
        idx = self.find(theta)
        if idx >= 0:
            self.update(idx, score, **extras)
            self.last_sampled[idx] = self.episode_count
            return idx
        if len(self) < self.config.capacity:
            self.thetas.append(theta)
            self.scores = np.append(self.scores, float(score))
            self.last_sampled = np.append(self.last_sampled, self.episode_count)
            self.extras.append(dict(extras))
            return len(self) - 1
        idx = int(np.argmin(self.weights()))
        if not float(score) > self.scores[idx]:
            return -1
        self.thetas[idx] = theta
        self.scores[idx] = float(score)
        self.last_sampled[idx] = self.episode_count
        self.extras[idx] = dict(extras)
        return idx

    def to_json(self, theta_to_json) -> list[dict[str, Any]]:
        """The buffer as JSON rows: θ, score, replay weight."""
        w = self.weights()
        return [
            {"theta": theta_to_json(t), "score": float(s), "weight": float(p)}
            for t, s, p in zip(self.thetas, self.scores, w)
        ]
