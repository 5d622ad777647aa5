"""The single-task teacher: SAC over the teacher MDP, one replay buffer for every student.

This is the ablation the paper implies for its meta-teacher: the same SAC learner
(``sac_heads.SAC``) as PEARL (``pearl.py``) without the latent context, so it cannot tell
students apart except through Enc(π). The episode records, the training protocol of ``utsd
train-teacher`` and the checkpoints are the SAC teachers' shared plumbing (``sac_teacher.py``).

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
from utsd.teachers.base import LearningTeacher, TeachingContext, Transition
from utsd.teachers.replay import ReplayBuffer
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


class SingleTaskTeacher(SACCheckpoints, LearningTeacher):
    """SAC teacher without latent context (discrete head for Discrete θ actions, tanh-Gaussian
    head for Box)."""

    name = "single-task"
    kind = "single-task"
    trainable = True
    policy_checkpoints = True

    def __init__(self, family: EnvFamily, **options: Any):
        self.family = family
        self.cfg = SACConfig(**options)
        self.space = family.teacher_action_space
        self.training = False
        self.obs_dim: int | None = None
        self.sac: SAC | None = None
        self.buffer: ReplayBuffer | None = None
        self.episodes_learned = 0
        self.updates = 0
        self._actor_only = False
        #: Loaded from a policy-only checkpoint: it acts but has no critics, optimizers or
        #: replay to learn with.
        self.policy_only = False
        self._rows: list[tuple] = []
        self._task = ""
        self._rng = np.random.default_rng(self.cfg.seed)

    def _build(self, obs_dim: int) -> None:
        self.obs_dim = int(obs_dim)
        with torch.random.fork_rng():
            torch.manual_seed(self.cfg.seed)
            self.sac = SAC(self.obs_dim, 0, self.space, self.cfg)
        self.buffer = ReplayBuffer(self.obs_dim, self.sac.head.act_dim, self.cfg.buffer_size)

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

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        return as_action(self.sac.act(obs, None, deterministic=not self.training)[0])

    def observe(self, transition: Transition) -> None:
        feat = self.sac.features(np.asarray(transition.action))[0]
        self._rows.append(transition_row(transition, feat))

    def episode_record(self) -> dict[str, Any]:
        """The last episode's transitions, as plain arrays (picklable, for worker processes)."""
        return {"task": self._task, **stack_rows(self._rows, self.sac.head.act_dim, self.obs_dim)}

    def end(self) -> dict[str, float]:
        if self._actor_only or not self.training:
            return {}
        return self.learn_from([self.episode_record()])

    # ----------------------------------------------------------------- learning
    def learn_from(self, records: list[dict[str, Any]]) -> dict[str, float]:
        """Store episodes collected anywhere (this process or workers) and take
        ``updates_per_episode`` gradient steps per episode; return mean losses."""
        check_can_learn(self.name, self.sac is not None, self.policy_only)
        for rec in records:
            self.buffer.add(rec["obs"], rec["act"], rec["rew"], rec["next_obs"], rec["done"])
        self.episodes_learned += len(records)
        logs = []
        for _ in range(self.cfg.updates_per_episode * len(records)):
            batch = to_batch(self.buffer.sample(self.cfg.batch_size, self._rng))
            logs.append(self.sac.update(batch, None))
            self.updates += 1
        # the sampling stream after an update is a function of (seed, updates), as after a
        # load: a resumed training samples exactly what the uninterrupted one sampled
        self._rng = np.random.default_rng([self.cfg.seed, self.updates])
        return mean_logs(logs, self.updates)

    # ----------------------------------------------------------------- persistence
    def _parts(self) -> SACParts:
        return SACParts(
            modules=self.sac.modules(),
            acting={"head.actor": self.sac.head.actor},
            optimizers=self.sac.optimizers(),
            log_alpha=self.sac.log_alpha,
            replay=lambda: self.buffer.to_arrays("replay"),
        )

    def _meta(self) -> dict[str, Any]:
        return sac_meta(self)

    def _restore(self, arrays: dict[str, np.ndarray], meta: dict[str, Any], mode: str) -> None:
        self.cfg, obs_dim = read_meta(meta, self.family, SACConfig, {})
        self._rng = np.random.default_rng([self.cfg.seed, int(meta.get("updates", 0))])
        self._build(obs_dim)
        self._parts().load(arrays, mode)
        if mode == FULL:
            self.buffer = ReplayBuffer.from_arrays(arrays, "replay", self.cfg.buffer_size)
        self.episodes_learned = int(meta.get("episodes_learned", 0))
        self.updates = int(meta.get("updates", 0))
