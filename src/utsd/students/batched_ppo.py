"""Population-batched PPO: many PPO students of one architecture trained in lockstep.

Every member is its own PPO student (Schulman et al. 2017, as implemented by stable-baselines3);
the population mechanics (stacked weights, per-member Adam, environments, persistence) are in
``batched_core.py``, its pure functions in ``ppo_ops.py``. Forward and backward passes are one
batched matmul per layer for the whole population, and the backward pass is derived by hand
(:func:`~utsd.students.ppo_ops.ppo_gradients`).

The algorithm follows SB3's ``PPO`` with an ``MlpPolicy`` step for step, so a member learns like
an SB3 student of the same spec (tested in distribution in tests/students/test_students_batched.py):

- separate policy and value towers with the spec's hidden sizes and tanh, orthogonal
  initialization with gains √2 (hidden), 0.01 (policy head), 1 (value head), zero biases;
- rollouts of ``n_steps`` per env over ``n_envs`` envs; a truncated episode's last reward is
  bootstrapped with γ V(terminal observation); a ``learn(θ, steps)`` call collects
  ⌈steps / (n_steps · n_envs)⌉ rollouts, as ``model.learn(steps, reset_num_timesteps=False)``;
- GAE(λ) advantages (:func:`gae_advantages`), ``n_epochs`` passes over shuffled minibatches,
  per-minibatch advantage normalization, the clipped surrogate (:func:`clipped_surrogate_loss`),
  MSE value loss and entropy bonus, per-member gradient-norm clipping and Adam (ε = 1e-5).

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
from utsd.students.batched_ops import hyper_from_spec, mlp_forward
from utsd.students.ppo_ops import (
    gae_advantages,
    init_member_params,
    log_softmax,
    normalize_advantages,
    ppo_gradients,
    stack_towers,
    stacked_towers_forward,
    values_after_rollout,
)
from utsd.students.spec import StudentSpec


@dataclasses.dataclass(frozen=True)
class PPOHyper:
    """PPO settings; the defaults are stable-baselines3's."""

    n_steps: int = 2048
    batch_size: int = 64
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    normalize_advantage: bool = True

    @classmethod
    def from_spec(cls, spec: StudentSpec) -> PPOHyper:
        return hyper_from_spec(cls, spec, "ppo")


# --------------------------------------------------------------------------- population
def check_ppo_spec(family: EnvFamily, spec: StudentSpec) -> None:
    """Raise :class:`UTSDError` unless :class:`PPOPopulation` can train ``spec`` on ``family``."""
    if not isinstance(family.action_space, spaces.Discrete):
        raise UTSDError("the batched student backend needs a Discrete action space")
    if spec.explore_steps is not None:
        raise UTSDError("student key explore_steps: ppo has no ε-greedy exploration")
    PPOHyper.from_spec(spec)


class PPOPopulation(BatchedPopulation):
    """``len(seeds)`` PPO students of one spec, trained and evaluated together."""

    adam_eps = 1e-5  # SB3's ActorCriticPolicy
    param_groups = 2  # every weight is (member, tower, ...)

    def __init__(self, family: EnvFamily, spec: StudentSpec, seeds: Sequence[int]):
        if spec.algo.lower() != "ppo":
            raise UTSDError(f"PPOPopulation trains ppo students, not {spec.algo!r}")
        check_ppo_spec(family, spec)
        self.hyper = PPOHyper.from_spec(spec)
        super().__init__(family, spec, seeds)
        self._pretrain()

    def _init_member(self, gen: torch.Generator) -> list[torch.Tensor]:
        return init_member_params(self.obs_dim, self.spec.net, self.n_actions, gen)

    # ----------------------------------------------------------------- training
    def _train(self, active: np.ndarray, steps: int) -> None:
        per_rollout = self.hyper.n_steps * self.n_envs
        for _ in range(-(-steps // per_rollout)):
            buf = self._collect(active)
            self._update(active, buf)

    def _collect(self, active: np.ndarray) -> dict[str, torch.Tensor]:
        """One rollout of ``n_steps`` per env for every active member (SB3's
        ``collect_rollouts``)."""
        h = self.hyper
        k, e, steps = active.size, self.n_envs, h.n_steps
        rngs = [self._rngs[i] for i in active]
        obs = torch.as_tensor(self._last_obs[active])
        starts = torch.as_tensor(self._last_starts[active])
        # Inverse-CDF action sampling from each member's own stream keeps members independent.
        uniforms = (
            torch.as_tensor(np.stack([r.random((steps, e)) for r in rngs]), dtype=torch.float32)
            .transpose(0, 1)
            .unsqueeze(-1)
            .unbind(0)
        )
        # Every per-step tensor is fresh, so the buffers are lists stacked once at the end.
        obs_l, act_l, start_l, rew_l, val_l, logp_l = [], [], [], [], [], []
        truncations: list[tuple[int, np.ndarray, np.ndarray]] = []
        with torch.no_grad():
            params = self._member_params(active)
            flat = stack_towers(params)
            for t in range(steps):
                logits, values = stacked_towers_forward(obs, flat)
                log_probs = log_softmax(logits)
                cdf = torch.cumsum(log_probs.exp(), dim=-1)
                actions = torch.clamp((cdf < uniforms[t]).sum(-1), max=self.n_actions - 1)
                res = self._step_envs(active, actions.numpy())
                if res.truncated.any():  # bootstrapped with γ V(terminal obs) after the loop
                    truncations.append((t, res.truncated, res.terminal_obs))
                obs_l.append(obs)
                act_l.append(actions)
                start_l.append(starts)
                rew_l.append(torch.as_tensor(res.rewards))
                val_l.append(values)
                logp_l.append(log_probs)
                obs = torch.as_tensor(res.obs)
                starts = torch.as_tensor(res.dones)
            obs_buf, act_buf = torch.stack(obs_l), torch.stack(act_l)
            start_buf, rew_buf = torch.stack(start_l), torch.stack(rew_l)
            val_buf = torch.stack(val_l)
            logp_buf = torch.stack(logp_l).gather(-1, act_buf.unsqueeze(-1)).squeeze(-1)
            last_values = values_after_rollout(obs, truncations, params, rew_buf, h.gamma)
        self._last_obs[active] = obs.numpy()
        self._last_starts[active] = starts.numpy()
        self.steps[active] += steps * e
        adv, returns = gae_advantages(
            rew_buf, val_buf, start_buf, last_values, starts, h.gamma, h.gae_lambda
        )

        def flat(x: torch.Tensor) -> torch.Tensor:  # (T, K, E, ...) -> (K, T·E, ...) as SB3
            return x.transpose(0, 1).transpose(1, 2).reshape(k, steps * e, *x.shape[3:])

        return {
            "obs": flat(obs_buf),
            "actions": flat(act_buf),
            "log_probs": flat(logp_buf),
            "advantages": flat(adv),
            "returns": flat(returns),
        }

    def _update(self, active: np.ndarray, buf: dict[str, torch.Tensor]) -> None:
        """``n_epochs`` passes of minibatch PPO updates (SB3's ``PPO.train``), with the
        gradients of :func:`ppo_gradients`."""
        h = self.hyper
        k = active.size
        n = buf["obs"].shape[1]
        d = self.obs_dim
        rows = torch.arange(k).unsqueeze(1)
        idx_t = torch.as_tensor(active)
        full = k == self.size
        # Every per-sample field side by side, so an epoch's shuffle is one gather.
        packed = torch.cat(
            [
                buf["obs"],
                torch.stack(
                    [buf["advantages"], buf["returns"], buf["log_probs"], buf["actions"].float()],
                    dim=-1,
                ),
            ],
            dim=-1,
        )
        with torch.no_grad():
            for _ in range(h.n_epochs):
                perms = torch.as_tensor(np.stack([self._rngs[i].permutation(n) for i in active]))
                shuffled = packed[rows, perms]
                for start in range(0, n, h.batch_size):
                    mb = shuffled[:, start : start + h.batch_size]
                    adv = mb[..., d]
                    if h.normalize_advantage and mb.shape[1] > 1:
                        adv = normalize_advantages(adv)
                    grads = ppo_gradients(
                        mb[..., :d],
                        mb[..., d + 3].long(),
                        mb[..., d + 2],
                        adv,
                        mb[..., d + 1],
                        self._member_params(active),
                        h.clip_range,
                        h.ent_coef,
                        h.vf_coef,
                    )
                    self.apply_gradients(idx_t, full, h.max_grad_norm, self.flat_gradients(grads))

    # ----------------------------------------------------------------- acting
    def _tower(self, i: int, tower: int) -> PolicyFn:
        """Member i's policy (0) or value (1) tower as a batched function obs -> outputs."""
        weights = [p[i, tower].detach() for p in self.params]

        def forward(obs: np.ndarray) -> torch.Tensor:
            x = torch.as_tensor(np.asarray(obs, dtype=np.float32)).reshape(-1, self.obs_dim)
            return mlp_forward(x, weights, torch.tanh)

        return forward

    def policy(self, i: int) -> PolicyFn:
        """Member i's greedy policy (argmax of the logits) as a batched function."""
        logits = self._tower(i, 0)

        def act(obs: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return logits(obs).argmax(-1).numpy()

        return act

    def value_fn(self, i: int):
        """Member i's V(s) as a batched function."""
        head = self._tower(i, 1)

        def value(obs: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return head(obs)[:, 0].numpy()

        return value
