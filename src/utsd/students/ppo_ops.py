"""The pure functions of the population-batched PPO (``batched_ppo.py``): GAE, the clipped
surrogate, both towers' forward pass and the hand-derived gradient of SB3's PPO loss, the value
bootstrap after a rollout. Tensors carry a leading member axis; nothing here holds state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch

from utsd.students.batched_ops import (
    orthogonal,
    stacked_mlp_activations,
    stacked_mlp_gradients,
)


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
