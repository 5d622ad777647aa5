"""The meta-teacher: PEARL (Rakelly et al. 2019) over the teacher MDP.

Each student spec (algorithm, network, learning rate, pre-training; seed aside) is one task of
the meta-RL problem (paper §"Context-based Student Embedding"). The teacher keeps, per student:

- a replay buffer of all its teacher transitions (s, a, r, s′) — the RL batches;
- a recent-context buffer of its last ``context_episodes`` episodes — the context c.

It is composed of a SAC learner (``sac_heads.SAC``) and a context encoder (``context.py``). The
encoder maps every transition c_n to a Gaussian factor N(μ_n, σ_n²); their product is the
posterior q_φ(z|c) (:func:`product_of_gaussians`), pulled towards N(0, I) by a KL term of weight
``kl_weight`` (the information bottleneck). SAC's actor and twin critics see [s ‖ z]. The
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

The episode records, the training protocol of ``utsd train-teacher`` and the checkpoints are
the SAC teachers' shared plumbing (``sac_teacher.py``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch

from utsd.domains.base import EnvFamily
from utsd.errors import UTSDError
from utsd.teachers.base import LearningTeacher, TeachingContext, Transition
from utsd.teachers.context import (
    ContextEncoder,
    StudentContexts,
    context_dim,
    context_rows,
    context_subset,
    kl_to_standard_normal,
    posterior_sample,
    product_of_gaussians,
    reparameterized_sample,
)
from utsd.teachers.replay import ReplayBuffer, TaskBuffers
from utsd.teachers.sac_heads import SAC, SACConfig
from utsd.teachers.sac_teacher import (
    FULL,
    SACCheckpoints,
    SACParts,
    as_action,
    check_can_learn,
    check_size,
    mean_logs,
    read_meta,
    sac_meta,
    stack_rows,
    student_key,
    to_batch,
    transition_row,
)

__all__ = ["PEARLConfig", "PEARLTeacher", "kl_to_standard_normal", "product_of_gaussians"]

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


#: Options that only change how a trained teacher acts: given when the teacher is made, they
#: override the values saved in a checkpoint it then loads.
ACTING_OPTIONS = ("eval_latent",)


class PEARLTeacher(SACCheckpoints, LearningTeacher):
    """The meta-teacher: SAC conditioned on a latent student embedding z ~ q_φ(z|c)."""

    name = "meta"
    kind = "meta"
    trainable = True
    policy_checkpoints = True

    def __init__(self, family: EnvFamily, **options: Any):
        self.family = family
        self.cfg = PEARLConfig(**options)
        self._acting = {k: getattr(self.cfg, k) for k in ACTING_OPTIONS if k in options}
        self.space = family.teacher_action_space
        self.training = False
        self.obs_dim: int | None = None
        self.sac: SAC | None = None
        self.encoder: ContextEncoder | None = None
        #: Per student: its replay buffer and its recent context (made by :meth:`build`).
        self.buffers: dict[str, ReplayBuffer] = {}
        self.contexts: dict = {}
        self.episodes_learned = 0
        self.updates = 0
        self._actor_only = False
        #: Loaded from a policy-only checkpoint: it acts (and adapts its context) but has no
        #: critics, optimizers or replay to learn with.
        self.policy_only = False
        self._rows: list[tuple] = []
        self._task = ""
        self._rng = np.random.default_rng(self.cfg.seed)

    def _build(self, obs_dim: int) -> None:
        self.obs_dim = int(obs_dim)
        with torch.random.fork_rng():
            torch.manual_seed(self.cfg.seed)
            self.sac = SAC(self.obs_dim, self.cfg.latent_dim, self.space, self.cfg)
            width = context_dim(self.obs_dim, self.sac.head.act_dim)
            self.encoder = ContextEncoder(width, self.cfg.latent_dim, self.cfg.encoder_hidden)
            self.enc_opt = torch.optim.Adam(self.encoder.parameters(), lr=self.cfg.lr)
        self.buffers = TaskBuffers(self.obs_dim, self.sac.head.act_dim, self.cfg.buffer_size)
        self.contexts = StudentContexts(self.cfg.context_episodes, width)

    def build(self, obs_dim: int) -> None:
        """Create the networks for a validation set of ``obs_dim`` environments (once)."""
        if self.sac is None:
            self._build(obs_dim)
        else:
            check_size(self.name, self.obs_dim, obs_dim)

    # ----------------------------------------------------------------- acting
    def begin(self, ctx: TeachingContext) -> None:
        super().begin(ctx)
        self.build(len(ctx.validation_set))
        self._task = student_key(ctx)
        self._rows = []
        self._eval_rng = ctx.rng

    def posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """(μ, σ²) of q_φ(z|c) for the current student, re-inferred from its recent context
        plus this episode's transitions so far."""
        current = [context_rows(self.episode_record())] if self._rows else []
        with torch.no_grad():
            context = torch.as_tensor(self.contexts.rows(self._task, current))
            mu, var = self.encoder.posterior(context)
        return mu.numpy(), var.numpy()

    def _latent(self) -> np.ndarray:
        """z for the next action: sampled from the posterior (with the teacher's generator in
        training, the run's otherwise), or its mean with ``eval_latent="mean"``."""
        mu, var = self.posterior()
        if self.training:
            return posterior_sample(mu, var, self._rng)
        if self.cfg.eval_latent == "mean":
            return mu
        return posterior_sample(mu, var, self._eval_rng)

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        return as_action(self.sac.act(obs, self._latent(), deterministic=not self.training)[0])

    def observe(self, transition: Transition) -> None:
        feat = self.sac.features(np.asarray(transition.action))[0]
        self._rows.append(transition_row(transition, feat))

    def episode_record(self) -> dict[str, Any]:
        """The last episode's transitions, as plain arrays (picklable, for worker processes)."""
        return {"task": self._task, **stack_rows(self._rows, self.sac.head.act_dim, self.obs_dim)}

    def end(self) -> dict[str, float]:
        """Keep the episode as the student's context (also when not training); learn from it."""
        if self._actor_only:
            return {}
        record = self.episode_record()
        self.contexts.remember(record)
        if not self.training:
            return {}
        return self.learn_from([record], remember=False)

    # ----------------------------------------------------------------- learning
    def learn_from(self, records: list[dict[str, Any]], remember: bool = True) -> dict[str, float]:
        """Store episodes collected anywhere (this process or workers) as context and replay
        of their students and take ``updates_per_episode`` gradient steps per episode."""
        check_can_learn(self.name, self.sac is not None, self.policy_only)
        for rec in records:
            if remember:
                self.contexts.remember(rec)
            self.buffers.add(rec)
        self.episodes_learned += len(records)
        logs = []
        for _ in range(self.cfg.updates_per_episode * len(records)):
            logs.append(self._update())
            self.updates += 1
        # the sampling stream after an update is a function of (seed, updates), as after a
        # load: a resumed training samples exactly what the uninterrupted one sampled
        self._rng = np.random.default_rng([self.cfg.seed, self.updates])
        return mean_logs(logs, self.updates)

    def _update(self) -> dict[str, float]:
        """One PEARL step: a meta-batch of students, a posterior sample z from a random subset
        of each one's context, the critic loss + KL through the encoder, actor and temperature
        steps with z detached."""
        tasks = sorted(self.buffers)
        chosen = [tasks[i] for i in self._rng.integers(0, len(tasks), size=self.cfg.meta_batch)]
        per_task = max(1, self.cfg.batch_size // self.cfg.meta_batch)
        zs, kls, rows = [], [], []
        for task in chosen:
            context = context_subset(self.contexts.rows(task), self.cfg.context_batch, self._rng)
            mu, var = self.encoder.posterior(context)
            zs.append(reparameterized_sample(mu, var).expand(per_task, -1))
            kls.append(kl_to_standard_normal(mu, var))
            rows.append(self.buffers[task].sample(per_task, self._rng))
        batch = to_batch({k: np.concatenate([r[k] for r in rows]) for k in rows[0]})
        z = torch.cat(zs)
        kl = torch.stack(kls).sum()  # summed over the meta-batch, as in the reference
        critic = self.sac.critic_loss(batch, z)
        self.sac.critic_step(critic + self.cfg.kl_weight * kl, self.enc_opt)
        logs = self.sac.policy_step(batch["obs"], z)
        self.sac.update_targets()
        return {"critic_loss": critic.item(), "kl": kl.item() / len(chosen), **logs}

    # ----------------------------------------------------------------- persistence
    def _tasks(self) -> list[str]:
        return sorted(set(self.buffers) | set(self.contexts))

    def _parts(self) -> SACParts:
        tasks = self._tasks()
        return SACParts(
            modules={**self.sac.modules(), "encoder": self.encoder},
            acting={"head.actor": self.sac.head.actor, "encoder": self.encoder},
            optimizers={**self.sac.optimizers(), "enc_opt": self.enc_opt},
            log_alpha=self.sac.log_alpha,
            replay=lambda: self.buffers.to_arrays(tasks),
            context=self.contexts.to_arrays(tasks),
        )

    def _meta(self) -> dict[str, Any]:
        tasks = self._tasks()
        return {
            **sac_meta(self),
            "tasks": tasks,
            "context_lengths": self.contexts.lengths(tasks),
            "buffered": [t in self.buffers for t in tasks],
        }

    def _restore(self, arrays: dict[str, np.ndarray], meta: dict[str, Any], mode: str) -> None:
        self.cfg, obs_dim = read_meta(meta, self.family, PEARLConfig, self._acting)
        self._rng = np.random.default_rng([self.cfg.seed, int(meta.get("updates", 0))])
        self._build(obs_dim)
        self._parts().load(arrays, mode)
        try:
            tasks, lengths = list(meta["tasks"]), list(meta["context_lengths"])
            buffered = list(meta["buffered"])
        except KeyError as exc:
            raise UTSDError(f"meta-teacher checkpoint lacks {exc}") from None
        self.contexts.restore(arrays, tasks, lengths)
        if mode == FULL:
            self.buffers.restore(arrays, tasks, buffered)
        self.episodes_learned = int(meta.get("episodes_learned", 0))
        self.updates = int(meta.get("updates", 0))
