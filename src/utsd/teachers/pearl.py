"""The meta-teacher: PEARL (Rakelly et al. 2019) over the teacher MDP.

Each student spec (algorithm, network, learning rate, pre-training; seed aside) is one task of
the meta-RL problem (paper §"Context-based Student Embedding"). The teacher keeps, per student:

- a replay buffer of all its teacher transitions (s, a, r, s′) — the RL batches;
- a recent-context buffer of its last ``context_episodes`` episodes — the context c.

A context encoder maps every transition c_n to a Gaussian factor N(μ_n, σ_n²); their product is
the posterior q_φ(z|c) (:func:`product_of_gaussians`), pulled towards N(0, I) by a KL term of
weight ``kl_weight`` (the information bottleneck). SAC's actor and twin critics see [s ‖ z]. The
critics' Bellman loss trains the encoder through z; the actor and the temperature see z
detached, as in the reference.

Acting: before every teacher step the posterior is re-inferred from the student's recent
context plus the transitions of the current episode (the horizon is only 12, so the reference's
once-per-episode inference would waste most of the episode), and the context is kept across
episodes with the same student. An unseen student starts from the prior. While training, z is
sampled from the posterior and actions from π (posterior sampling); otherwise z is still sampled
from the posterior before every step — the reference's meta-test behaviour, with the run's seed —
and the action is π's mode (``eval_latent="mean"`` takes the posterior mean instead: a
deterministic teacher that repeats its choice while a stalled student's scores stay put).

Changes from the reference (documented in docs/architecture.md): batch 256 is split over
``meta_batch`` = 4 students (the reference takes 256 per task for 16 tasks); the context fed to
the encoder in training is a random subset of 0..``context_batch`` transitions of the recent
context, so the policy is trained on the small contexts it meets early in an episode with a new
student; transitions in the context include s′; discrete SAC with automatic entropy tuning
instead of a fixed α.
"""

from __future__ import annotations

import collections
import dataclasses
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from utsd.errors import UTSDError
from utsd.teachers.replay import ReplayBuffer
from utsd.teachers.sac_heads import SACConfig, load_optimizer_arrays, mlp
from utsd.teachers.single_task import SingleTaskTeacher, to_batch

VAR_MIN = 1e-7
EVAL_LATENTS = ("sample", "mean")


@dataclasses.dataclass
class PEARLConfig(SACConfig):
    """PEARL hyper-parameters on top of SAC's (reference values: latent 5, encoder 200×3,
    KL weight 0.1, lr 3e-4, batch 256, τ 0.005).

    ``buffer_size`` is per student; ``context_batch`` bounds the transitions fed to the encoder
    (the reference's embedding batch, 64).
    """

    latent_dim: int = 5
    encoder_hidden: tuple[int, ...] = (200, 200, 200)
    kl_weight: float = 0.1
    meta_batch: int = 4
    context_batch: int = 64
    context_episodes: int = 2
    buffer_size: int = 5000
    #: How the latent is chosen when not training (``utsd run``, ``compare``, ``transfer``):
    #: ``sample`` draws z ~ q_φ(z|c) before every step, as the reference's posterior sampling
    #: does at meta-test time (seeded by the run); ``mean`` takes the posterior mean.
    eval_latent: str = "sample"

    def __post_init__(self) -> None:
        super().__post_init__()
        self.encoder_hidden = tuple(int(h) for h in self.encoder_hidden)
        for key in ("latent_dim", "meta_batch", "context_batch", "context_episodes"):
            if int(getattr(self, key)) < 1:
                raise UTSDError(f"teacher option {key}={getattr(self, key)!r} must be ≥ 1")
        if self.kl_weight < 0:
            raise UTSDError(f"teacher option kl_weight={self.kl_weight!r} must be ≥ 0")
        if self.eval_latent not in EVAL_LATENTS:
            raise UTSDError(
                f"teacher option eval_latent={self.eval_latent!r} must be one of "
                f"{', '.join(EVAL_LATENTS)}"
            )


def product_of_gaussians(mu: torch.Tensor, var: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Posterior of independent Gaussian factors N(μ_n, σ_n²) over the context axis (−2):

    σ² = 1 / Σ_n σ_n⁻², μ = σ² Σ_n μ_n / σ_n² (PEARL §4.1, q_φ(z|c) ∝ Π_n Ψ_φ(z|c_n)).
    """
    var = var.clamp_min(VAR_MIN)
    post_var = 1.0 / (1.0 / var).sum(dim=-2)
    post_mu = post_var * (mu / var).sum(dim=-2)
    return post_mu, post_var


def posterior_sample(mu: np.ndarray, var: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """z ~ N(μ, σ²) (PEARL's posterior sampling, Rakelly et al. 2019, §4.2)."""
    return (mu + np.sqrt(var) * rng.standard_normal(mu.shape)).astype(np.float32)


def kl_to_standard_normal(mu: torch.Tensor, var: torch.Tensor) -> torch.Tensor:
    """KL(N(μ, diag σ²) ‖ N(0, I)) = ½ Σ_d (σ_d² + μ_d² − 1 − log σ_d²), the information
    bottleneck of PEARL eq. 3."""
    return 0.5 * (var + mu.pow(2) - 1.0 - torch.log(var)).sum(-1)


class ContextEncoder(nn.Module):
    """Ψ_φ(z | c_n): one Gaussian factor per context transition c_n = (s, a, r, s′)."""

    def __init__(self, context_dim: int, latent_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.latent_dim = latent_dim
        self.net = mlp(context_dim, hidden, 2 * latent_dim)

    def posterior(self, context: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(μ, σ²) of q_φ(z|c) for a context of shape (N, context_dim); N = 0 gives the prior."""
        if context.shape[0] == 0:
            return torch.zeros(self.latent_dim), torch.ones(self.latent_dim)
        mu, raw = self.net(context).chunk(2, dim=-1)
        return product_of_gaussians(mu, F.softplus(raw))


def context_rows(record: dict[str, np.ndarray]) -> np.ndarray:
    """Context transitions c_n = [s ‖ a ‖ r ‖ s′] of an episode record."""
    return np.concatenate(
        [record["obs"], record["act"], record["rew"][:, None], record["next_obs"]], axis=1
    ).astype(np.float32)


class PEARLTeacher(SingleTaskTeacher):
    """The meta-teacher: SAC conditioned on a latent student embedding z ~ q_φ(z|c)."""

    name = "meta"
    kind = "meta"
    config_cls = PEARLConfig
    acting_options = ("eval_latent",)

    def __init__(self, family, **options: Any):
        super().__init__(family, **options)
        self.buffers: dict[str, ReplayBuffer] = {}
        self.contexts: dict[str, collections.deque] = {}

    # ----------------------------------------------------------------- building
    def _cond_dim(self) -> int:
        return self.cfg.latent_dim

    def _build_extra(self) -> None:
        ctx_dim = 2 * self.obs_dim + self.sac.head.act_dim + 1
        self.encoder = ContextEncoder(ctx_dim, self.cfg.latent_dim, self.cfg.encoder_hidden)
        self.enc_opt = torch.optim.Adam(self.encoder.parameters(), lr=self.cfg.lr)
        self.buffers, self.contexts = {}, {}

    # ----------------------------------------------------------------- acting
    def current_context(self) -> np.ndarray:
        """The student's recent context plus this episode's transitions so far."""
        parts = list(self.contexts.get(self._task, ()))
        if self._rows:
            parts.append(context_rows(self.episode_record()))
        if not parts:
            return np.zeros((0, 2 * self.obs_dim + self.sac.head.act_dim + 1), np.float32)
        return np.concatenate(parts, axis=0)

    def posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """(μ, σ²) of q_φ(z|c) for the current student, re-inferred from the current context."""
        with torch.no_grad():
            mu, var = self.encoder.posterior(torch.as_tensor(self.current_context()))
        return mu.numpy(), var.numpy()

    def begin(self, ctx) -> None:
        super().begin(ctx)
        self._eval_rng = ctx.rng

    def _latent(self) -> np.ndarray:
        mu, var = self.posterior()
        if self.training:
            rng = self._rng
        elif self.cfg.eval_latent == "mean":
            return mu
        else:
            rng = self._eval_rng
        return posterior_sample(mu, var, rng)

    # ----------------------------------------------------------------- learning
    def _remember(self, record: dict[str, Any]) -> None:
        if len(record["rew"]) == 0:
            return
        dq = self.contexts.setdefault(
            record["task"], collections.deque(maxlen=self.cfg.context_episodes)
        )
        dq.append(context_rows(record))

    def _store(self, record: dict[str, Any]) -> None:
        if len(record["rew"]) == 0:
            return
        buf = self.buffers.get(record["task"])
        if buf is None:
            buf = self.buffers[record["task"]] = ReplayBuffer(
                self.obs_dim, self.sac.head.act_dim, self.cfg.buffer_size
            )
        buf.add(record["obs"], record["act"], record["rew"], record["next_obs"], record["done"])

    def _sample_context(self, task: str) -> torch.Tensor:
        rows = (
            np.concatenate(list(self.contexts[task]), axis=0)
            if self.contexts.get(task)
            else np.zeros((0, 2 * self.obs_dim + self.sac.head.act_dim + 1), np.float32)
        )
        k = int(self._rng.integers(0, min(len(rows), self.cfg.context_batch) + 1))
        return torch.as_tensor(rows[self._rng.choice(len(rows), size=k, replace=False)])

    def _update(self) -> dict[str, float]:
        tasks = sorted(self.buffers)
        chosen = [tasks[i] for i in self._rng.integers(0, len(tasks), size=self.cfg.meta_batch)]
        per_task = max(1, self.cfg.batch_size // self.cfg.meta_batch)
        zs, kls, rows = [], [], []
        for task in chosen:
            mu, var = self.encoder.posterior(self._sample_context(task))
            zs.append((mu + var.sqrt() * torch.randn_like(mu)).expand(per_task, -1))
            kls.append(kl_to_standard_normal(mu, var))
            rows.append(self.buffers[task].sample(per_task, self._rng))
        batch = to_batch({k: np.concatenate([r[k] for r in rows]) for k in rows[0]})
        z = torch.cat(zs)
        kl = torch.stack(kls).sum()  # summed over the meta-batch, as in the reference
        critic = self.sac.critic_loss(batch, z)
        self.sac.q_opt.zero_grad()
        self.enc_opt.zero_grad()
        (critic + self.cfg.kl_weight * kl).backward()
        self.sac.q_opt.step()
        self.enc_opt.step()
        logs = self.sac.policy_step(batch["obs"], z)
        self.sac.update_targets()
        return {"critic_loss": critic.item(), "kl": kl.item() / len(chosen), **logs}

    # ----------------------------------------------------------------- persistence
    def _modules(self) -> dict[str, nn.Module]:
        return {**self.sac.modules(), "encoder": self.encoder}

    def _optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {**self.sac.optimizers(), "enc_opt": self.enc_opt}

    def _task_order(self) -> list[str]:
        return sorted(set(self.buffers) | set(self.contexts))

    def _acting_modules(self) -> dict[str, nn.Module]:
        return {**super()._acting_modules(), "encoder": self.encoder}

    def _context_arrays(self) -> dict[str, np.ndarray]:
        arrays: dict[str, np.ndarray] = {}
        for i, task in enumerate(self._task_order()):
            if self.contexts.get(task):
                arrays[f"context.{i}"] = np.concatenate(list(self.contexts[task]), axis=0)
        return arrays

    def _buffer_arrays(self) -> dict[str, np.ndarray]:
        arrays: dict[str, np.ndarray] = {}
        for i, task in enumerate(self._task_order()):
            if task in self.buffers:
                arrays.update(self.buffers[task].to_arrays(f"replay.{i}"))
        return arrays

    def _meta(self) -> dict[str, Any]:
        tasks = self._task_order()
        return {
            **super()._meta(),
            "tasks": tasks,
            "context_lengths": [[len(e) for e in self.contexts.get(t, ())] for t in tasks],
            "buffered": [t in self.buffers for t in tasks],
        }

    def _restore_extra(
        self, arrays: dict[str, np.ndarray], meta: dict[str, Any], full: bool
    ) -> None:
        if full:
            load_optimizer_arrays(self.enc_opt, arrays, "enc_opt")
        try:
            tasks, lengths = list(meta["tasks"]), list(meta["context_lengths"])
            buffered = list(meta["buffered"])
        except KeyError as exc:
            raise UTSDError(f"meta-teacher checkpoint lacks {exc}") from None
        for i, (task, lens) in enumerate(zip(tasks, lengths)):
            if lens:
                rows = arrays.get(f"context.{i}")
                if rows is None or len(rows) != sum(lens):
                    raise UTSDError(
                        f"meta-teacher checkpoint: context of {task!r} is missing "
                        "or does not match its metadata"
                    )
                dq = self.contexts[task] = collections.deque(maxlen=self.cfg.context_episodes)
                for part in np.split(rows, np.cumsum(lens)[:-1]):
                    dq.append(part)
            if full and buffered[i]:
                self.buffers[task] = ReplayBuffer.from_arrays(
                    arrays, f"replay.{i}", self.cfg.buffer_size
                )
