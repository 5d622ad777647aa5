"""The environment-generating adversary shared by PAIRED and Minimax.

The adversary is a stochastic policy π_A(θ | Enc(π_t), t/H) over the family's teacher action
space — the same observation every teacher in utsd gets, plus the step — that learns across
students to maximize a per-environment reward: the regret for PAIRED, the negative protagonist
return for Minimax.

Learning algorithm: REINFORCE with a learned baseline (Williams 1992) and an entropy bonus. In
PAIRED (Dennis et al. 2020) each adversary episode builds one environment and is rewarded once,
with that environment's regret, so every decision here is a one-step episode: there is no
credit to assign over time, and the policy-gradient estimate needs no critic bootstrapping.
A student contributes at most H decisions, too few for PPO's several clipped epochs over a
batch to pay off, so the adversary takes one on-policy gradient step per decision as soon as
its reward is known (and so keeps adapting within a transferred sequence). Rewards are
divided by a running standard deviation (saved with the weights) so one learning rate works
for families whose returns differ in scale.

Discrete action spaces get a categorical head; Box spaces a diagonal Gaussian whose sample is
squashed by tanh into the space's bounds. Actions are drawn with the sequence's numpy generator,
so a run is reproducible from its seed. Checkpoints use :mod:`utsd.runtime.checkpoint`:
safetensors for the weights and Adam moments, JSON for the architecture, settings and reward
statistics; never pickle.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from utsd.domains.base import EnvFamily, Theta
from utsd.errors import UTSDError
from utsd.runtime.checkpoint import load_checkpoint, save_checkpoint
from utsd.teachers.base import LearningTeacher, TeachingContext, Transition

ADVERSARY_FORMAT = 1


def adversary_features(obs: np.ndarray, t: int, horizon: int) -> np.ndarray:
    """The adversary's input: Enc(π_t) followed by the step t/H."""
    return np.append(np.asarray(obs, dtype=np.float32).reshape(-1), np.float32(t / horizon))


def reinforce_loss(
    log_prob: torch.Tensor,
    entropy: torch.Tensor,
    baseline: torch.Tensor,
    reward: torch.Tensor,
    entropy_coef: float,
) -> torch.Tensor:
    """REINFORCE with a baseline: −(R − b) log π(a|s) − c_H H[π(·|s)] + ½ (b − R)², averaged."""
    advantage = (reward - baseline).detach()
    return (
        -(advantage * log_prob) - entropy_coef * entropy + 0.5 * (baseline - reward) ** 2
    ).mean()


def _mlp(sizes: Sequence[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.Tanh())
    return nn.Sequential(*layers)


def action_spec(space: gym.Space) -> dict[str, Any]:
    """A JSON description of the teacher action space the adversary outputs."""
    if isinstance(space, gym.spaces.Discrete):
        return {"kind": "discrete", "n": int(space.n), "start": int(space.start)}
    if (
        isinstance(space, gym.spaces.Box)
        and np.all(np.isfinite(space.low))
        and np.all(np.isfinite(space.high))
    ):
        return {
            "kind": "box",
            "low": space.low.astype(float).reshape(-1).tolist(),
            "high": space.high.astype(float).reshape(-1).tolist(),
            "shape": list(space.shape),
        }
    raise UTSDError(
        f"the adversary supports Discrete and bounded Box teacher action spaces, not {space}"
    )


class AdversaryPolicy(nn.Module):
    """Actor (categorical or squashed Gaussian) and baseline networks of the adversary."""

    def __init__(self, obs_dim: int, action: dict[str, Any], hidden: Sequence[int] = (32, 32)):
        super().__init__()
        self.obs_dim = int(obs_dim)
        self.action = action
        self.hidden = [int(h) for h in hidden]
        out = action["n"] if action["kind"] == "discrete" else len(action["low"])
        self.actor = _mlp([self.obs_dim, *self.hidden, out])
        self.baseline = _mlp([self.obs_dim, *self.hidden, 1])
        if action["kind"] == "box":
            self.log_std = nn.Parameter(torch.zeros(out))

    def distribution(self, x: torch.Tensor) -> torch.distributions.Distribution:
        out = self.actor(x)
        if self.action["kind"] == "discrete":
            return torch.distributions.Categorical(logits=out)
        return torch.distributions.Independent(
            torch.distributions.Normal(out, self.log_std.exp().expand_as(out)), 1
        )

    def sample(self, x: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, Any]:
        """(raw sample u used for learning, the teacher action it maps to)."""
        with torch.no_grad():
            dist = self.distribution(torch.as_tensor(x[None], dtype=torch.float32))
            if self.action["kind"] == "discrete":
                probs = dist.probs[0].double().numpy()
                u = int(rng.choice(len(probs), p=probs / probs.sum()))
                return np.array([u], dtype=np.float32), u + self.action["start"]
            mean = dist.base_dist.loc[0].numpy()
            std = dist.base_dist.scale[0].numpy()
        u = (mean + std * rng.standard_normal(mean.shape)).astype(np.float32)
        low, high = np.asarray(self.action["low"]), np.asarray(self.action["high"])
        action = low + (np.tanh(u) + 1.0) / 2.0 * (high - low)
        return u, action.reshape(self.action["shape"])

    def greedy(self, x: np.ndarray) -> Any:
        """The most likely action (for inspection; acting samples)."""
        with torch.no_grad():
            out = self.actor(torch.as_tensor(x[None], dtype=torch.float32))[0].numpy()
        if self.action["kind"] == "discrete":
            return int(np.argmax(out)) + self.action["start"]
        low, high = np.asarray(self.action["low"]), np.asarray(self.action["high"])
        return (low + (np.tanh(out) + 1.0) / 2.0 * (high - low)).reshape(self.action["shape"])

    def log_prob_entropy(
        self, x: torch.Tensor, u: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        dist = self.distribution(x)
        if self.action["kind"] == "discrete":
            return dist.log_prob(u[:, 0].long()), dist.entropy()
        return dist.log_prob(u), dist.entropy()


def _mean_metrics(rows: list[dict[str, float]]) -> dict[str, float]:
    """Average per-update metrics; the update counter is the latest one."""
    if not rows:
        return {}
    out = {k: float(np.mean([r[k] for r in rows])) for k in rows[0] if k != "adversary_updates"}
    out["adversary_updates"] = rows[-1]["adversary_updates"]
    return out


class RunningStd:
    """Running mean and variance (Welford) of the rewards, for reward scaling."""

    def __init__(self, count: int = 0, mean: float = 0.0, m2: float = 0.0):
        self.count, self.mean, self.m2 = int(count), float(mean), float(m2)

    def update(self, values: np.ndarray) -> None:
        for v in np.asarray(values, dtype=float).reshape(-1):
            self.count += 1
            delta = v - self.mean
            self.mean += delta / self.count
            self.m2 += delta * (v - self.mean)

    @property
    def std(self) -> float:
        var = self.m2 / (self.count - 1) if self.count > 1 else 0.0
        return float(np.sqrt(var)) if var > 1e-8 else 1.0

    def to_dict(self) -> dict[str, float]:
        return {"count": self.count, "mean": self.mean, "m2": self.m2}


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
        self.hidden = hidden
        self.lr = float(lr)
        self.entropy_coef = float(entropy_coef)
        self.eval_episodes = eval_episodes
        self.seed = int(seed)
        self.policy: AdversaryPolicy | None = None
        self.optimizer: torch.optim.Optimizer | None = None
        self.reward_stats = RunningStd()
        self.updates = 0
        self._actor_only = False

    # ----------------------------------------------------------------- the reward
    @abc.abstractmethod
    def adversary_reward(self, theta: Theta) -> float:
        """The adversary's reward for θ, after the protagonist trained on it."""

    # ----------------------------------------------------------------- protocol
    def _build(self, obs_dim: int) -> None:
        with torch.random.fork_rng():
            torch.manual_seed(self.seed)
            self.policy = AdversaryPolicy(obs_dim, self.action, self.hidden)
        self.optimizer = torch.optim.Adam(self.policy.parameters(), lr=self.lr)

    def build(self, validation_size: int) -> None:
        """Create the networks for a validation set of ``validation_size`` envs (once)."""
        obs_dim = int(validation_size) + 1
        if self.policy is None:
            self._build(obs_dim)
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
        x, u = self._pending
        self._pending = None
        reward = float(self.adversary_reward(self.family.decode(transition.action)))
        self.rewards.append(reward)
        self.batch.append((x, u, reward))
        if not self._actor_only:
            self._step_metrics.append(self._update([(x, u, reward)]))

    def end(self) -> dict[str, float]:
        """This sequence's learning metrics.

        The adversary learns online, one REINFORCE step per decision as soon as its reward is
        known, so it also adapts within a single sequence — a transferred teacher keeps
        learning, as in the paper. A pure actor (a collection worker of ``utsd train-teacher``)
        only records its decisions for :meth:`episode_record`; the main process learns from them.
        """
        return _mean_metrics(self._step_metrics)

    def _update(self, batch: list[tuple[np.ndarray, np.ndarray, float]]) -> dict[str, float]:
        if not batch:
            return {}
        x = torch.as_tensor(np.stack([np.asarray(b[0], np.float32) for b in batch]))
        u = torch.as_tensor(np.stack([np.asarray(b[1], np.float32) for b in batch]))
        raw = np.array([b[2] for b in batch], dtype=float)
        self.reward_stats.update(raw)
        reward = torch.as_tensor(raw / self.reward_stats.std, dtype=torch.float32)
        log_prob, entropy = self.policy.log_prob_entropy(x, u)
        baseline = self.policy.baseline(x)[:, 0]
        loss = reinforce_loss(log_prob, entropy, baseline, reward, self.entropy_coef)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        self.updates += 1
        return {
            "adversary_loss": float(loss.item()),
            "adversary_entropy": float(entropy.mean().item()),
            "adversary_reward_mean": float(raw.mean()),
            "adversary_updates": self.updates,
        }

    def extra_summary(self) -> dict[str, Any]:
        return {**self.counts, "adversary_rewards": list(self.rewards)}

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
        self._build(int(state["state"]["obs_dim"]))
        self.policy.load_state_dict({k: torch.as_tensor(v) for k, v in state["weights"].items()})
        self._actor_only = True

    def episode_record(self) -> list[tuple[list[float], list[float], float]]:
        """This actor's decisions of the last sequence as plain data."""
        return [(x.tolist(), u.tolist(), float(r)) for x, u, r in self.batch]

    def learn_from(
        self, records: list[list[tuple[list[float], list[float], float]]]
    ) -> dict[str, float]:
        """One REINFORCE step per decision of several workers' sequences, in order."""
        return _mean_metrics([self._update([step]) for record in records for step in record])

    def evaluate_returns(self, student, theta: Theta, seed: int) -> np.ndarray:
        """Greedy evaluation returns of ``student`` on θ (no training), counted."""
        result = student.rollout([theta], self.eval_episodes, seed)
        self.counts["evaluation_only_rollouts"] += 1
        self.counts["evaluation_only_env_steps"] += int(result.lengths.sum())
        return result.returns[0]

    # ----------------------------------------------------------------- persistence
    def _state(self) -> dict[str, Any]:
        return {
            "adversary_format": ADVERSARY_FORMAT,
            "obs_dim": self.policy.obs_dim,
            "action": self.action,
            "hidden": self.hidden,
            "lr": self.lr,
            "entropy_coef": self.entropy_coef,
            "eval_episodes": self.eval_episodes,
            "seed": self.seed,
            "updates": self.updates,
            "reward_stats": self.reward_stats.to_dict(),
            "optimizer_steps": {
                str(k): float(v["step"]) for k, v in self.optimizer.state_dict()["state"].items()
            },
        }

    def save(self, directory: str, policy_only: bool = False) -> None:
        """A checkpoint of the policy, its optimizer and the reward statistics; it is small, so
        there is no separate policy-only form (``policy_only`` is ignored)."""
        if self.policy is None:
            raise UTSDError(f"{self.name}: nothing to save before the first sequence")
        tensors = {f"policy.{k}": v.detach().numpy() for k, v in self.policy.state_dict().items()}
        for idx, st in self.optimizer.state_dict()["state"].items():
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
        self.hidden = [int(h) for h in state["hidden"]]
        self.lr, self.entropy_coef = float(state["lr"]), float(state["entropy_coef"])
        self.eval_episodes, self.seed = int(state["eval_episodes"]), int(state["seed"])
        self._build(int(state["obs_dim"]))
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
        optim = self.optimizer.state_dict()
        for idx_s, step in state.get("optimizer_steps", {}).items():
            idx = int(idx_s)
            optim["state"][idx] = {
                "step": torch.tensor(step),
                "exp_avg": torch.as_tensor(tensors[f"optim.{idx}.exp_avg"]),
                "exp_avg_sq": torch.as_tensor(tensors[f"optim.{idx}.exp_avg_sq"]),
            }
        self.optimizer.load_state_dict(optim)
        self.updates = int(state["updates"])
        self.reward_stats = RunningStd(**state["reward_stats"])
