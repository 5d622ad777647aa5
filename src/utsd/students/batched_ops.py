"""Pure tensor functions of the population-batched student backends (``batched_core.py``):
per-member gradient clipping and Adam over stacked parameters, stacked MLP passes and their
hand-written gradients, initializers, and flat-buffer views. Every function treats the leading
axis as the population: member i's result depends only on member i's slice."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import torch

from utsd.errors import UTSDError
from utsd.students.spec import StudentSpec


# --------------------------------------------------------------------------- pure functions
def clip_coefficients(
    grads: Sequence[torch.Tensor], max_norm: float, scratch: torch.Tensor | None = None
) -> torch.Tensor:
    """Per-member factor min(1, max_norm / (‖g‖₂ + 1e-6)) of ``clip_grad_norm_``, where ‖g‖ is
    the norm of all of one member's gradients (leading axis = member). ``scratch``, a buffer
    shaped like the one gradient, holds g² instead of a fresh tensor (the same numbers)."""
    if scratch is not None and len(grads) == 1:
        g = grads[0].reshape(grads[0].shape[0], -1)
        sq = torch.pow(g, 2, out=scratch.view_as(g)).sum(dim=1)
    else:
        sq = sum(g.reshape(g.shape[0], -1).pow(2).sum(dim=1) for g in grads)
    return torch.clamp(max_norm / (sq.sqrt() + 1e-6), max=1.0)


#: torch's fused Adam kernel (``torch.optim.Adam(fused=True)``), where this torch has one.
_FUSED_ADAM = getattr(torch, "_fused_adam_", None)


def batched_adam_step(
    params: Sequence[torch.Tensor],
    grads: Sequence[torch.Tensor],
    exp_avg: Sequence[torch.Tensor],
    exp_avg_sq: Sequence[torch.Tensor],
    step: torch.Tensor,
    lr: float,
    betas: tuple[float, float] = (0.9, 0.999),
    eps: float = 1e-5,
    state_rows: Sequence[list[torch.Tensor]] | None = None,
) -> None:
    """Adam (Kingma & Ba 2015, Alg. 1) in place on the members whose rows are given.

    Tensors have the member axis first; ``step`` holds each member's own update count (already
    incremented), so bias corrections 1 − β^t are per member, as with one optimizer each.
    Runs as torch's fused Adam kernel (one pass over the memory, as
    ``torch.optim.Adam(fused=True)``) with one entry per member row, or, where this torch has
    no such kernel, as :func:`foreach_adam_step`. ``state_rows`` may give the member rows of
    ``params``, ``exp_avg``, ``exp_avg_sq`` and the step counts (:func:`member_rows`) where
    the caller keeps them between calls, as views of buffers it updates in place.
    """
    global _FUSED_ADAM
    if _FUSED_ADAM is not None:
        rows = state_rows or [
            member_rows(params),
            member_rows(exp_avg),
            member_rows(exp_avg_sq),
            list(step.unbind(0)) * len(params),
        ]
        try:
            _FUSED_ADAM(
                rows[0],
                member_rows(grads),
                rows[1],
                rows[2],
                [],
                rows[3],
                lr=lr,
                beta1=betas[0],
                beta2=betas[1],
                weight_decay=0.0,
                eps=eps,
                amsgrad=False,
                maximize=False,
            )
            return
        except (RuntimeError, TypeError, NotImplementedError):
            # A kernel with another signature (a different torch version) rejects the call:
            # use the reference implementation from now on.
            _FUSED_ADAM = None
    foreach_adam_step(params, grads, exp_avg, exp_avg_sq, step, lr, betas, eps)


def member_rows(tensors: Sequence[torch.Tensor]) -> list[torch.Tensor]:
    """Every tensor's rows along the member axis, one list (the fused kernel's entries)."""
    return [r for t in tensors for r in t.unbind(0)]


def foreach_adam_step(
    params: Sequence[torch.Tensor],
    grads: Sequence[torch.Tensor],
    exp_avg: Sequence[torch.Tensor],
    exp_avg_sq: Sequence[torch.Tensor],
    step: torch.Tensor,
    lr: float,
    betas: tuple[float, float] = (0.9, 0.999),
    eps: float = 1e-5,
) -> None:
    """:func:`batched_adam_step` written out with torch's ``_foreach`` operations:
    m ← β₁m + (1 − β₁)g, v ← β₂v + (1 − β₂)g², θ ← θ − lr · (m / (1 − β₁^t)) /
    (√v / √(1 − β₂^t) + ε)."""
    b1, b2 = betas
    shape = (-1,) + (1,) * (params[0].dim() - 1)
    bc1 = (1.0 - b1**step).view(shape)
    bc2_sqrt = (1.0 - b2**step).sqrt().view(shape)
    # One fused call per operation over all tensors: per-call cost dominates tiny networks.
    torch._foreach_mul_(exp_avg, b1)
    torch._foreach_add_(exp_avg, grads, alpha=1.0 - b1)
    torch._foreach_mul_(exp_avg_sq, b2)
    torch._foreach_addcmul_(exp_avg_sq, grads, grads, value=1.0 - b2)
    denom = torch._foreach_sqrt(exp_avg_sq)
    torch._foreach_div_(denom, [bc2_sqrt] * len(denom))
    torch._foreach_add_(denom, eps)
    torch._foreach_mul_(denom, [bc1 / lr] * len(denom))
    torch._foreach_addcdiv_(params, exp_avg, denom, value=-1.0)


def hyper_from_spec(cls, spec: StudentSpec, backend: str):
    """The hyper-parameter dataclass ``cls`` from a spec's algorithm keys; a key the backend
    does not implement raises :class:`UTSDError` naming it and the supported ones."""
    names = {f.name for f in dataclasses.fields(cls)}
    unsupported = sorted(set(spec.hyper) - names)
    if unsupported:
        raise UTSDError(
            f"the batched {backend} backend does not support "
            f"{', '.join(unsupported)}; it supports: {', '.join(sorted(names))}"
        )
    return cls(**dict(spec.hyper))


def orthogonal(rows: int, cols: int, gain: float, gen: torch.Generator) -> torch.Tensor:
    """A (rows, cols) orthogonal matrix scaled by ``gain`` (``nn.init.orthogonal_``)."""
    w = torch.empty(rows, cols)
    torch.nn.init.orthogonal_(w, gain=gain, generator=gen)
    return w


def buffer_views(buf: torch.Tensor, shapes: Sequence[Sequence[int]]) -> list[torch.Tensor]:
    """Views of a (N, groups, P) buffer as consecutive tensors of ``shapes`` (each (N, ...)):
    tensor j is the slice of every row that follows tensors 0..j−1."""
    n_rows, groups = buf.shape[0], buf.shape[1]
    views, start = [], 0
    for shape in shapes:
        n = math.prod(shape[1:]) // groups
        views.append(buf[:, :, start : start + n].view(n_rows, *shape[1:]))
        start += n
    return views


def mlp_forward(x: torch.Tensor, weights: Sequence[torch.Tensor], activation) -> torch.Tensor:
    """One member's MLP on a (B, in) batch: weights are alternating (in, out) and (1, out)."""
    h = x
    for j in range(0, len(weights), 2):
        h = torch.addmm(weights[j + 1], h, weights[j])
        if j < len(weights) - 2:
            h = activation(h)
    return h


def stacked_mlp_activations(
    x: torch.Tensor,
    weights: Sequence[torch.Tensor],
    activation,
    out: Sequence[torch.Tensor] | None = None,
) -> list[torch.Tensor]:
    """Forward pass of a stack of MLPs (leading batch axis: one MLP each) on inputs ``x``
    (N, B, in), weights (N, in, out) and biases (N, 1, out) alternating; returns the input,
    every hidden layer's output and the last layer's (linear) output, for
    :func:`stacked_mlp_gradients`. ``activation`` may work in place (``torch.tanh_``): the
    pre-activations are not kept. ``out``: contiguous buffers (N, B, width) of every layer's
    output to write into (see :class:`StepBuffers`) instead of fresh tensors."""
    acts = [x]
    n = len(weights) // 2
    for j in range(n):
        b, w = weights[2 * j + 1], weights[2 * j]
        h = torch.baddbmm(b, acts[-1], w, out=None if out is None else out[j])
        acts.append(activation(h) if j < n - 1 else h)
    return acts


def stacked_mlp_gradients(
    acts: Sequence[torch.Tensor],
    weights: Sequence[torch.Tensor],
    grad_out: torch.Tensor,
    activation_backward,
    buffers: StepBuffers | None = None,
) -> list[torch.Tensor]:
    """Backward pass of :func:`stacked_mlp_activations`: the gradients of every weight and
    bias (shaped like ``weights``) given ∂L/∂output ``grad_out`` (N, B, out).
    ``activation_backward(grad, output)`` turns ∂L/∂h into ∂L/∂(pre-activation) from the
    activation's output h (tanh: grad · (1 − h²); ReLU: grad · 1[h > 0]); it may overwrite
    ``grad``, which is a fresh product each time. ``buffers`` (:class:`StepBuffers`): write
    the gradients and the back-propagated products into its buffers instead of fresh tensors
    (the same numbers)."""
    n = len(weights) // 2
    grads: list[torch.Tensor] = [torch.empty(0)] * len(weights)
    dz = grad_out
    g_out = [None] * len(weights) if buffers is None else buffers.grads
    b_out = [None] * n if buffers is None else buffers.back
    for j in reversed(range(n)):
        grads[2 * j] = torch.bmm(acts[j].transpose(1, 2), dz, out=g_out[2 * j])
        grads[2 * j + 1] = torch.sum(dz, 1, keepdim=True, out=g_out[2 * j + 1])
        if j:
            back = torch.bmm(dz, weights[2 * j].transpose(1, 2), out=b_out[j - 1])
            dz = activation_backward(back, acts[j])
    return grads


@dataclasses.dataclass
class StepBuffers:
    """Buffers that one gradient step of a stack of N MLPs writes into, allocated once and
    reused every step. A step that allocated its activations and gradients afresh asks the C
    allocator for several megabyte-sized blocks per step, interleaved with the environments'
    small allocations; glibc's heap then fragmented and grew without bound (a population of
    16 DQN 256×256 students reached 18.7 GB resident in one training round). Reusing these
    keeps the numbers (the same kernels, written into these tensors) and the memory flat.

    ``acts``: each layer's output (N_forward, B, width); ``grads``: contiguous tensors shaped
    like the weights (N, in, out) and biases (N, 1, out); ``back``: the back-propagated
    products of the hidden layers (N, B, width); ``flat``: the gradients in the weight
    buffer's layout; ``clip``: room for g² in gradient clipping; ``inputs``: the stacked
    input batch; ``rows``: the replay rows one sample of the whole population is gathered
    into (where the caller names their width)."""

    acts: list[torch.Tensor]
    grads: list[torch.Tensor]
    back: list[torch.Tensor]
    flat: torch.Tensor
    clip: torch.Tensor
    inputs: torch.Tensor
    rows: torch.Tensor | None = None

    @classmethod
    def for_mlp(
        cls,
        sizes: Sequence[int],
        members: int,
        batch: int,
        flat_shape: Sequence[int],
        forward_stacks: int = 1,
        row_width: int | None = None,
    ) -> StepBuffers:
        """Buffers for ``members`` MLPs of layer widths ``sizes`` (input first) trained on
        batches of ``batch``, whose forward pass runs ``forward_stacks`` stacks of them at once
        (2 where a DQN step evaluates its Q-networks and their targets together);
        ``row_width``: the width of a replay row, for ``rows``."""
        n_fwd = forward_stacks * members
        grads = []
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
            grads += [torch.empty(members, fan_in, fan_out), torch.empty(members, 1, fan_out)]
        return cls(
            acts=[torch.empty(n_fwd, batch, w) for w in sizes[1:]],
            grads=grads,
            back=[torch.empty(members, batch, w) for w in sizes[1:-1]],
            flat=torch.empty(*flat_shape),
            clip=torch.empty(*flat_shape),
            inputs=torch.empty(n_fwd, batch, sizes[0]),
            rows=None if row_width is None else torch.empty(members * batch, row_width),
        )


def fan_in_uniform(fan_in: int, shape: tuple[int, ...], gen: torch.Generator) -> torch.Tensor:
    """U(−1/√fan_in, 1/√fan_in): ``nn.Linear``'s default initialization of weights and biases
    (Kaiming-uniform with a = √5)."""
    bound = 1.0 / math.sqrt(fan_in)
    return torch.empty(shape).uniform_(-bound, bound, generator=gen)
