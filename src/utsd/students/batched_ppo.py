"""Population-batched PPO: many PPO students of one architecture trained in lockstep.

Every member is its own PPO student (Schulman et al. 2017, as implemented by stable-baselines3);
the population mechanics (stacked weights, per-member Adam, environments, persistence) are in
``batched_core.py``. Forward and backward passes are one batched matmul per layer for the
whole population, and the backward pass is derived by hand (:func:`ppo_gradients`).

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
import math
from collections.abc import Sequence

import numpy as np
import torch
from gymnasium import spaces

from utsd.domains.base import EnvFamily, PolicyFn
from utsd.errors import UTSDError
from utsd.students.batched_core import BatchedPopulation
from utsd.students.batched_ops import (
    hyper_from_spec,
    mlp_forward,
    orthogonal,
    stacked_mlp_activations,
    stacked_mlp_gradients,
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


# --------------------------------------------------------------------------- pure functions
def gae_advantages(
    rewards: torch.Tensor,
    values: torch.Tensor,
    episode_starts: torch.Tensor,
    last_values: torch.Tensor,
    last_dones: torch.Tensor,
    gamma: float,
    gae_lambda: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """GAE(λ) (Schulman et al. 2016, eq. 16) and λ-returns R = A + V, over time axis 0.

    δ_t = r_t + γ V(s_{t+1}) (1 − done_{t+1}) − V(s_t); A_t = δ_t + γλ (1 − done_{t+1}) A_{t+1}.
    ``episode_starts[t]`` marks that s_t began an episode (the previous step ended one).
    """
    # The recursion runs in numpy on the tensors' memory: numpy's per-call cost on these small
    # arrays is a fraction of torch's, and float32 arithmetic in the same order is the same.
    r, v, s = (np.asarray(t.numpy(), dtype=np.float32) for t in (rewards, values, episode_starts))
    last_v = np.asarray(last_values.numpy(), dtype=np.float32)
    not_done = np.float32(1.0) - np.asarray(last_dones.numpy(), dtype=np.float32)
    g, gl = np.float32(gamma), np.float32(gamma * gae_lambda)
    steps = r.shape[0]
    adv = np.zeros_like(r)
    last_gae = np.zeros_like(last_v)
    for t in reversed(range(steps)):
        if t == steps - 1:
            non_terminal, next_values = not_done, last_v
        else:
            non_terminal, next_values = np.float32(1.0) - s[t + 1], v[t + 1]
        delta = r[t] + g * next_values * non_terminal - v[t]
        last_gae = delta + gl * non_terminal * last_gae
        adv[t] = last_gae
    adv_t = torch.from_numpy(adv)
    return adv_t, adv_t + values


def clipped_surrogate_loss(
    advantages: torch.Tensor, ratio: torch.Tensor, clip_range: float
) -> torch.Tensor:
    """PPO's clipped objective (Schulman et al. 2017, eq. 7), negated and averaged over the
    last axis: −E[min(r A, clip(r, 1 − ε, 1 + ε) A)]."""
    unclipped = advantages * ratio
    clipped = advantages * torch.clamp(ratio, 1.0 - clip_range, 1.0 + clip_range)
    return -torch.min(unclipped, clipped).mean(dim=-1)


def log_softmax(logits: torch.Tensor) -> torch.Tensor:
    """log softmax over the last axis as z − logsumexp(z): ``torch.log_softmax``'s values,
    several times faster on CPU when there are only a few actions."""
    return logits - torch.logsumexp(logits, dim=-1, keepdim=True)


def normalize_advantages(advantages: torch.Tensor) -> torch.Tensor:
    """(A − mean A) / (std A + 1e-8) over the last axis (one minibatch per member), as SB3."""
    return (advantages - advantages.mean(dim=-1, keepdim=True)) / (
        advantages.std(dim=-1, keepdim=True) + 1e-8
    )


# --------------------------------------------------------------------------- networks
def init_member_params(
    obs_dim: int, hidden: Sequence[int], n_actions: int, gen: torch.Generator
) -> list[torch.Tensor]:
    """One member's weights with SB3's ``ActorCriticPolicy`` initialization.

    Layer j is a weight (2, in, out) and a bias (2, 1, out): index 0 is the policy tower, 1 the
    value tower, so both towers run in one batched matmul. The value head has one output; it is
    stored in column 0 of an ``n_actions``-wide head whose other columns stay zero (they never
    get a gradient).
    """
    sizes = [obs_dim, *hidden]
    out: list[torch.Tensor] = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
        w = torch.stack([orthogonal(fan_out, fan_in, math.sqrt(2.0), gen).T for _ in range(2)])
        out += [w.contiguous(), torch.zeros(2, 1, fan_out)]
    head = torch.zeros(2, sizes[-1], n_actions)
    head[0] = orthogonal(n_actions, sizes[-1], 0.01, gen).T
    head[1, :, :1] = orthogonal(1, sizes[-1], 1.0, gen).T
    return out + [head, torch.zeros(2, 1, n_actions)]


def towers_forward(
    x: torch.Tensor, weights: Sequence[torch.Tensor]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Policy logits (K, B, A) and values (K, B) of K members for inputs ``x`` (K, B, in).

    Weights are (K, 2, in, out) and biases (K, 2, 1, out); the two towers of all members are
    one batch of 2K tanh MLPs.
    """
    return stacked_towers_forward(x, stack_towers(weights))


def stack_towers(weights: Sequence[torch.Tensor]) -> list[torch.Tensor]:
    """Views of (K, 2, ...) tower weights as one stack of 2K MLPs, (2K, ...) each."""
    return [w.reshape(2 * w.shape[0], *w.shape[2:]) for w in weights]


def stacked_towers_forward(
    x: torch.Tensor, flat: Sequence[torch.Tensor]
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`towers_forward` on weights already viewed by :func:`stack_towers` (a rollout
    makes those views once, not at every step)."""
    k, b, d = x.shape
    h = x.unsqueeze(1).expand(k, 2, b, d).reshape(2 * k, b, d)
    n = len(flat) // 2
    for j in range(n):
        h = torch.baddbmm(flat[2 * j + 1], h, flat[2 * j])
        if j < n - 1:
            h = torch.tanh_(h)
    h = h.view(k, 2, b, -1)
    return h[:, 0], h[:, 1, :, 0]


def tanh_backward_(grad: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
    """grad · (1 − out²), the gradient through tanh from its output, written into ``grad``."""
    return torch.ops.aten.tanh_backward.grad_input(grad, out, grad_input=grad)


def ppo_gradients(
    x: torch.Tensor,
    actions: torch.Tensor,
    old_log_probs: torch.Tensor,
    advantages: torch.Tensor,
    returns: torch.Tensor,
    weights: Sequence[torch.Tensor],
    clip_range: float,
    ent_coef: float,
    vf_coef: float,
) -> list[torch.Tensor]:
    """Each member's gradient of SB3's PPO loss on its minibatch, derived by hand.

    Member k's loss on its B samples (inputs ``x`` (K, B, in), ``advantages`` already
    normalized) is the one SB3's ``PPO.train`` minimizes:

        L = −(1/B) Σ_i min(r_i A_i, clip(r_i, 1 − ε, 1 + ε) A_i) − c_H (1/B) Σ_i H(π(·|s_i))
            + c_V (1/B) Σ_i (R_i − V(s_i))²,   r_i = exp(log π(a_i|s_i) − log π_old(a_i|s_i)).

    With z_i the logits, p_i = softmax(z_i) and ℓ_i = log p_i:

        g_i = ∂L/∂ log π(a_i|s_i) = −(1/B) A_i r_i · 1[the unclipped term is the minimum, or
              r_i lies within the clip range]   (torch's subgradients of min and clamp),
        ∂L/∂z_i = g_i (e_{a_i} − p_i) + (c_H/B) p_i ⊙ (ℓ_i + H_i),
        ∂L/∂V(s_i) = (2 c_V/B) (V(s_i) − R_i),

    then the chain rule back through both tanh towers (tanh′ = 1 − tanh²), one batched matmul
    per layer and per direction. The same numbers as autograd on the loss (tested), without
    building a graph: a graph's bookkeeping costs about as much as the arithmetic here.
    Returns tensors shaped like ``weights``.
    """
    k, b, d = x.shape
    flat = stack_towers(weights)
    acts = stacked_mlp_activations(
        x.unsqueeze(1).expand(k, 2, b, d).reshape(2 * k, b, d), flat, torch.tanh_
    )
    out = acts[-1].view(k, 2, b, -1)
    logits, values = out[:, 0], out[:, 1, :, 0]
    log_p = log_softmax(logits)
    p = log_p.exp()
    ratio = torch.exp(log_p.gather(-1, actions.unsqueeze(-1)).squeeze(-1) - old_log_probs)
    clipped_ratio = ratio.clamp(1.0 - clip_range, 1.0 + clip_range)
    keep = (advantages * ratio <= advantages * clipped_ratio) | (ratio == clipped_ratio)
    g = advantages * ratio * keep / -b
    dlogits = p * -g.unsqueeze(-1)
    if ent_coef:
        entropy = -(p * log_p).sum(-1, keepdim=True)
        dlogits += (ent_coef / b) * p * (log_p + entropy)
    dlogits.scatter_add_(-1, actions.unsqueeze(-1), g.unsqueeze(-1))
    dz = torch.zeros_like(out)
    dz[:, 0] = dlogits
    dz[:, 1, :, 0] = (2.0 * vf_coef / b) * (values - returns)
    grads = stacked_mlp_gradients(acts, flat, dz.view(2 * k, b, -1), tanh_backward_)
    return [gr.view(w.shape) for gr, w in zip(grads, weights)]


def values_after_rollout(
    last_obs: torch.Tensor,
    truncations: Sequence[tuple[int, np.ndarray, np.ndarray]],
    weights: Sequence[torch.Tensor],
    rewards: torch.Tensor,
    gamma: float,
) -> torch.Tensor:
    """V(s) of each member's last observations (K, E), and SB3's time-limit bootstrap.

    A rollout step t whose env (k, e) ended by truncation adds γ V(terminal observation) to
    ``rewards[t, k, e]`` (in place); ``truncations`` lists (t, truncated (K, E), terminal
    observations (K, E, in)) for the steps that had any. The weights do not change during a
    rollout, so every one of these values comes from one forward pass after it, on each member's
    last observations followed by its own terminal observations (zero-padded per member).
    """
    k, e, d = last_obs.shape
    rows = [np.nonzero(mask) for _, mask, _ in truncations]
    width = 0
    if truncations:
        t_i = torch.as_tensor(
            np.concatenate([np.full(r[0].size, t) for (t, _, _), r in zip(truncations, rows)])
        )
        k_np = np.concatenate([r[0] for r in rows])
        e_i = torch.as_tensor(np.concatenate([r[1] for r in rows]))
        terminal = torch.as_tensor(
            np.concatenate([term[r] for (_, _, term), r in zip(truncations, rows)])
        )
        counts = np.bincount(k_np, minlength=k)
        order = np.argsort(k_np, kind="stable")
        slot = np.empty_like(k_np)
        slot[order] = np.arange(k_np.size) - np.repeat(np.cumsum(counts) - counts, counts)
        width = int(counts.max())
        k_i, slot_i = torch.as_tensor(k_np), torch.as_tensor(e + slot)
    x = torch.zeros(k, e + width, d)
    x[:, :e] = last_obs
    if width:
        x[k_i, slot_i] = terminal
    values = towers_forward(x, weights)[1]
    if width:
        rewards[t_i, k_i, e_i] += gamma * values[k_i, slot_i]
    return values[:, :e]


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
