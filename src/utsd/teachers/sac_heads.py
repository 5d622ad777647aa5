"""Soft Actor-Critic parts shared by the single-task teacher and the PEARL meta-teacher.

:class:`SAC` is twin-critic SAC (Haarnoja et al. 2018) with automatic entropy tuning, over an
input x = [s ‖ z] where z is an optional conditioning vector (PEARL's latent context; empty for
the single-task teacher). The action space picks the head:

- ``Discrete`` → :class:`DiscreteHead`, discrete SAC (Christodoulou 2019): the actor outputs
  π(·|x) over all actions, each critic outputs Q(x, ·), and expectations over actions are exact;
- ``Box`` → :class:`GaussianHead`, a tanh-squashed Gaussian actor with critics Q(x, a).

:meth:`SAC.update` is one whole update (critics, actor and temperature, targets), the
single-task teacher's. For PEARL the critic loss is returned, not stepped
(:meth:`SAC.critic_loss`, :meth:`SAC.critic_step`), so it can add its KL term and
back-propagate the Bellman error into the context encoder through z (Rakelly et al. 2019,
§4.2); the policy step always sees z detached.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from torch import nn

from utsd.errors import UTSDError

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


@dataclasses.dataclass
class SACConfig:
    """SAC hyper-parameters (defaults close to PEARL's reference SAC, changes noted).

    ``updates_per_episode``: gradient steps after every teacher episode. A teacher transition
    costs a whole student training run (seconds), so the teacher takes many more gradient steps
    per transition than the reference's ~1.
    ``target_entropy_ratio``: discrete head's target entropy as a fraction of log |A|; the
    reference uses a fixed α with reward scale 5 for continuous control, which has no direct
    discrete analogue.
    """

    hidden: tuple[int, ...] = (256, 256)
    lr: float = 3e-4
    batch_size: int = 256
    gamma: float = 0.99
    tau: float = 0.005
    reward_scale: float = 1.0
    init_alpha: float = 0.1
    target_entropy_ratio: float = 0.4
    updates_per_episode: int = 100
    buffer_size: int = 20_000
    seed: int = 0

    def __post_init__(self) -> None:
        self.hidden = tuple(int(h) for h in self.hidden)
        for key in ("batch_size", "updates_per_episode", "buffer_size"):
            if int(getattr(self, key)) < (0 if key == "updates_per_episode" else 1):
                raise UTSDError(f"teacher option {key}={getattr(self, key)!r} is out of range")
        if not 0.0 < self.tau <= 1.0 or not 0.0 <= self.gamma <= 1.0 or self.lr <= 0:
            raise UTSDError("teacher options need 0 < tau ≤ 1, 0 ≤ gamma ≤ 1 and lr > 0")

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in out.items()}


def mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int) -> nn.Sequential:
    """Fully connected ReLU network."""
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(in_dim, h), nn.ReLU()]
        in_dim = h
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """θ_target ← τ θ + (1 − τ) θ_target (soft target update)."""
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters()):
            t.mul_(1.0 - tau).add_(s, alpha=tau)


class DiscreteHead(nn.Module):
    """Discrete SAC: actor logits over n actions and twin critics Q(x, ·)."""

    def __init__(self, in_dim: int, space: spaces.Discrete, hidden: tuple[int, ...]):
        super().__init__()
        self.n = int(space.n)
        self.act_dim = self.n
        self.actor = mlp(in_dim, hidden, self.n)
        self.q1 = mlp(in_dim, hidden, self.n)
        self.q2 = mlp(in_dim, hidden, self.n)

    def default_target_entropy(self, ratio: float) -> float:
        return ratio * math.log(self.n)

    def features(self, actions: np.ndarray) -> np.ndarray:
        """One-hot action features (for replay rows and PEARL's context)."""
        a = np.asarray(actions, dtype=np.int64).reshape(-1)
        return np.eye(self.n, dtype=np.float32)[a]

    def act(self, x: torch.Tensor, deterministic: bool) -> np.ndarray:
        logits = self.actor(x)
        if deterministic:
            return logits.argmax(dim=-1).cpu().numpy()
        return torch.distributions.Categorical(logits=logits).sample().cpu().numpy()

    def q(self, x: torch.Tensor, a_feat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return (self.q1(x) * a_feat).sum(-1), (self.q2(x) * a_feat).sum(-1)

    def soft_value(
        self, x: torch.Tensor, alpha: torch.Tensor, target: DiscreteHead
    ) -> torch.Tensor:
        """V(x) = Σ_a π(a|x) [min_j Q_j^target(x, a) − α log π(a|x)]."""
        logp = F.log_softmax(self.actor(x), dim=-1)
        q = torch.min(target.q1(x), target.q2(x))
        return (logp.exp() * (q - alpha * logp)).sum(-1)

    def actor_loss(self, x: torch.Tensor, alpha: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(E_x Σ_a π(a|x) [α log π(a|x) − min_j Q_j(x, a)], E_x Σ_a π log π)."""
        logp = F.log_softmax(self.actor(x), dim=-1)
        p = logp.exp()
        with torch.no_grad():
            q = torch.min(self.q1(x), self.q2(x))
        loss = (p * (alpha * logp - q)).sum(-1).mean()
        return loss, (p * logp).sum(-1).detach()


class GaussianHead(nn.Module):
    """Tanh-Gaussian SAC for a Box action space; features are actions scaled to [−1, 1]."""

    def __init__(self, in_dim: int, space: spaces.Box, hidden: tuple[int, ...]):
        super().__init__()
        self.act_dim = int(np.prod(space.shape))
        self.shape = space.shape
        self.register_buffer("low", torch.as_tensor(space.low, dtype=torch.float32).reshape(-1))
        self.register_buffer("high", torch.as_tensor(space.high, dtype=torch.float32).reshape(-1))
        self.actor = mlp(in_dim, hidden, 2 * self.act_dim)
        self.q1 = mlp(in_dim + self.act_dim, hidden, 1)
        self.q2 = mlp(in_dim + self.act_dim, hidden, 1)

    def default_target_entropy(self, ratio: float) -> float:
        return -float(self.act_dim)

    def features(self, actions: np.ndarray) -> np.ndarray:
        a = np.asarray(actions, dtype=np.float32).reshape(-1, self.act_dim)
        low, high = self.low.numpy(), self.high.numpy()
        return np.clip(2.0 * (a - low) / (high - low) - 1.0, -1.0, 1.0).astype(np.float32)

    def _sample(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Reparameterized a = tanh(u), u ~ N(μ, σ²), with log π(a|x) (change of variables)."""
        mu, log_std = self.actor(x).chunk(2, dim=-1)
        std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp()
        u = mu + std * torch.randn_like(mu)
        a = torch.tanh(u)
        logp = torch.distributions.Normal(mu, std).log_prob(u).sum(-1)
        logp = logp - torch.log(1.0 - a.pow(2) + 1e-6).sum(-1)
        return a, logp

    def act(self, x: torch.Tensor, deterministic: bool) -> np.ndarray:
        a = torch.tanh(self.actor(x).chunk(2, dim=-1)[0]) if deterministic else self._sample(x)[0]
        env = self.low + (a + 1.0) * 0.5 * (self.high - self.low)
        return env.cpu().numpy().reshape((-1, *self.shape))

    def q(self, x: torch.Tensor, a_feat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        xa = torch.cat([x, a_feat], dim=-1)
        return self.q1(xa).squeeze(-1), self.q2(xa).squeeze(-1)

    def soft_value(
        self, x: torch.Tensor, alpha: torch.Tensor, target: GaussianHead
    ) -> torch.Tensor:
        """V(x) = min_j Q_j^target(x, a′) − α log π(a′|x), a′ ~ π(·|x)."""
        a, logp = self._sample(x)
        q1, q2 = target.q(x, a)
        return torch.min(q1, q2) - alpha * logp

    def actor_loss(self, x: torch.Tensor, alpha: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(E_x [α log π(a|x) − min_j Q_j(x, a)], log π(a|x)) with a reparameterized."""
        a, logp = self._sample(x)
        q1, q2 = self.q(x, a)
        return (alpha * logp - torch.min(q1, q2)).mean(), logp.detach()


def make_head(in_dim: int, space: spaces.Space, hidden: tuple[int, ...]) -> nn.Module:
    if isinstance(space, spaces.Discrete):
        return DiscreteHead(in_dim, space, hidden)
    if isinstance(space, spaces.Box):
        return GaussianHead(in_dim, space, hidden)
    raise UTSDError(f"SAC teachers support Discrete and Box action spaces, not {space}")


class SAC:
    """Twin-critic SAC over x = [s ‖ z]; ``cond_dim`` = dim z (0 for no conditioning)."""

    def __init__(self, obs_dim: int, cond_dim: int, space: spaces.Space, cfg: SACConfig):
        self.cfg = cfg
        self.obs_dim, self.cond_dim = obs_dim, cond_dim
        self.head = make_head(obs_dim + cond_dim, space, cfg.hidden)
        self.target = copy.deepcopy(self.head).requires_grad_(False)
        self.q_params = list(self.head.q1.parameters()) + list(self.head.q2.parameters())
        self.q_opt = torch.optim.Adam(self.q_params, lr=cfg.lr)
        self.pi_opt = torch.optim.Adam(self.head.actor.parameters(), lr=cfg.lr)
        self.log_alpha = torch.tensor(math.log(cfg.init_alpha), requires_grad=True)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.lr)
        self.target_entropy = self.head.default_target_entropy(cfg.target_entropy_ratio)

    @property
    def alpha(self) -> torch.Tensor:
        return self.log_alpha.exp().detach()

    def features(self, actions: np.ndarray) -> np.ndarray:
        return self.head.features(actions)

    @torch.no_grad()
    def act(self, obs: np.ndarray, z: np.ndarray | None, deterministic: bool) -> np.ndarray:
        x = torch.as_tensor(np.atleast_2d(obs), dtype=torch.float32)
        if self.cond_dim:
            x = torch.cat([x, torch.as_tensor(np.atleast_2d(z), dtype=torch.float32)], dim=-1)
        return self.head.act(x, deterministic)

    def critic_loss(self, batch: dict[str, torch.Tensor], z: torch.Tensor | None) -> torch.Tensor:
        """Σ_j E[(Q_j(s, a, z) − y)²], y = scale·r + γ (1 − done) V_target(s′, z̄).

        Gradients reach z (the encoder) through Q(s, a, z) only; the target uses z detached.
        """
        obs, next_obs = batch["obs"], batch["next_obs"]
        if z is not None:
            obs = torch.cat([obs, z], dim=-1)
            next_obs = torch.cat([next_obs, z.detach()], dim=-1)
        with torch.no_grad():
            v_next = self.head.soft_value(next_obs, self.alpha, self.target)
            y = self.cfg.reward_scale * batch["rew"] + self.cfg.gamma * (1 - batch["done"]) * v_next
        q1, q2 = self.head.q(obs, batch["act"])
        return F.mse_loss(q1, y) + F.mse_loss(q2, y)

    def critic_step(self, loss: torch.Tensor, *also: torch.optim.Optimizer) -> None:
        """One gradient step of the critics on ``loss``, and of the optimizers ``also`` (PEARL's
        encoder, which its KL term and the Bellman error through z train)."""
        optimizers = (self.q_opt, *also)
        for opt in optimizers:
            opt.zero_grad()
        loss.backward()
        for opt in optimizers:
            opt.step()

    def update(self, batch: dict[str, torch.Tensor], z: torch.Tensor | None) -> dict[str, float]:
        """One SAC update on ``batch``: critics, actor and temperature, target networks."""
        critic = self.critic_loss(batch, z)
        self.critic_step(critic)
        logs = self.policy_step(batch["obs"], z)
        self.update_targets()
        return {"critic_loss": critic.item(), **logs}

    def policy_step(self, obs: torch.Tensor, z: torch.Tensor | None) -> dict[str, float]:
        """One actor step and one temperature step; z is detached (the encoder learns from the
        critic only)."""
        x = obs if z is None else torch.cat([obs, z.detach()], dim=-1)
        loss, logp = self.head.actor_loss(x, self.alpha)
        self.pi_opt.zero_grad()
        loss.backward()
        self.pi_opt.step()
        alpha_loss = -(self.log_alpha * (logp + self.target_entropy)).mean()
        self.alpha_opt.zero_grad()
        alpha_loss.backward()
        self.alpha_opt.step()
        return {
            "actor_loss": loss.item(),
            "alpha": float(self.alpha),
            "entropy": float(-logp.mean()),
        }

    def update_targets(self) -> None:
        polyak_update(self.target, self.head, self.cfg.tau)

    # ----------------------------------------------------------------- persistence
    def modules(self) -> dict[str, nn.Module]:
        return {"head": self.head, "target": self.target}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"q_opt": self.q_opt, "pi_opt": self.pi_opt, "alpha_opt": self.alpha_opt}
