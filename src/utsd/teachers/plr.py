"""PLR⊥, robust Prioritized Level Replay (Jiang et al. 2021, "Replay-Guided Adversarial
Environment Design").

Two branches, as in the reference implementations:

- **new**: draw a level from the generator (Domain Randomization), score it by evaluation
  rollouts only — the student does *not* train on it (the ⊥: no gradient from unprioritized
  levels) — and offer it to the level buffer;
- **replay**: draw a level from the buffer by P = (1 − ρ) P_S + ρ P_C, train the student on it,
  then re-score it.

The teacher MDP needs exactly one training environment per teacher step, so one ``act`` runs
new branches (evaluation only) until the replay decision fires (probability p once the buffer is
filled enough) and returns the replayed level; after ``max_new_per_step`` new levels it replays
anyway. Every evaluation-only rollout is counted and reported in ``summary.json``. The buffer
starts empty for every student: a student's levels and scores say nothing about the next one.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from utsd.domains.base import EnvFamily, Theta
from utsd.errors import UTSDError
from utsd.teachers.base import Teacher, TeachingContext, Transition
from utsd.teachers.level_sampler import LevelBuffer, LevelBufferConfig
from utsd.teachers.regret import SCORE_FUNCTIONS, RegretEstimate, estimate_regret


class PLRTeacher(Teacher):
    """PLR⊥ over the family's teacher range, scoring levels by a regret estimate."""

    name = "plr"
    #: Its regret estimates need the student's value function and evaluation rollouts.
    needs_student = True

    def __init__(
        self,
        family: EnvFamily,
        capacity: int = 4,
        temperature: float = 0.3,
        staleness_coef: float = 0.3,
        replay_prob: float = 0.5,
        min_fill_ratio: float = 0.5,
        score_function: str = "positive_value_loss",
        regret_episodes: int = 16,
        max_new_per_step: int = 8,
    ):
        if score_function not in SCORE_FUNCTIONS:
            raise UTSDError(
                f"unknown score_function {score_function!r}; choose one of: "
                f"{', '.join(SCORE_FUNCTIONS)}"
            )
        for key, val in (
            ("regret_episodes", regret_episodes),
            ("max_new_per_step", max_new_per_step),
        ):
            if not isinstance(val, int) or val < 1:
                raise UTSDError(f"{key}={val!r} must be an integer ≥ 1")
        self.family = family
        self.buffer_config = LevelBufferConfig(
            capacity, temperature, staleness_coef, replay_prob, min_fill_ratio
        )
        self.score_function = score_function
        self.regret_episodes = regret_episodes
        self.max_new_per_step = max_new_per_step
        self.buffer = LevelBuffer(self.buffer_config)

    # ----------------------------------------------------------------- protocol
    def begin(self, ctx: TeachingContext) -> None:
        super().begin(ctx)
        self.buffer = LevelBuffer(self.buffer_config)
        self._replayed: int | None = None
        self.counts = {
            "new_levels": 0,
            "admitted": 0,
            "replays": 0,
            "forced_replays": 0,
            "edits": 0,
            "evaluation_only_rollouts": 0,
            "evaluation_only_env_steps": 0,
        }

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        rng = self.ctx.rng
        for _ in range(self.max_new_per_step):
            if self.buffer.should_replay(rng):
                break
            self._offer(self.family.sample(rng), "new_levels")
        else:
            self.counts["forced_replays"] += 1
        self._replayed = self.buffer.sample_replay(rng)
        self.counts["replays"] += 1
        return self.family.encode(self.buffer.thetas[self._replayed])

    def observe(self, transition: Transition) -> None:
        if self._replayed is None:
            raise UTSDError("PLR teacher observed a step it did not choose")
        idx, self._replayed = self._replayed, None
        theta = self.buffer.thetas[idx]
        est = self._score(theta, self.buffer.extras[idx].get("max_return", -np.inf))
        self.buffer.update(idx, est.score, max_return=est.max_return)
        self.after_replay(theta)

    def after_replay(self, theta: Theta) -> None:
        """Hook run after the student trained on a replayed level (ACCEL edits it here)."""

    def extra_summary(self) -> dict[str, Any]:
        return {
            "evaluation_only_rollouts": self.counts["evaluation_only_rollouts"],
            "evaluation_only_env_steps": self.counts["evaluation_only_env_steps"],
            "level_replay": {
                **{k: v for k, v in self.counts.items() if not k.startswith("evaluation")},
                "score_function": self.score_function,
                "buffer": self.buffer.to_json(self.family.theta_to_json),
            },
        }

    # ----------------------------------------------------------------- scoring
    def _score(self, theta: Theta, previous_max_return: float = -np.inf) -> RegretEstimate:
        """Regret estimate of the student on θ from evaluation rollouts (no training)."""
        est = estimate_regret(
            self.ctx.student,
            theta,
            self.regret_episodes,
            int(self.ctx.rng.integers(2**31 - 1)),
            self.score_function,
            previous_max_return,
        )
        self.counts["evaluation_only_rollouts"] += 1
        self.counts["evaluation_only_env_steps"] += est.env_steps
        return est

    def _offer(self, theta: Theta, kind: str) -> int:
        """Score an unseen-by-training level and offer it to the buffer (new or edited)."""
        idx = self.buffer.find(theta)
        prior = self.buffer.extras[idx].get("max_return", -np.inf) if idx >= 0 else -np.inf
        est = self._score(theta, prior)
        self.counts[kind] += 1
        idx = self.buffer.insert(theta, est.score, max_return=est.max_return)
        self.counts["admitted"] += int(idx >= 0)
        return idx
