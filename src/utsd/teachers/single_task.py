"""The single-task teacher: SAC over the teacher MDP, one replay buffer for every student.

This is the ablation the paper implies for its meta-teacher: the same SAC (``sac_heads.SAC``)
without PEARL's latent context, so it cannot tell students apart except through Enc(π).

It also carries the plumbing the PEARL teacher (``pearl.py``) inherits: recording an episode's
transitions, the training protocol of ``utsd train-teacher`` (``training``, ``policy_state`` /
``load_policy_state`` for worker processes, ``episode_record``, ``learn_from``), and checkpoints
(safetensors tensors + JSON metadata).

Modes: with ``training`` False (``utsd run``, ``utsd transfer``) the teacher acts greedily and
never updates its weights; with ``training`` True it samples actions and, in ``end``, stores the
episode and takes ``updates_per_episode`` gradient steps. A teacher restored with
``load_policy_state`` is a pure actor (a worker process): ``end`` only records the episode, and
the main process learns from it with ``learn_from``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from utsd.domains.base import EnvFamily
from utsd.errors import UTSDError
from utsd.runtime.checkpoint import load_checkpoint, save_checkpoint
from utsd.teachers.base import LearningTeacher, TeachingContext, Transition
from utsd.teachers.replay import ReplayBuffer
from utsd.teachers.sac_heads import (
    SAC,
    SACConfig,
    load_module_arrays,
    load_optimizer_arrays,
    module_arrays,
    optimizer_arrays,
)


def student_key(ctx: TeachingContext) -> str:
    """The task identity of a student: its spec without the seed (PEARL's task index)."""
    return ctx.student.spec.with_seed(0).to_string()


def stack_rows(rows: list[tuple], act_dim: int, obs_dim: int) -> dict[str, np.ndarray]:
    """Teacher transitions (s, a_features, r, s′, done) as arrays."""
    if not rows:
        return {
            "obs": np.zeros((0, obs_dim), np.float32),
            "act": np.zeros((0, act_dim), np.float32),
            "rew": np.zeros(0, np.float32),
            "next_obs": np.zeros((0, obs_dim), np.float32),
            "done": np.zeros(0, np.float32),
        }
    obs, act, rew, nxt, done = zip(*rows)
    return {
        "obs": np.stack(obs).astype(np.float32),
        "act": np.stack(act).astype(np.float32),
        "rew": np.asarray(rew, np.float32),
        "next_obs": np.stack(nxt).astype(np.float32),
        "done": np.asarray(done, np.float32),
    }


def to_batch(rows: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {k: torch.as_tensor(v) for k, v in rows.items()}


class SingleTaskTeacher(LearningTeacher):
    """SAC teacher without latent context (discrete head for Discrete θ actions, tanh-Gaussian
    head for Box)."""

    name = "single-task"
    kind = "single-task"
    trainable = True
    policy_checkpoints = True
    config_cls: type[SACConfig] = SACConfig
    #: Options that only change how a trained teacher acts: given when the teacher is made,
    #: they override the values saved in a checkpoint it then loads.
    acting_options: tuple[str, ...] = ()

    def __init__(self, family: EnvFamily, **options: Any):
        self.family = family
        self.cfg = self.config_cls(**options)
        self._acting = {k: getattr(self.cfg, k) for k in self.acting_options if k in options}
        self.space = family.teacher_action_space
        self.training = False
        self.obs_dim: int | None = None
        self.sac: SAC | None = None
        self.episodes_learned = 0
        self.updates = 0
        self._actor_only = False
        #: Loaded from a policy-only checkpoint: it acts (and adapts its context) but has no
        #: critics, optimizers or replay to learn with.
        self.policy_only = False
        self._rows: list[tuple] = []
        self._task = ""
        self._rng = np.random.default_rng(self.cfg.seed)

    # ----------------------------------------------------------------- building
    def _cond_dim(self) -> int:
        return 0

    def _build(self, obs_dim: int) -> None:
        self.obs_dim = int(obs_dim)
        with torch.random.fork_rng():
            torch.manual_seed(self.cfg.seed)
            self.sac = SAC(self.obs_dim, self._cond_dim(), self.space, self.cfg)
            self._build_extra()

    def _build_extra(self) -> None:
        """Replay storage (and, in PEARL, the context encoder)."""
        self.buffer = ReplayBuffer(self.obs_dim, self.sac.head.act_dim, self.cfg.buffer_size)

    def build(self, obs_dim: int) -> None:
        """Create the networks for a validation set of ``obs_dim`` environments (once)."""
        if self.sac is None:
            self._build(obs_dim)
        elif obs_dim != self.obs_dim:
            raise UTSDError(
                f"teacher {self.name!r} was built for a validation set of "
                f"{self.obs_dim} environments, not {obs_dim}"
            )

    # ----------------------------------------------------------------- acting
    def begin(self, ctx: TeachingContext) -> None:
        super().begin(ctx)
        self.build(len(ctx.validation_set))
        self._task = student_key(ctx)
        self._rows = []

    def _latent(self) -> np.ndarray | None:
        """The conditioning vector z for the next action (none without context)."""
        return None

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        a = self.sac.act(obs, self._latent(), deterministic=not self.training)[0]
        return int(a) if np.ndim(a) == 0 else a

    def observe(self, transition: Transition) -> None:
        feat = self.sac.features(np.asarray(transition.action))[0]
        # Truncation at H is a time limit, not a terminal state: only termination stops the
        # bootstrap.
        self._rows.append(
            (
                np.asarray(transition.obs, np.float32),
                feat,
                float(transition.reward),
                np.asarray(transition.next_obs, np.float32),
                float(transition.terminated),
            )
        )

    def episode_record(self) -> dict[str, Any]:
        """The last episode's transitions, as plain arrays (picklable, for worker processes)."""
        return {"task": self._task, **stack_rows(self._rows, self.sac.head.act_dim, self.obs_dim)}

    def end(self) -> dict[str, float]:
        if self._actor_only:
            return {}
        record = self.episode_record()
        self._remember(record)
        if not self.training:
            return {}
        return self.learn_from([record], remember=False)

    # ----------------------------------------------------------------- learning
    def _remember(self, record: dict[str, Any]) -> None:
        """Keep an episode as context for the same student (PEARL only)."""

    def _store(self, record: dict[str, Any]) -> None:
        self.buffer.add(
            record["obs"], record["act"], record["rew"], record["next_obs"], record["done"]
        )

    def learn_from(self, records: list[dict[str, Any]], remember: bool = True) -> dict[str, float]:
        """Store episodes collected anywhere (this process or workers) and take
        ``updates_per_episode`` gradient steps per episode; return mean losses."""
        if self.sac is None:
            raise UTSDError(f"teacher {self.name!r} has not been built: call begin() first")
        if self.policy_only:
            raise UTSDError(
                f"teacher {self.name!r} was loaded from a policy-only checkpoint (the "
                "networks it acts with, without critics, optimizers or replay): it "
                "can act but not learn; train from a full checkpoint"
            )
        for rec in records:
            if remember:
                self._remember(rec)
            self._store(rec)
        self.episodes_learned += len(records)
        logs: list[dict[str, float]] = []
        for _ in range(self.cfg.updates_per_episode * len(records)):
            logs.append(self._update())
            self.updates += 1
        out = {k: float(np.mean([log[k] for log in logs])) for k in (logs[0] if logs else {})}
        out["updates"] = float(self.updates)
        return out

    def _update(self) -> dict[str, float]:
        batch = to_batch(self.buffer.sample(self.cfg.batch_size, self._rng))
        critic = self.sac.critic_loss(batch, None)
        self.sac.q_opt.zero_grad()
        critic.backward()
        self.sac.q_opt.step()
        logs = self.sac.policy_step(batch["obs"], None)
        self.sac.update_targets()
        return {"critic_loss": critic.item(), **logs}

    # ----------------------------------------------------------------- persistence
    def _modules(self) -> dict[str, torch.nn.Module]:
        return self.sac.modules()

    def _optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return self.sac.optimizers()

    def _acting_modules(self) -> dict[str, torch.nn.Module]:
        """The networks that choose actions (what a policy-only checkpoint keeps)."""
        return {"head.actor": self.sac.head.actor}

    def _context_arrays(self) -> dict[str, np.ndarray]:
        """Per-student context the teacher acts on (PEARL only)."""
        return {}

    def _weights(self, modules: dict[str, torch.nn.Module]) -> dict[str, np.ndarray]:
        """The weights of ``modules`` and the context: what acting with them needs."""
        arrays: dict[str, np.ndarray] = {}
        for name, mod in modules.items():
            arrays.update(module_arrays(mod, name))
        arrays.update(self._context_arrays())
        return arrays

    def _arrays(self, full: bool) -> dict[str, np.ndarray]:
        arrays = self._weights(self._modules())
        if full:
            for name, opt in self._optimizers().items():
                arrays.update(optimizer_arrays(opt, name))
            arrays["log_alpha"] = self.sac.log_alpha.detach().numpy().reshape(1).copy()
            arrays.update(self._buffer_arrays())
        return arrays

    def _buffer_arrays(self) -> dict[str, np.ndarray]:
        return self.buffer.to_arrays("replay")

    def _meta(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "family": self.family.name,
            "obs_dim": self.obs_dim,
            "action_space": str(self.space),
            "config": self.cfg.to_dict(),
            "episodes_learned": self.episodes_learned,
            "updates": self.updates,
        }

    def _restore(
        self,
        arrays: dict[str, np.ndarray],
        meta: dict[str, Any],
        full: bool,
        policy_only: bool = False,
    ) -> None:
        if meta.get("family") != self.family.name or meta.get("action_space") != str(self.space):
            raise UTSDError(
                f"checkpoint is for {meta.get('family')} with actions "
                f"{meta.get('action_space')}, not {self.family.name} with {self.space}"
            )
        try:
            self.cfg = self.config_cls(**{**meta["config"], **self._acting})
            obs_dim = int(meta["obs_dim"])
        except (KeyError, TypeError, ValueError) as exc:
            raise UTSDError(f"checkpoint metadata is incomplete or invalid: {exc}") from None
        self._rng = np.random.default_rng([self.cfg.seed, int(meta.get("updates", 0))])
        self._build(obs_dim)
        modules = self._acting_modules() if policy_only else self._modules()
        for name, mod in modules.items():
            load_module_arrays(mod, arrays, name)
        if full:
            for name, opt in self._optimizers().items():
                load_optimizer_arrays(opt, arrays, name)
            if "log_alpha" not in arrays:
                raise UTSDError("checkpoint lacks log_alpha")
            with torch.no_grad():
                self.sac.log_alpha.copy_(torch.as_tensor(arrays["log_alpha"][0]))
        self._restore_extra(arrays, meta, full)
        self.episodes_learned = int(meta.get("episodes_learned", 0))
        self.updates = int(meta.get("updates", 0))

    def _restore_extra(
        self, arrays: dict[str, np.ndarray], meta: dict[str, Any], full: bool
    ) -> None:
        if full:
            self.buffer = ReplayBuffer.from_arrays(arrays, "replay", self.cfg.buffer_size)

    def save(self, directory: str, policy_only: bool = False) -> None:
        """A full checkpoint (every network, optimizer moments, replay: training resumes from
        it) or, with ``policy_only``, just what acting needs (the actor, PEARL's encoder and
        context): 0.67 of 4.5 MB for the Bit-Flipping meta-teacher, for evaluating or sharing
        a finished teacher."""
        if self.sac is None:
            raise UTSDError(f"teacher {self.name!r} has nothing to save before its first episode")
        if policy_only:
            save_checkpoint(
                directory,
                self._weights(self._acting_modules()),
                {**self._meta(), "policy_only": True},
            )
            return
        if self.policy_only:
            raise UTSDError(
                f"teacher {self.name!r} was loaded from a policy-only checkpoint; "
                "it has no training state for a full checkpoint"
            )
        save_checkpoint(directory, self._arrays(full=True), self._meta())

    def load(self, directory: str) -> None:
        """Restore a full or a policy-only checkpoint (see :meth:`save`)."""
        arrays, meta = load_checkpoint(directory, kind=self.kind)
        policy_only = bool(meta.get("policy_only", False))
        self._restore(arrays, meta, full=not policy_only, policy_only=policy_only)
        self.policy_only = policy_only

    def policy_state(self) -> dict[str, Any]:
        """What a worker process needs to act like this teacher (weights and context)."""
        return {"arrays": self._arrays(full=False), "meta": self._meta()}

    def load_policy_state(self, state: dict[str, Any], seed: int) -> None:
        """Become a pure actor with the weights of :meth:`policy_state` (see module doc);
        ``seed`` gives each worker's episode its own exploration noise."""
        self._restore(state["arrays"], state["meta"], full=False)
        self._rng = np.random.default_rng(seed)
        torch.manual_seed(seed)
        self._actor_only = True

    def extra_summary(self) -> dict[str, Any]:
        return {"teacher_episodes_learned": self.episodes_learned}
