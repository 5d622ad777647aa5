"""The student simulator's model: a probabilistic ensemble over teacher-MDP transitions.

Given the student's validation scores Enc(π_{t−1}) before a step, the θ it trains on, the step
index and its spec, the model gives a distribution of the scores after the step: the K
validation scores and, where the data measured them, the T test scores. An extra "initial"
input row (no θ, flag set) gives the scores of a fresh student of a spec, Enc(π_0).

It is a PETS-style probabilistic ensemble (Chua et al., 2018): ``members`` MLPs, each trained on
its own bootstrap resample of the transitions, each with a bounded head per score:

- ``logit-normal``: logit(s) ~ N(μ, σ²), s clipped to [δ, 1 − δ] before the logit
  (δ = :data:`DELTA`); σ is soft-clamped to [e^−5, e^1];
- ``beta``: s ~ Beta(α, β), α, β = softplus(·) + 10⁻³, on the same clipped s.

Both are trained by the negative log-likelihood of the observed scores (missing test scores
masked out), with early stopping on held-out sequences. A simulated student draws one member
for its whole sequence (the model's epistemic uncertainty, as PETS's trajectory sampling) and
fresh noise from that member's head at every step (the aleatoric part). The heads are
independent per score given the inputs; the member draw and the shared inputs are what make a
student's scores move together.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import torch
from torch import nn

from utsd.errors import UTSDError

#: Scores are clipped to [DELTA, 1 − DELTA] before a head sees them.
DELTA = 0.005
HEADS = ("logit-normal", "beta")
LOG_STD_MIN, LOG_STD_MAX = -5.0, 1.0


@dataclasses.dataclass(frozen=True)
class ModelConfig:
    """The ensemble's shape and training settings."""

    head: str = "logit-normal"
    members: int = 5
    hidden: tuple[int, ...] = (128, 128)
    epochs: int = 300
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 1e-4
    patience: int = 30
    holdout: float = 0.15
    #: logit-normal only: μ of each validation score is logit(score before) + the network's
    #: output (the network learns the change; "no change" is its zero).
    residual: bool = False

    def __post_init__(self) -> None:
        if self.head not in HEADS:
            raise UTSDError(f"unknown simulator head {self.head!r}; choose one of: {HEADS}")
        if not isinstance(self.members, int) or self.members < 1:
            raise UTSDError(f"members={self.members!r} must be a positive integer")
        if not 0.0 < self.holdout < 0.5:
            raise UTSDError(f"holdout={self.holdout!r} must lie in (0, 0.5)")
        if self.residual and self.head != "logit-normal":
            raise UTSDError("residual=True needs the logit-normal head")


def clip_scores(s: np.ndarray | torch.Tensor):
    """Scores clipped to [δ, 1 − δ], where both heads are defined."""
    if isinstance(s, torch.Tensor):
        return s.clamp(DELTA, 1.0 - DELTA)
    return np.clip(s, DELTA, 1.0 - DELTA)


def logit(s):
    s = clip_scores(s)
    if isinstance(s, torch.Tensor):
        return torch.log(s) - torch.log1p(-s)
    return np.log(s) - np.log1p(-s)


class EnsembleLinear(nn.Module):
    """``members`` independent linear layers applied as one batched matmul."""

    def __init__(self, members: int, n_in: int, n_out: int, gen: torch.Generator):
        super().__init__()
        bound = 1.0 / math.sqrt(n_in)
        self.weight = nn.Parameter(
            (torch.rand(members, n_in, n_out, generator=gen) * 2 - 1) * bound
        )
        self.bias = nn.Parameter((torch.rand(members, 1, n_out, generator=gen) * 2 - 1) * bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (M, N, in) -> (M, N, out)
        return torch.baddbmm(self.bias, x, self.weight)


class Ensemble(nn.Module):
    """The ensemble's networks: (M, N, inputs) -> two (M, N, outputs) head parameters."""

    def __init__(self, n_in: int, n_out: int, config: ModelConfig, seed: int):
        super().__init__()
        gen = torch.Generator().manual_seed(int(seed))
        sizes = (n_in, *config.hidden)
        self.layers = nn.ModuleList(
            EnsembleLinear(config.members, a, b, gen) for a, b in zip(sizes[:-1], sizes[1:])
        )
        self.out = EnsembleLinear(config.members, sizes[-1], 2 * n_out, gen)
        self.n_out = n_out

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        for layer in self.layers:
            x = torch.nn.functional.silu(layer(x))
        a, b = self.out(x).split(self.n_out, dim=-1)
        return a, b


def head_params(head: str, a: torch.Tensor, b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The head's distribution parameters: (μ, log σ) of logit(s), or (α, β) of Beta."""
    if head == "logit-normal":
        log_std = LOG_STD_MAX - nn.functional.softplus(LOG_STD_MAX - b)
        log_std = LOG_STD_MIN + nn.functional.softplus(log_std - LOG_STD_MIN)
        return a, log_std
    return nn.functional.softplus(a) + 1e-3, nn.functional.softplus(b) + 1e-3


def nll(head: str, p: torch.Tensor, q: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """Per-score negative log-likelihood of scores ``s`` under the head's (p, q)."""
    s = clip_scores(s)
    if head == "logit-normal":
        z = (logit(s) - p) / q.exp()
        # density of s: N(logit s; μ, σ) · |d logit / ds|
        return 0.5 * z**2 + q + 0.5 * math.log(2 * math.pi) + torch.log(s) + torch.log1p(-s)
    dist = torch.distributions.Beta(p, q)
    return -dist.log_prob(s)


def head_mean(head: str, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The head's mean score (logit-normal: sigmoid of μ, its median)."""
    if head == "logit-normal":
        return 1.0 / (1.0 + np.exp(-p))
    return p / (p + q)


def head_sample(head: str, p: np.ndarray, q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One draw of every score from the head's distribution, with ``rng``."""
    if head == "logit-normal":
        y = p + np.exp(q) * rng.standard_normal(p.shape)
        return 1.0 / (1.0 + np.exp(-y))
    return rng.beta(p, q)


@dataclasses.dataclass
class FitResult:
    epochs: int
    train_nll: float
    holdout_nll: float


def fit_ensemble(
    x: np.ndarray,
    y: np.ndarray,
    mask: np.ndarray,
    groups: np.ndarray,
    config: ModelConfig,
    seed: int,
    residual_dims: int = 0,
) -> tuple[Ensemble, dict[str, np.ndarray], FitResult]:
    """Fit the ensemble to inputs ``x`` (N, I), scores ``y`` (N, O) observed where ``mask``;
    ``groups`` (N,) names each row's sequence, so the early-stopping hold-out is of whole
    sequences. With ``config.residual`` the first ``residual_dims`` inputs (logits of the
    scores before) are added to μ of the first ``residual_dims`` outputs. Returns the
    networks, the input normalizer (``x_mean``, ``x_std``) and the fit's numbers.
    Deterministic for a seed."""
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    uniq = np.unique(groups)
    held = set(rng.choice(uniq, size=max(1, int(round(config.holdout * len(uniq)))), replace=False))
    if len(held) == len(uniq):
        held = set()
    val_rows = np.array([g in held for g in groups])
    train_idx = np.flatnonzero(~val_rows)
    val_idx = np.flatnonzero(val_rows)
    x_mean = x[train_idx].mean(axis=0)
    x_std = x[train_idx].std(axis=0) + 1e-6
    xn = torch.as_tensor((x - x_mean) / x_std, dtype=torch.float32)
    offset = torch.as_tensor(offsets(x, y.shape[1], config, residual_dims), dtype=torch.float32)
    yt = torch.as_tensor(y, dtype=torch.float32)
    mt = torch.as_tensor(mask, dtype=torch.float32)
    net = Ensemble(x.shape[1], y.shape[1], config, seed)
    opt = torch.optim.Adam(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    m = config.members
    boot = np.stack([rng.choice(train_idx, size=len(train_idx)) for _ in range(m)])

    def loss_of(idx: np.ndarray) -> torch.Tensor:  # idx (M, B)
        xb = xn[idx]
        p, q = head_params(config.head, *net(xb))
        p = p + offset[idx]
        per = nll(config.head, p, q, yt[idx]) * mt[idx]
        return per.sum() / mt[idx].sum().clamp_min(1.0)

    def eval_loss(idx: np.ndarray) -> float:
        if len(idx) == 0:
            return float("nan")
        with torch.no_grad():
            return float(loss_of(np.tile(idx, (m, 1))))

    best, best_state, since, epochs_run = float("inf"), None, 0, 0
    for epoch in range(1, config.epochs + 1):
        epochs_run = epoch
        perm = np.stack([rng.permutation(b) for b in boot])
        for start in range(0, perm.shape[1], config.batch_size):
            opt.zero_grad()
            loss_of(perm[:, start : start + config.batch_size]).backward()
            opt.step()
        score = eval_loss(val_idx) if len(val_idx) else eval_loss(train_idx)
        if score < best - 1e-4:
            best, since = score, 0
            best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}
        else:
            since += 1
            if since >= config.patience:
                break
    if best_state is not None:
        net.load_state_dict(best_state)
    result = FitResult(epochs_run, eval_loss(train_idx), eval_loss(val_idx))
    return net, {"x_mean": x_mean.astype(np.float32), "x_std": x_std.astype(np.float32)}, result


def offsets(x: np.ndarray, n_out: int, config: ModelConfig, residual_dims: int) -> np.ndarray:
    """What is added to μ: the logits of the scores before on the residual outputs, else 0."""
    out = np.zeros((len(x), n_out), dtype=np.float32)
    if config.residual and residual_dims:
        out[:, :residual_dims] = x[:, :residual_dims]
    return out


def predict(
    net: Ensemble,
    norm: dict[str, np.ndarray],
    config: ModelConfig,
    x: np.ndarray,
    residual_dims: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Head parameters of every member for inputs ``x`` (N, I): two (M, N, O) arrays."""
    xn = torch.as_tensor((x - norm["x_mean"]) / norm["x_std"], dtype=torch.float32)
    with torch.no_grad():
        p, q = head_params(config.head, *net(xn.unsqueeze(0).expand(len(net.out.weight), -1, -1)))
    p = p.numpy().astype(np.float64) + offsets(x, p.shape[-1], config, residual_dims)
    return p, q.numpy().astype(np.float64)


def state_arrays(net: Ensemble, norm: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Everything of the model as named arrays (for safetensors)."""
    out = {f"net.{k}": v.detach().numpy() for k, v in net.state_dict().items()}
    out.update({f"norm.{k}": np.asarray(v) for k, v in norm.items()})
    return out


def from_arrays(
    arrays: dict[str, np.ndarray], n_in: int, n_out: int, config: ModelConfig
) -> tuple[Ensemble, dict[str, np.ndarray]]:
    net = Ensemble(n_in, n_out, config, 0)
    state = {k[4:]: torch.as_tensor(v) for k, v in arrays.items() if k.startswith("net.")}
    try:
        net.load_state_dict(state)
    except RuntimeError as exc:
        raise UTSDError(f"the simulator's tensors do not fit its settings: {exc}") from None
    norm = {k[5:]: v for k, v in arrays.items() if k.startswith("norm.")}
    if set(norm) != {"x_mean", "x_std"}:
        raise UTSDError("the simulator's tensors lack the input normalizer")
    return net, norm


def config_to_json(config: ModelConfig) -> dict[str, Any]:
    return {**dataclasses.asdict(config), "hidden": list(config.hidden)}


def config_from_json(data: dict[str, Any]) -> ModelConfig:
    try:
        return ModelConfig(**{**data, "hidden": tuple(data.get("hidden", (128, 128)))})
    except TypeError as exc:
        raise UTSDError(f"the simulator's model settings are unreadable: {exc}") from None
