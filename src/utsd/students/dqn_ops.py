"""The pure functions of the population-batched DQN (``batched_dqn.py``): TD targets, the
Huber loss and its hand-derived gradient, ε's schedule, the Q-network's forward pass and
initialization, and the per-member replay buffer.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from utsd.students.batched_ops import (
    StepBuffers,
    fan_in_uniform,
    stacked_mlp_activations,
    stacked_mlp_gradients,
)


def dqn_targets(
    rewards: torch.Tensor, dones: torch.Tensor, next_q_target: torch.Tensor, gamma: float
) -> torch.Tensor:
    """The one-step TD target y = r + γ (1 − done) max_a′ Q_target(s′, a′) (Mnih et al. 2015,
    Alg. 1); ``next_q_target`` has the actions on its last axis."""
    return rewards + gamma * (1.0 - dones) * next_q_target.max(dim=-1).values


def huber_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Smooth-L1 (Huber, δ = 1) loss averaged over the last axis: 0.5 x² if |x| < 1 else
    |x| − 0.5, x = pred − target (``F.smooth_l1_loss``, as SB3's DQN)."""
    x = (pred - target).abs()
    return torch.where(x < 1.0, 0.5 * x * x, x - 0.5).mean(dim=-1)


def linear_epsilon(progress: float, start: float, end: float, fraction: float) -> float:
    """ε after ``progress`` ∈ [0, 1] of the schedule: linear from ``start`` to ``end`` over the
    first ``fraction`` of it, then ``end`` (SB3's ``get_linear_fn``)."""
    if fraction <= 0 or progress >= fraction:
        return end
    return start + progress / fraction * (end - start)


def init_q_params(
    obs_dim: int, hidden: Sequence[int], n_actions: int, gen: torch.Generator
) -> list[torch.Tensor]:
    """One Q-network's weights (in, out) and biases (1, out), ``nn.Linear`` initialization."""
    sizes = [obs_dim, *hidden, n_actions]
    out: list[torch.Tensor] = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
        # nn.Linear draws the (out, in) weight first, then the bias.
        out.append(fan_in_uniform(fan_in, (fan_out, fan_in), gen).T.contiguous())
        out.append(fan_in_uniform(fan_in, (1, fan_out), gen))
    return out


def q_forward(x: torch.Tensor, weights: Sequence[torch.Tensor]) -> torch.Tensor:
    """Q-values (K, B, A) of K members' ReLU MLPs for inputs ``x`` (K, B, in); weights are
    (K, in, out) and biases (K, 1, out)."""
    h = x
    n = len(weights) // 2
    for j in range(n):
        h = torch.baddbmm(weights[2 * j + 1], h, weights[2 * j])
        if j < n - 1:
            h = torch.relu(h)
    return h


def dqn_gradients(
    x: torch.Tensor,
    actions: torch.Tensor,
    targets: torch.Tensor,
    weights: Sequence[torch.Tensor],
    acts: Sequence[torch.Tensor] | None = None,
    buffers: StepBuffers | None = None,
) -> list[torch.Tensor]:
    """Each member's gradient of SB3's DQN loss on its minibatch, derived by hand.

    Member k's loss on its B samples is the Huber loss (δ = 1) L = (1/B) Σ_i huber(Q(s_i, a_i)
    − y_i) (:func:`huber_loss`), so ∂L/∂Q(s_i, a_i) = clip(Q(s_i, a_i) − y_i, −1, 1) / B and
    every other Q-value gets 0; then the chain rule back through the ReLU MLP (relu′ = 1 where
    the unit is active), one batched matmul per layer and direction. The same numbers as
    autograd on the loss (tested), without building a graph. Returns tensors shaped like
    ``weights``. ``acts``: the forward pass's activations
    (:func:`~utsd.students.batched_core.stacked_mlp_activations` of ``x``) where the caller
    already has them. ``buffers``: where to write the gradients
    (:class:`~utsd.students.batched_ops.StepBuffers`).
    """
    if acts is None:
        acts = stacked_mlp_activations(x, weights, torch.relu_)
    q = acts[-1]
    q_taken = q.gather(-1, actions.unsqueeze(-1))
    dq = torch.zeros_like(q).scatter_(
        -1, actions.unsqueeze(-1), (q_taken - targets.unsqueeze(-1)).clamp(-1.0, 1.0) / x.shape[1]
    )
    return stacked_mlp_gradients(acts, weights, dq, relu_backward, buffers)


def relu_backward(grad: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
    """∂L/∂(pre-activation) of a ReLU from ∂L/∂(output) and its output: grad · 1[out > 0],
    written into ``grad``."""
    return torch.ops.aten.threshold_backward.grad_input(grad, out, 0.0, grad_input=grad)


# --------------------------------------------------------------------------- replay
class PopulationReplay:
    """One replay buffer per member, stored as one stacked tensor that grows by doubling up to
    ``capacity`` transitions per member (a ring buffer once full).

    A transition is one row [s, s′, a, r, done] (actions as exact small floats), so adding and
    sampling are one indexing operation each for the whole population.

    Rows are allocated with ``torch.empty``, never zeroed: a sample only reads a member's first
    ``count`` rows, which have all been written, and an unwritten row's pages are not committed
    until it is written. Zeroing a grown buffer wrote every page of it while the old one was
    still held, so a population's peak was old + new in full (``benchmarks/replay_memory.py``).
    """

    #: How row storage is allocated (``benchmarks/replay_memory.py`` swaps in ``torch.zeros``).
    allocate = staticmethod(torch.empty)

    def __init__(self, size: int, obs_dim: int, capacity: int):
        self.capacity = int(capacity)
        self.obs_dim = obs_dim
        self.width = 2 * obs_dim + 3
        self.pos = np.zeros(size, dtype=np.int64)
        self.count = np.zeros(size, dtype=np.int64)
        self.data = self.allocate(size, min(self.capacity, 1024), self.width)

    @property
    def rows(self) -> int:
        return self.data.shape[1]

    def _grow(self, needed: int) -> None:
        rows = self.rows
        if needed <= rows or rows >= self.capacity:
            return
        grown = self.allocate(
            self.data.shape[0], min(self.capacity, max(needed, 2 * rows)), self.width
        )
        grown[:, :rows] = self.data
        self.data = grown

    def add(self, members: np.ndarray, obs, next_obs, actions, rewards, dones) -> None:
        """Add E transitions for each of ``members`` (arrays or tensors shaped (k, E, ...))."""
        e = obs.shape[1]
        self._grow(int(self.count[members].max()) + e)
        rows = self.rows
        # The rows are built in numpy (a few small arrays: numpy's per-call cost is a fraction
        # of torch's) and written with one indexing operation.
        row = np.concatenate(
            [
                np.asarray(obs, dtype=np.float32),
                np.asarray(next_obs, dtype=np.float32),
                np.asarray(actions, dtype=np.float32)[..., None],
                np.asarray(rewards, dtype=np.float32)[..., None],
                np.asarray(dones, dtype=np.float32)[..., None],
            ],
            axis=-1,
        )
        slots = (self.pos[members, None] + np.arange(e)) % rows + members[:, None] * rows
        self.data.view(-1, self.width)[torch.as_tensor(slots.reshape(-1))] = torch.as_tensor(
            row.reshape(-1, self.width)
        )
        self.count[members] = np.minimum(self.count[members] + e, self.capacity)
        if rows < self.capacity:  # not yet a ring: the next free slot is the count
            self.pos[members] = self.count[members]
        else:
            self.pos[members] = (self.pos[members] + e) % rows

    def sample(self, members: np.ndarray, uniforms, out: torch.Tensor | None = None):
        """(s, a, r, s′, done) of each member, uniformly from its own buffer: index
        ⌊u · count⌋ for the member's uniforms ``u`` ∈ [0, 1) (rows of ``uniforms``, (k, B),
        an array or a tensor). ``out``: a (k · B, width) buffer to gather the rows into; the
        returned tensors are then views of it, valid until the next sample into it."""
        u = np.asarray(uniforms, dtype=np.float64)
        idx = (u * self.count[members][:, None]).astype(np.int64)
        # rows of the flattened (member · slot) buffer: one contiguous copy per transition
        flat = torch.as_tensor((idx + (members * self.rows)[:, None]).reshape(-1))
        rows = self.data.view(-1, self.width)
        gathered = (
            rows.index_select(0, flat)
            if out is None
            else torch.index_select(rows, 0, flat, out=out)
        )
        batch = gathered.view(*idx.shape, self.width)
        d = self.obs_dim
        return (
            batch[..., :d],
            batch[..., 2 * d].long(),
            batch[..., 2 * d + 1],
            batch[..., d : 2 * d],
            batch[..., 2 * d + 2],
        )
