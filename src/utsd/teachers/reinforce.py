"""The adversary's learner: REINFORCE with a learned baseline (Williams 1992) and an entropy
bonus, over one-step episodes.

In PAIRED (Dennis et al. 2020) each adversary episode builds one environment and is rewarded
once, with that environment's regret, so every decision here is a one-step episode: there is no
credit to assign over time, and the policy-gradient estimate needs no critic bootstrapping.
A student contributes at most H decisions, too few for PPO's several clipped epochs over a
batch to pay off, so the adversary takes one on-policy gradient step per decision as soon as
its reward is known (:meth:`Reinforce.update`). Rewards are divided by a running standard
deviation (:class:`RunningStd`, saved with the weights) so one learning rate works for families
whose returns differ in scale.

Discrete action spaces get a categorical head; Box spaces a diagonal Gaussian whose sample is
squashed by tanh into the space's bounds (:class:`AdversaryPolicy`). Actions are drawn with the
sequence's numpy generator, so a run is reproducible from its seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from utsd.errors import UTSDError

#: One decision: (the adversary's input x, the raw sample u, the reward).
Step = tuple[np.ndarray, np.ndarray, float]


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


def mean_metrics(rows: list[dict[str, float]]) -> dict[str, float]:
    """Average per-update metrics; the update counter is the latest one."""
    if not rows:
        return {}
    out = {k: float(np.mean([r[k] for r in rows])) for k in rows[0] if k != "adversary_updates"}
    out["adversary_updates"] = rows[-1]["adversary_updates"]
    return out


class Reinforce:
    """The policy and baseline, their Adam optimizer, the reward statistics and the update
    count; :meth:`build` (re)creates the networks, keeping the statistics and the count."""

    def __init__(
        self, action: dict[str, Any], hidden: list[int], lr: float, entropy_coef: float, seed: int
    ):
        self.action, self.hidden = action, hidden
        self.lr, self.entropy_coef, self.seed = lr, entropy_coef, seed
        self.policy: AdversaryPolicy | None = None
        self.optimizer: torch.optim.Optimizer | None = None
        self.reward_stats = RunningStd()
        self.updates = 0

    def build(self, obs_dim: int) -> None:
        """Networks seeded by ``seed`` (without touching the global torch generator)."""
        with torch.random.fork_rng():
            torch.manual_seed(self.seed)
            self.policy = AdversaryPolicy(obs_dim, self.action, self.hidden)
        self.optimizer = torch.optim.Adam(self.policy.parameters(), lr=self.lr)

    def update(self, batch: list[Step]) -> dict[str, float]:
        """One gradient step of :func:`reinforce_loss` on ``batch``, rewards scaled by the
        running standard deviation (updated with them first)."""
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
