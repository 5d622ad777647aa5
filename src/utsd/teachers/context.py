"""PEARL's context: the encoder Ψ_φ, the posterior q_φ(z|c) and the per-student context buffers.

A context encoder maps every transition c_n = (s, a, r, s′) to a Gaussian factor N(μ_n, σ_n²);
their product is the posterior q_φ(z|c) (:func:`product_of_gaussians`), pulled towards N(0, I)
by a KL term (:func:`kl_to_standard_normal`, the information bottleneck). The teacher keeps,
per student, a recent-context buffer of its last ``context_episodes`` episodes
(:class:`StudentContexts`) — the context c (Rakelly et al. 2019).

Changes from the reference: transitions in the context include s′, and the context fed to the
encoder in training is a random subset of 0..``context_batch`` transitions
(:func:`context_subset`), so the policy is trained on the small contexts it meets early in an
episode with a new student.
"""

from __future__ import annotations

import collections
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from utsd.errors import UTSDError
from utsd.teachers.sac_heads import mlp

VAR_MIN = 1e-7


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


def reparameterized_sample(mu: torch.Tensor, var: torch.Tensor) -> torch.Tensor:
    """z = μ + σ ε, ε ~ N(0, I): a posterior sample the critic loss back-propagates through
    into the encoder (PEARL §4.2)."""
    return mu + var.sqrt() * torch.randn_like(mu)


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


def context_dim(obs_dim: int, act_dim: int) -> int:
    """Width of a context transition [s ‖ a ‖ r ‖ s′]."""
    return 2 * obs_dim + act_dim + 1


def context_rows(record: dict[str, np.ndarray]) -> np.ndarray:
    """Context transitions c_n = [s ‖ a ‖ r ‖ s′] of an episode record."""
    return np.concatenate(
        [record["obs"], record["act"], record["rew"][:, None], record["next_obs"]], axis=1
    ).astype(np.float32)


def context_subset(rows: np.ndarray, max_size: int, rng: np.random.Generator) -> torch.Tensor:
    """A random subset of 0..``max_size`` of the context rows (its size uniform too), the
    context the encoder sees in training."""
    k = int(rng.integers(0, min(len(rows), max_size) + 1))
    return torch.as_tensor(rows[rng.choice(len(rows), size=k, replace=False)])


class StudentContexts(dict):
    """Task → its last ``episodes`` episodes of context rows (a deque per student)."""

    def __init__(self, episodes: int, width: int):
        super().__init__()
        self.episodes, self.width = int(episodes), int(width)

    def remember(self, record: dict) -> None:
        """Keep an episode record as context for its student (an empty one is skipped)."""
        if len(record["rew"]) == 0:
            return
        dq = self.setdefault(record["task"], collections.deque(maxlen=self.episodes))
        dq.append(context_rows(record))

    def rows(self, task: str, current: Sequence[np.ndarray] = ()) -> np.ndarray:
        """The student's recent context rows (followed by ``current`` ones), (0, width) if none."""
        parts = [*self.get(task, ()), *current]
        if not parts:
            return np.zeros((0, self.width), np.float32)
        return np.concatenate(parts, axis=0)

    # ----------------------------------------------------------------- persistence
    def to_arrays(self, tasks: list[str]) -> dict[str, np.ndarray]:
        """``context.{i}``: the rows of ``tasks[i]``, for students with a context."""
        return {f"context.{i}": self.rows(t) for i, t in enumerate(tasks) if self.get(t)}

    def lengths(self, tasks: list[str]) -> list[list[int]]:
        """Rows per kept episode of each task (the metadata that splits ``context.{i}``)."""
        return [[len(e) for e in self.get(t, ())] for t in tasks]

    def restore(
        self, arrays: dict[str, np.ndarray], tasks: list[str], lengths: list[list[int]]
    ) -> None:
        """Inverse of :meth:`to_arrays` and :meth:`lengths`."""
        for i, (task, lens) in enumerate(zip(tasks, lengths)):
            if not lens:
                continue
            rows = arrays.get(f"context.{i}")
            if rows is None or len(rows) != sum(lens):
                raise UTSDError(
                    f"meta-teacher checkpoint: context of {task!r} is missing "
                    "or does not match its metadata"
                )
            dq = self[task] = collections.deque(maxlen=self.episodes)
            for part in np.split(rows, np.cumsum(lens)[:-1]):
                dq.append(part)
