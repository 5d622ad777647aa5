"""Population-batched DQN: many DQN students of one architecture trained in lockstep.

Every member is its own DQN student (Mnih et al. 2015, as implemented by stable-baselines3);
the population mechanics (stacked weights, per-member Adam, environments, persistence) are in
``batched_core.py``, its pure functions and replay buffer in ``dqn_ops.py``. Each env step of
the population is one batched Q forward for acting and, once learning has started, one batched
gradient step for every member: the same number of torch calls as one SB3 student, for the
whole population.

The algorithm follows SB3's ``DQN`` with an ``MlpPolicy`` step for step:

- a ReLU MLP Q-network with the spec's hidden sizes and ``nn.Linear``'s default initialization,
  and a target network that starts as its copy and is overwritten every
  ``max(target_update_interval // n_envs, 1)`` env steps (τ = 1; soft updates for τ < 1);
- ε-greedy acting with one coin per member and step (SB3 draws one coin per vectorized step),
  uniformly random actions before ``learning_starts``; ε from the spec's ``explore_steps``
  schedule over the student's whole life, or SB3's per-``learn`` schedule
  (``exploration_fraction``) without it;
- a replay buffer per member that marks time-limit truncations as non-terminal and stores the
  terminal observation as s′; ``gradient_steps`` updates after every ``train_freq`` env steps
  once more than ``learning_starts`` steps were taken;
- the Huber loss of Q(s, a) against r + γ (1 − done) max_a′ Q_target(s′, a′)
  (:func:`dqn_targets`, :func:`huber_loss`), its gradient derived by hand
  (:func:`dqn_gradients`), per-member gradient-norm clipping and Adam (ε = 1e-8).

Only Discrete action spaces are supported.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import torch
from gymnasium import spaces

from utsd.domains.base import EnvFamily, PolicyFn
from utsd.errors import UTSDError
from utsd.students.batched_core import BatchedPopulation
from utsd.students.batched_ops import (
    StepBuffers,
    buffer_views,
    hyper_from_spec,
    mlp_forward,
    stacked_mlp_activations,
)
from utsd.students.dqn_ops import (
    PopulationReplay,
    dqn_gradients,
    dqn_targets,
    init_q_params,
    q_forward,
)
from utsd.students.spec import StudentSpec


@dataclasses.dataclass(frozen=True)
class DQNHyper:
    """DQN settings; the defaults are stable-baselines3's."""

    buffer_size: int = 1_000_000
    learning_starts: int = 100
    batch_size: int = 32
    tau: float = 1.0
    gamma: float = 0.99
    train_freq: int = 4
    gradient_steps: int = 1
    target_update_interval: int = 10_000
    exploration_fraction: float = 0.1
    exploration_initial_eps: float = 1.0
    exploration_final_eps: float = 0.05
    max_grad_norm: float = 10.0

    @classmethod
    def from_spec(cls, spec: StudentSpec) -> DQNHyper:
        hyper = hyper_from_spec(cls, spec, "dqn")
        for key in (
            "buffer_size",
            "batch_size",
            "train_freq",
            "gradient_steps",
            "target_update_interval",
        ):
            if getattr(hyper, key) < 1:
                raise UTSDError(
                    f"student key {key}={getattr(hyper, key)!r} must be ≥ 1 for the "
                    "batched dqn backend"
                )
        return hyper


# --------------------------------------------------------------------------- population
def check_dqn_spec(family: EnvFamily, spec: StudentSpec) -> None:
    """Raise :class:`UTSDError` unless :class:`DQNPopulation` can train ``spec`` on ``family``."""
    if not isinstance(family.action_space, spaces.Discrete):
        raise UTSDError("the batched student backend needs a Discrete action space")
    DQNHyper.from_spec(spec)


class DQNPopulation(BatchedPopulation):
    """``len(seeds)`` DQN students of one spec, trained and evaluated together."""

    adam_eps = 1e-8  # SB3's DQNPolicy uses torch's default Adam

    def __init__(self, family: EnvFamily, spec: StudentSpec, seeds: Sequence[int]):
        if spec.algo.lower() != "dqn":
            raise UTSDError(f"DQNPopulation trains dqn students, not {spec.algo!r}")
        check_dqn_spec(family, spec)
        self.hyper = DQNHyper.from_spec(spec)
        super().__init__(family, spec, seeds)
        self._pair_with_target()
        capacity = max(1, self.hyper.buffer_size // self.n_envs) * self.n_envs
        self.replay = PopulationReplay(self.size, self.obs_dim, capacity)
        self.env_calls = np.zeros(self.size, dtype=np.int64)  # SB3's _n_calls
        self.epsilon = np.full(self.size, self.hyper.exploration_initial_eps)
        self._buffers: StepBuffers | None = None
        self._pretrain()

    def _init_member(self, gen: torch.Generator) -> list[torch.Tensor]:
        return init_q_params(self.obs_dim, self.spec.net, self.n_actions, gen)

    def _pair_with_target(self) -> None:
        """Target networks (copies of the weights) in one buffer with the weights: rows 0..K−1
        are the members' Q-networks (``params``), rows K..2K−1 their targets (``target``), and
        ``_joint`` views both as one stack of 2K MLPs, so a training step computes Q(s) and
        Q_target(s′) in one batched forward pass."""
        shapes = [tuple(p.shape) for p in self.params]
        joint = torch.stack([self._flat, self._flat.clone()])  # (2, K, 1, P)
        self._flat = joint[0]
        self.params = buffer_views(self._flat, shapes)
        self.target = buffer_views(joint[1], shapes)
        self._joint = buffer_views(
            joint.view(2 * self.size, *self._flat.shape[1:]),
            [(2 * self.size, *sh[1:]) for sh in shapes],
        )

    # ----------------------------------------------------------------- training
    def _epsilon(self, members: np.ndarray, start_steps: np.ndarray, steps: int) -> np.ndarray:
        """ε of ``members`` after their latest step (SB3 updates it in ``_on_step``): the
        vectorized :func:`linear_epsilon`."""
        h = self.hyper
        if self.spec.explore_steps is not None:
            progress = np.minimum(1.0, self.steps[members] / self.spec.explore_steps)
            fraction = 1.0
        else:  # SB3: progress of the current learn call, (num_timesteps − start) / total
            progress = (self.steps[members] - start_steps) / max(steps, 1)
            fraction = h.exploration_fraction
        if fraction <= 0:
            return np.full(len(members), h.exploration_final_eps)
        ramp = h.exploration_initial_eps + progress / fraction * (
            h.exploration_final_eps - h.exploration_initial_eps
        )
        return np.where(progress >= fraction, h.exploration_final_eps, ramp)

    #: Env steps whose random numbers are drawn at once, per member.
    CHUNK = 1024

    def _train(self, active: np.ndarray, steps: int) -> None:
        h = self.hyper
        e = self.n_envs
        rngs = [self._rngs[i] for i in active]
        start_steps = self.steps[active].copy()
        target_every = max(h.target_update_interval // e, 1)
        obs = self._last_obs[active]
        total = -(-steps // e)
        for chunk_start in range(0, total, self.CHUNK):
            n = min(self.CHUNK, total - chunk_start)
            # Each member's random numbers come from its own stream, drawn a chunk at a time:
            # the exploration coin, random actions, and replay sampling uniforms.
            coins = np.stack([r.random(n) for r in rngs], axis=1)  # (n, k)
            random_actions = np.stack(
                [r.integers(0, self.n_actions, (n, e)) for r in rngs], axis=1
            )  # (n, k, E)
            sample_u = np.stack(
                [r.random((n, h.gradient_steps, h.batch_size)) for r in rngs], axis=2
            )  # (n, G, k, B)
            for t in range(n):
                obs = self._env_step(
                    active,
                    obs,
                    coins[t],
                    random_actions[t],
                    sample_u[t],
                    start_steps,
                    steps,
                    target_every,
                )
        self._last_obs[active] = obs

    def _env_step(
        self, active, obs, coins, random_actions, sample_u, start_steps, steps, target_every
    ) -> np.ndarray:
        """One env step of every active member, then its target update and training."""
        h = self.hyper
        e = self.n_envs
        # ---- act: ε-greedy, uniformly random before learning starts (one coin per member)
        with torch.no_grad():
            greedy = q_forward(torch.as_tensor(obs), self._member_params(active)).argmax(-1)
        explore = (self.steps[active] < h.learning_starts) | (coins < self.epsilon[active])
        actions = np.where(explore[:, None], random_actions, greedy.numpy())
        res = self._step_envs(active, actions)
        # ---- store: s' of a finished episode is its terminal observation; time-limit
        # truncations are not terminal for the TD target
        td_done = res.dones * ~res.truncated
        self.replay.add(active, obs, res.terminal_obs, actions, res.rewards, td_done)
        self.steps[active] += e
        self.env_calls[active] += 1
        # ---- SB3's _on_step: target update, then the exploration rate
        self.epsilon[active] = self._epsilon(active, start_steps, steps)
        due = active[self.env_calls[active] % target_every == 0]
        if due.size:
            self._update_target(torch.as_tensor(due), due.size == self.size)
        # ---- train
        learn = (self.steps[active] > h.learning_starts) & (
            self.env_calls[active] % h.train_freq == 0
        )
        if learn.any():
            every = learn.all()
            learners = active if every else active[learn]
            rows = self._sample_rows() if learners.size == self.size else None
            for g in range(h.gradient_steps):
                u = sample_u[g] if every else sample_u[g][learn]
                self._gradient_step(learners, self.replay.sample(learners, u, rows))
        return res.obs

    def _update_target(self, idx: torch.Tensor, full: bool) -> None:
        tau = self.hyper.tau
        with torch.no_grad():
            for tgt, p in zip(self.target, self.params):
                src = p.detach() if full else p.detach()[idx]
                if tau >= 1.0:
                    new = src.clone()
                else:
                    new = (tgt if full else tgt[idx]) * (1.0 - tau) + src * tau
                if full:
                    tgt.copy_(new)
                else:
                    tgt[idx] = new

    def _gradient_step(self, learners: np.ndarray, batch=None) -> None:
        """One DQN update of the ``learners`` on ``batch`` (obs, actions, rewards, next obs,
        dones; (k, B, ...) each), by default a fresh sample of their replay buffers."""
        h = self.hyper
        full = learners.size == self.size
        if batch is None:
            u = np.stack([self._rngs[i].random(h.batch_size) for i in learners])
            batch = self.replay.sample(learners, u, self._sample_rows() if full else None)
        obs, actions, rewards, next_obs, dones = batch
        idx = torch.as_tensor(learners)
        with torch.no_grad():
            if full:  # Q(s) and Q_target(s′) in one pass over the joint stack
                k, buf = self.size, self._step_buffers()
                x = torch.cat([obs, next_obs], out=None if buf is None else buf.inputs)
                acts = stacked_mlp_activations(
                    x, self._joint, torch.relu_, None if buf is None else buf.acts
                )
                y = dqn_targets(rewards, dones, acts[-1][k:], h.gamma)
                grads = dqn_gradients(obs, actions, y, self.params, [a[:k] for a in acts], buf)
                flat = self.flat_gradients(grads, None if buf is None else buf.flat)
                self.apply_gradients(
                    idx, full, h.max_grad_norm, flat, None if buf is None else buf.clip
                )
                return
            target_w = [t[idx] for t in self.target]
            y = dqn_targets(rewards, dones, q_forward(next_obs, target_w), h.gamma)
            grads = dqn_gradients(obs, actions, y, self._member_params(learners))
            self.apply_gradients(idx, full, h.max_grad_norm, self.flat_gradients(grads))

    #: Whether a gradient step of the whole population writes into buffers made once
    #: (:class:`~utsd.students.batched_ops.StepBuffers`) rather than fresh tensors: the same
    #: numbers, but flat memory (``benchmarks/batched_dqn_memory.py`` measures both).
    reuse_buffers = True

    def _step_buffers(self) -> StepBuffers | None:
        """The whole population's gradient-step buffers, made on first use."""
        if self._buffers is None and self.reuse_buffers:
            sizes = [self.obs_dim, *self.spec.net, self.n_actions]
            self._buffers = StepBuffers.for_mlp(
                sizes,
                self.size,
                self.hyper.batch_size,
                self._flat.shape,
                forward_stacks=2,
                row_width=self.replay.width,
            )
        return self._buffers

    def _sample_rows(self) -> torch.Tensor | None:
        """The buffer one replay sample of the whole population is gathered into."""
        buf = self._step_buffers()
        return None if buf is None else buf.rows

    # ----------------------------------------------------------------- acting
    def _q(self, i: int):
        weights = [p[i].detach() for p in self.params]

        def forward(obs: np.ndarray) -> torch.Tensor:
            x = torch.as_tensor(np.asarray(obs, dtype=np.float32)).reshape(-1, self.obs_dim)
            return mlp_forward(x, weights, torch.relu)

        return forward

    def policy(self, i: int) -> PolicyFn:
        """Member i's greedy policy (argmax Q) as a batched function."""
        q = self._q(i)

        def act(obs: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return q(obs).argmax(-1).numpy()

        return act

    def value_fn(self, i: int):
        """Member i's max_a Q(s, a) as a batched function."""
        q = self._q(i)

        def value(obs: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return q(obs).max(-1).values.numpy()

        return value

    # ----------------------------------------------------------------- persistence
    def _extra_state(self, i: int):
        tensors = {f"target.{j}": t[i] for j, t in enumerate(self.target)}
        return tensors, {"env_calls": int(self.env_calls[i]), "epsilon": float(self.epsilon[i])}

    def _load_extra_state(self, i: int, tensors, meta) -> None:
        for j, t in enumerate(self.target):
            t[i] = tensors[f"target.{j}"]
        self.env_calls[i] = int(meta["env_calls"])
        self.epsilon[i] = float(meta["epsilon"])
