"""The environment-generating adversary shared by PAIRED and Minimax.

The adversary is a stochastic policy π_A(θ | Enc(π_t), t/H) over the family's teacher action
space — the same observation every teacher in utsd gets, plus the step — that learns across
students to maximize a per-environment reward: the regret for PAIRED, the negative protagonist
return for Minimax.

Its learner, REINFORCE with a learned baseline and an entropy bonus over one-step episodes, is
:mod:`utsd.teachers.reinforce`. This file is the teacher around it: choosing θ, rewarding each
decision online, shipping the policy to worker processes of ``utsd train-teacher`` and
learning from their records, and checkpoints (:mod:`utsd.runtime.checkpoint`: safetensors for
the weights and Adam moments, JSON for the architecture, settings and reward statistics; never
pickle).
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from utsd.domains.base import EnvFamily, Theta
from utsd.errors import UTSDError
from utsd.runtime.checkpoint import load_checkpoint, save_checkpoint
from utsd.teachers.base import LearningTeacher, TeachingContext, Transition
from utsd.teachers.reinforce import (
    AdversaryPolicy,
    Reinforce,
    RunningStd,
    action_spec,
    mean_metrics,
    reinforce_loss,
)

__all__ = ["AdversaryPolicy", "AdversaryTeacher", "action_spec", "reinforce_loss"]

ADVERSARY_FORMAT = 1


def adversary_features(obs: np.ndarray, t: int, horizon: int) -> np.ndarray:
    """The adversary's input: Enc(π_t) followed by the step t/H."""
    return np.append(np.asarray(obs, dtype=np.float32).reshape(-1), np.float32(t / horizon))


class AdversaryTeacher(LearningTeacher):
    """A teacher whose actions come from a learning adversary; subclasses define its reward."""

    def __init__(
        self,
        family: EnvFamily,
        hidden: Sequence[int] = (32, 32),
        lr: float = 1e-3,
        entropy_coef: float = 0.01,
        eval_episodes: int = 16,
        seed: int = 0,
    ):
        if not (isinstance(lr, (int, float)) and lr > 0):
            raise UTSDError(f"adversary lr={lr!r} must be a positive number")
        if not (isinstance(entropy_coef, (int, float)) and entropy_coef >= 0):
            raise UTSDError(f"entropy_coef={entropy_coef!r} must be ≥ 0")
        if not isinstance(eval_episodes, int) or eval_episodes < 1:
            raise UTSDError(f"eval_episodes={eval_episodes!r} must be an integer ≥ 1")
        hidden = [int(h) for h in hidden]
        if not hidden or any(h < 1 for h in hidden):
            raise UTSDError(f"adversary hidden={hidden!r}: sizes must be positive integers")
        self.family = family
        self.action = action_spec(family.teacher_action_space)
        self.eval_episodes = eval_episodes
        self.learner = Reinforce(self.action, hidden, float(lr), float(entropy_coef), int(seed))
        self._actor_only = False

    @property
    def policy(self) -> AdversaryPolicy | None:
        return self.learner.policy

    @property
    def updates(self) -> int:
        return self.learner.updates

    # ----------------------------------------------------------------- the reward
    @abc.abstractmethod
    def adversary_reward(self, theta: Theta) -> float:
        """The adversary's reward for θ, after the protagonist trained on it."""

    def reward_from_returns(self, returns: dict[str, np.ndarray]) -> float:
        """The same reward from evaluation returns measured elsewhere (ask/tell), by the roles
        of :attr:`told_returns`; an adversary that declares none cannot take them."""
        raise UTSDError(f"teacher {self.name!r} takes no told returns")

    # ----------------------------------------------------------------- acting and learning
    def build(self, validation_size: int) -> None:
        """Create the networks for a validation set of ``validation_size`` envs (once)."""
        obs_dim = int(validation_size) + 1
        if self.policy is None:
            self.learner.build(obs_dim)
        elif self.policy.obs_dim != obs_dim:
            raise UTSDError(
                f"{self.name}: the adversary was built for {self.policy.obs_dim - 1} "
                f"validation envs, this run has {obs_dim - 1}"
            )

    def begin(self, ctx: TeachingContext) -> None:
        super().begin(ctx)
        self.build(len(ctx.validation_set))
        self._pending: tuple[np.ndarray, np.ndarray] | None = None
        self.batch: list[tuple[np.ndarray, np.ndarray, float]] = []
        self.rewards: list[float] = []
        self._step_metrics: list[dict[str, float]] = []
        self.counts = {"evaluation_only_rollouts": 0, "evaluation_only_env_steps": 0}

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        x = adversary_features(obs, int(info.get("t", 0)), self.ctx.config.horizon)
        u, action = self.policy.sample(x, self.ctx.rng)
        self._pending = (x, u)
        return action

    def observe(self, transition: Transition) -> None:
        if self._pending is None:
            raise UTSDError(f"{self.name} teacher observed a step it did not choose")
        self._learn(float(self.adversary_reward(self.family.decode(transition.action))))

    def observe_returns(self, transition: Transition, returns: dict[str, list[float]]) -> None:
        """Ask/tell: learn from the returns told for the last θ (one REINFORCE step), as
        :meth:`observe` does from the returns it measures itself."""
        self._learn(
            float(self.reward_from_returns({k: np.asarray(v, float) for k, v in returns.items()}))
        )

    def _learn(self, reward: float) -> None:
        if self._pending is None:
            raise UTSDError(f"{self.name} teacher observed a step it did not choose")
        x, u = self._pending
        self._pending = None
        self.rewards.append(reward)
        self.batch.append((x, u, reward))
        if not self._actor_only:
            self._step_metrics.append(self.learner.update([(x, u, reward)]))

    def end(self) -> dict[str, float]:
        """This sequence's learning metrics.

        The adversary learns online, one REINFORCE step per decision as soon as its reward is
        known, so it also adapts within a single sequence — a transferred teacher keeps
        learning, as in the paper. A pure actor (a collection worker of ``utsd train-teacher``)
        only records its decisions for :meth:`episode_record`; the main process learns from them.
        """
        return mean_metrics(self._step_metrics)

    def extra_summary(self) -> dict[str, Any]:
        return {**self.counts, "adversary_rewards": list(self.rewards)}

    def evaluate_returns(self, student, theta: Theta, seed: int) -> np.ndarray:
        """Greedy evaluation returns of ``student`` on θ (no training), counted."""
        result = student.rollout([theta], self.eval_episodes, seed)
        self.counts["evaluation_only_rollouts"] += 1
        self.counts["evaluation_only_env_steps"] += int(result.lengths.sum())
        return result.returns[0]

    # ----------------------------------------------------------------- parallel collection
    def policy_state(self) -> dict[str, Any]:
        """Picklable weights and settings for an acting copy in a worker process."""
        return {
            "state": self._state(),
            "weights": {k: v.detach().numpy().copy() for k, v in self.policy.state_dict().items()},
        }

    def load_policy_state(self, state: dict[str, Any], seed: int | None = None) -> None:
        """Become a pure actor with the shipped weights (it records, the main process learns).

        ``seed`` is accepted for the loop's interface; the adversary draws its actions from the
        sequence's own generator, which the run loop already seeds per episode.
        """
        self.learner.build(int(state["state"]["obs_dim"]))
        self.policy.load_state_dict({k: torch.as_tensor(v) for k, v in state["weights"].items()})
        self._actor_only = True

    def episode_record(self) -> list[tuple[list[float], list[float], float]]:
        """This actor's decisions of the last sequence as plain data."""
        return [(x.tolist(), u.tolist(), float(r)) for x, u, r in self.batch]

    def learn_from(
        self, records: list[list[tuple[list[float], list[float], float]]]
    ) -> dict[str, float]:
        """One REINFORCE step per decision of several workers' sequences, in order."""
        return mean_metrics([self.learner.update([step]) for record in records for step in record])

    # ----------------------------------------------------------------- persistence
    def _state(self) -> dict[str, Any]:
        learner = self.learner
        return {
            "adversary_format": ADVERSARY_FORMAT,
            "obs_dim": self.policy.obs_dim,
            "action": self.action,
            "hidden": learner.hidden,
            "lr": learner.lr,
            "entropy_coef": learner.entropy_coef,
            "eval_episodes": self.eval_episodes,
            "seed": learner.seed,
            "updates": learner.updates,
            "reward_stats": learner.reward_stats.to_dict(),
            "optimizer_steps": {
                str(k): float(v["step"]) for k, v in learner.optimizer.state_dict()["state"].items()
            },
        }

    def save(self, directory: str, policy_only: bool = False) -> None:
        """A checkpoint of the policy, its optimizer and the reward statistics; it is small, so
        there is no separate policy-only form (``policy_only`` is ignored)."""
        if self.policy is None:
            raise UTSDError(f"{self.name}: nothing to save before the first sequence")
        tensors = {f"policy.{k}": v.detach().numpy() for k, v in self.policy.state_dict().items()}
        for idx, st in self.learner.optimizer.state_dict()["state"].items():
            for key in ("exp_avg", "exp_avg_sq"):
                tensors[f"optim.{idx}.{key}"] = st[key].numpy()
        save_checkpoint(directory, tensors, {"kind": self.name, **self._state()})

    def load(self, directory: str) -> None:
        tensors, state = load_checkpoint(directory, kind=self.name)
        if state.get("adversary_format") != ADVERSARY_FORMAT:
            raise UTSDError(f"{directory} is not a utsd adversary checkpoint")
        if state["action"] != self.action:
            raise UTSDError(
                f"{directory}: the adversary was trained for teacher actions "
                f"{state['action']}, this family has {self.action}"
            )
        hidden = [int(h) for h in state["hidden"]]
        lr, entropy_coef = float(state["lr"]), float(state["entropy_coef"])
        self.eval_episodes, seed = int(state["eval_episodes"]), int(state["seed"])
        self.learner = Reinforce(self.action, hidden, lr, entropy_coef, seed)
        self.learner.build(int(state["obs_dim"]))
        weights = {
            k[len("policy.") :]: torch.as_tensor(v)
            for k, v in tensors.items()
            if k.startswith("policy.")
        }
        try:
            self.policy.load_state_dict(weights)
        except RuntimeError as exc:
            raise UTSDError(
                f"{directory}: weights do not match the adversary's settings: {exc}"
            ) from None
        optim = self.learner.optimizer.state_dict()
        for idx_s, step in state.get("optimizer_steps", {}).items():
            idx = int(idx_s)
            optim["state"][idx] = {
                "step": torch.tensor(step),
                "exp_avg": torch.as_tensor(tensors[f"optim.{idx}.exp_avg"]),
                "exp_avg_sq": torch.as_tensor(tensors[f"optim.{idx}.exp_avg_sq"]),
            }
        self.learner.optimizer.load_state_dict(optim)
        self.learner.updates = int(state["updates"])
        self.learner.reward_stats = RunningStd(**state["reward_stats"])
