"""Plumbing shared by the SAC teachers (single-task and PEARL): recording an episode's
transitions, the training protocol of ``utsd train-teacher`` and checkpoints.

A teacher records its episode as plain arrays (:func:`transition_row`, :func:`stack_rows`), so a
worker process can ship it back (``episode_record``) and the main process learn from it
(``learn_from``). It describes its learned state by name as :class:`SACParts`, which gives the
arrays of each kind of saved state:

- ``SHIPPED`` (``policy_state`` → ``load_policy_state``, for worker processes): every network
  and the per-student context;
- ``POLICY_ONLY`` (``save(policy_only=True)``): the networks that choose actions and the
  context, for evaluating or sharing a finished teacher;
- ``FULL`` (``save``): everything, with optimizer moments, log α and the replay buffers, so
  training resumes from it.

:class:`SACCheckpoints` turns that description (``_parts()``), the teacher's metadata
(``_meta()``) and its ``_restore(arrays, meta, mode)`` into the protocol's ``policy_state`` /
``load_policy_state`` and ``save`` / ``load``. Checkpoints are safetensors tensors + JSON
metadata (:mod:`utsd.runtime.checkpoint`), never pickle.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import nn

from utsd.domains.base import EnvFamily
from utsd.errors import UTSDError
from utsd.runtime.checkpoint import load_checkpoint, save_checkpoint
from utsd.teachers.base import TeachingContext, Transition
from utsd.teachers.sac_heads import SACConfig

FULL, SHIPPED, POLICY_ONLY = "full", "shipped", "policy-only"


# ----------------------------------------------------------------- episode records
def student_key(ctx: TeachingContext) -> str:
    """The task identity of a student: its spec without the seed (PEARL's task index)."""
    return ctx.student.spec.with_seed(0).to_string()


def transition_row(transition: Transition, features: np.ndarray) -> tuple:
    """(s, a_features, r, s′, done) of a teacher step. Truncation at H is a time limit, not a
    terminal state: only termination stops the bootstrap."""
    return (
        np.asarray(transition.obs, np.float32),
        features,
        float(transition.reward),
        np.asarray(transition.next_obs, np.float32),
        float(transition.terminated),
    )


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


def as_action(a: np.ndarray) -> Any:
    """A head's action as the teacher action: an int for Discrete, an array for Box."""
    return int(a) if np.ndim(a) == 0 else a


def mean_logs(logs: list[dict[str, float]], updates: int) -> dict[str, float]:
    """The mean of each loss over the gradient steps just taken, and the update count."""
    out = {k: float(np.mean([log[k] for log in logs])) for k in (logs[0] if logs else {})}
    out["updates"] = float(updates)
    return out


# ----------------------------------------------------------------- protocol checks
def check_size(name: str, built: int, obs_dim: int) -> None:
    """A teacher's networks fit one validation-set size."""
    if obs_dim != built:
        raise UTSDError(
            f"teacher {name!r} was built for a validation set of "
            f"{built} environments, not {obs_dim}"
        )


def check_can_learn(name: str, built: bool, policy_only: bool) -> None:
    if not built:
        raise UTSDError(f"teacher {name!r} has not been built: call begin() first")
    if policy_only:
        raise UTSDError(
            f"teacher {name!r} was loaded from a policy-only checkpoint (the "
            "networks it acts with, without critics, optimizers or replay): it "
            "can act but not learn; train from a full checkpoint"
        )


# ----------------------------------------------------------------- named arrays
def module_arrays(module: nn.Module, prefix: str) -> dict[str, np.ndarray]:
    """A module's parameters and buffers as named numpy arrays."""
    return {
        f"{prefix}.{k}": v.detach().cpu().numpy().copy() for k, v in module.state_dict().items()
    }


def load_module_arrays(module: nn.Module, arrays: dict[str, np.ndarray], prefix: str) -> None:
    """Inverse of :func:`module_arrays`; a missing or mis-shaped tensor raises UTSDError."""
    state = {}
    for key, ref in module.state_dict().items():
        name = f"{prefix}.{key}"
        if name not in arrays or tuple(arrays[name].shape) != tuple(ref.shape):
            raise UTSDError(
                f"checkpoint tensor {name} is missing or has the wrong shape "
                "(a checkpoint of a different network)"
            )
        state[key] = torch.as_tensor(arrays[name])
    module.load_state_dict(state)


def optimizer_arrays(opt: torch.optim.Optimizer, prefix: str) -> dict[str, np.ndarray]:
    """Adam's per-parameter moments and step counts as named arrays (hyper-parameters come from
    the config, so they are not stored)."""
    out = {}
    for idx, state in opt.state_dict()["state"].items():
        for key, val in state.items():
            out[f"{prefix}.{idx}.{key}"] = torch.as_tensor(val).detach().cpu().numpy().copy()
    return out


def load_optimizer_arrays(
    opt: torch.optim.Optimizer, arrays: dict[str, np.ndarray], prefix: str
) -> None:
    state: dict[int, dict[str, torch.Tensor]] = {}
    for name, val in arrays.items():
        if name.startswith(prefix + "."):
            idx, key = name[len(prefix) + 1 :].split(".", 1)
            state.setdefault(int(idx), {})[key] = torch.as_tensor(val)
    current = opt.state_dict()
    opt.load_state_dict({"state": state, "param_groups": current["param_groups"]})


@dataclasses.dataclass
class SACParts:
    """A SAC teacher's learned state by checkpoint name (see the module doc)."""

    #: Every network, and the ones that choose actions (a policy-only checkpoint keeps these).
    modules: dict[str, nn.Module]
    acting: dict[str, nn.Module]
    optimizers: dict[str, torch.optim.Optimizer]
    log_alpha: torch.Tensor
    #: The replay buffers' arrays, gathered only for a full checkpoint.
    replay: Callable[[], dict[str, np.ndarray]]
    #: Per-student context the teacher acts on (PEARL only).
    context: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)

    def arrays(self, mode: str) -> dict[str, np.ndarray]:
        arrays: dict[str, np.ndarray] = {}
        for name, mod in (self.acting if mode == POLICY_ONLY else self.modules).items():
            arrays.update(module_arrays(mod, name))
        arrays.update(self.context)
        if mode == FULL:
            for name, opt in self.optimizers.items():
                arrays.update(optimizer_arrays(opt, name))
            arrays["log_alpha"] = self.log_alpha.detach().numpy().reshape(1).copy()
            arrays.update(self.replay())
        return arrays

    def load(self, arrays: dict[str, np.ndarray], mode: str) -> None:
        """Load the networks (and, from a full checkpoint, optimizers and log α)."""
        for name, mod in (self.acting if mode == POLICY_ONLY else self.modules).items():
            load_module_arrays(mod, arrays, name)
        if mode != FULL:
            return
        for name, opt in self.optimizers.items():
            load_optimizer_arrays(opt, arrays, name)
        if "log_alpha" not in arrays:
            raise UTSDError("checkpoint lacks log_alpha")
        with torch.no_grad():
            self.log_alpha.copy_(torch.as_tensor(arrays["log_alpha"][0]))


# ----------------------------------------------------------------- metadata and files
def sac_meta(teacher: Any) -> dict[str, Any]:
    """The JSON metadata of a SAC teacher's checkpoint or shipped policy."""
    return {
        "kind": teacher.kind,
        "family": teacher.family.name,
        "obs_dim": teacher.obs_dim,
        "action_space": str(teacher.space),
        "config": teacher.cfg.to_dict(),
        "episodes_learned": teacher.episodes_learned,
        "updates": teacher.updates,
    }


def read_meta(
    meta: dict[str, Any], family: EnvFamily, config_cls: type[SACConfig], acting: dict[str, Any]
) -> tuple[SACConfig, int]:
    """(config, obs_dim) of saved metadata; ``acting`` options given when the teacher was made
    override the saved ones (they only change how it acts)."""
    space = family.teacher_action_space
    if meta.get("family") != family.name or meta.get("action_space") != str(space):
        raise UTSDError(
            f"checkpoint is for {meta.get('family')} with actions "
            f"{meta.get('action_space')}, not {family.name} with {space}"
        )
    try:
        return config_cls(**{**meta["config"], **acting}), int(meta["obs_dim"])
    except (KeyError, TypeError, ValueError) as exc:
        raise UTSDError(f"checkpoint metadata is incomplete or invalid: {exc}") from None


class SACCheckpoints:
    """Shipping the acting policy and checkpoints, for a SAC teacher that describes its state
    by name (``_parts()``), its metadata (``_meta()``) and how it is rebuilt from both
    (``_restore(arrays, meta, mode)``)."""

    def save(self, directory: str, policy_only: bool = False) -> None:
        """A full checkpoint (every network, optimizer moments, replay: training resumes from
        it) or, with ``policy_only``, just what acting needs (the actor, PEARL's encoder and
        context): 0.67 of 4.5 MB for the Bit-Flipping meta-teacher, for evaluating or sharing
        a finished teacher."""
        if self.sac is None:
            raise UTSDError(f"teacher {self.name!r} has nothing to save before its first episode")
        if policy_only:
            meta = {**self._meta(), "policy_only": True}
            save_checkpoint(directory, self._parts().arrays(POLICY_ONLY), meta)
            return
        if self.policy_only:
            raise UTSDError(
                f"teacher {self.name!r} was loaded from a policy-only checkpoint; "
                "it has no training state for a full checkpoint"
            )
        save_checkpoint(directory, self._parts().arrays(FULL), self._meta())

    def load(self, directory: str) -> None:
        """Restore a full or a policy-only checkpoint (see :meth:`save`)."""
        arrays, meta = load_checkpoint(directory, kind=self.kind)
        policy_only = bool(meta.get("policy_only", False))
        self._restore(arrays, meta, POLICY_ONLY if policy_only else FULL)
        self.policy_only = policy_only

    def policy_state(self) -> dict[str, Any]:
        """What a worker process needs to act like this teacher (weights and context)."""
        return {"arrays": self._parts().arrays(SHIPPED), "meta": self._meta()}

    def load_policy_state(self, state: dict[str, Any], seed: int) -> None:
        """Become a pure actor with the weights of :meth:`policy_state` (``end`` only records
        the episode, the main process learns from it); ``seed`` gives each worker's episode
        its own exploration noise."""
        self._restore(state["arrays"], state["meta"], SHIPPED)
        self._rng = np.random.default_rng(seed)
        torch.manual_seed(seed)
        self._actor_only = True

    def extra_summary(self) -> dict[str, Any]:
        return {"teacher_episodes_learned": self.episodes_learned}
