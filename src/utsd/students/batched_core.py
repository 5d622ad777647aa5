"""What every population-batched student backend shares.

A population is ``len(seeds)`` students of one spec. Each member is its own student: its own
weights, optimizer moments and step counts, random streams (initialization, exploration,
minibatch order, environments) and θ. What members share is the arithmetic: their weights are
stacked along a leading population axis and every forward/backward pass is one batched matmul
for the whole population, so torch's per-call cost, which dominates tiny networks, is paid once
per minibatch instead of once per student.

:class:`BatchedPopulation` holds the members' environments, random streams, step counts,
per-member gradient clipping and Adam, acting, evaluation and persistence; an algorithm
(``batched_ppo.py``, ``batched_dqn.py``) adds its networks, its experience collection and its
update. Members are independent: the loss is a sum of per-member losses, clipping and Adam act
per member, and a member that is not trained in a call keeps its state bit for bit.
"""

from __future__ import annotations

import abc
import json
import os
from collections.abc import Sequence

import numpy as np
import torch
from safetensors.torch import load_file, save_file

from utsd.domains.base import EnvFamily, PolicyFn, Theta
from utsd.domains.population_vec import PopulationStep
from utsd.errors import UTSDError
from utsd.students.base import Student
from utsd.students.batched_ops import (
    batched_adam_step,
    buffer_views,
    clip_coefficients,
    member_rows,
)
from utsd.students.spec import StudentSpec


# --------------------------------------------------------------------------- population
class BatchedPopulation(abc.ABC):
    """``len(seeds)`` students of one spec, trained and evaluated together.

    ``learn(thetas, steps)`` trains member i on ``thetas[i]`` (``None``: leave member i alone);
    ``member(i)`` is member i behind the :class:`~utsd.students.base.Student` protocol.
    Subclasses compute their gradients themselves (no autograd graph: the weights are views of
    one buffer) and apply them with ``apply_gradients(idx, full, max_norm,
    self.flat_gradients(grads))``. Subclasses set ``adam_eps`` (and ``param_groups``) and implement
    :meth:`_init_member`, :meth:`_train`,
    :meth:`policy` and :meth:`value_fn`.
    """

    #: Adam's ε (SB3: 1e-5 for actor-critic policies, torch's 1e-8 otherwise).
    adam_eps: float = 1e-8
    #: Every parameter is (size, param_groups, ...): the groups (e.g. PPO's policy and value
    #: towers) are contiguous blocks of a member's row of the weight buffer.
    param_groups: int = 1

    def __init__(self, family: EnvFamily, spec: StudentSpec, seeds: Sequence[int]):
        if len(seeds) < 1:
            raise UTSDError("a student population needs at least one seed")
        self.family = family
        self.spec = spec
        self.seeds = [int(s) for s in seeds]
        self.size = len(self.seeds)
        self.n_envs = spec.n_envs
        self.obs_dim = int(np.prod(family.observation_space.shape))
        self.n_actions = int(family.action_space.n)
        members = []
        self._rngs: list[np.random.Generator] = []
        groups = []
        for seed in self.seeds:
            gen = torch.Generator().manual_seed(seed)
            members.append(self._init_member(gen))
            # Same draws as SB3Student: DR tasks for pre-training, then the env seed.
            rng = np.random.default_rng(seed)
            thetas = [family.sample(rng) for _ in range(self.n_envs)]
            groups.append((thetas, int(rng.integers(2**31 - 1))))
            self._rngs.append(np.random.default_rng([seed, 1]))
        #: Every member's envs, stepped in one call (domains/population_vec.py).
        self.envs = family.make_population_vec(groups)
        # Weights and Adam moments live in one buffer each; ``params`` etc. are views of them
        # with the member axis first (acting, saving and loading index them per member).
        self.params = [torch.stack(ws) for ws in zip(*members)]
        self.exp_avg = [torch.zeros_like(p) for p in self.params]
        self.exp_avg_sq = [torch.zeros_like(p) for p in self.params]
        self._flatten_params()
        self.adam_steps = torch.zeros(self.size)
        self._adam_rows: list[list[torch.Tensor]] | None = None
        self.steps = np.zeros(self.size, dtype=np.int64)
        self._last_obs = self.envs.reset()
        self._last_starts = np.ones((self.size, self.n_envs), dtype=np.float32)

    def _pretrain(self) -> None:
        """Pre-training on the DR tasks drawn at construction (call at the end of __init__)."""
        if self.spec.pretrain > 0:
            self._train(np.arange(self.size), self.spec.pretrain)

    # ----------------------------------------------------------------- algorithm hooks
    @abc.abstractmethod
    def _init_member(self, gen: torch.Generator) -> list[torch.Tensor]:
        """One member's freshly initialized weights (a list of tensors)."""

    @abc.abstractmethod
    def _train(self, active: np.ndarray, steps: int) -> None:
        """Train the ``active`` members for ``steps`` env steps each on their current θ."""

    @abc.abstractmethod
    def policy(self, i: int) -> PolicyFn:
        """Member i's greedy policy as a batched function obs -> actions."""

    @abc.abstractmethod
    def value_fn(self, i: int):
        """Member i's state value as a batched function obs -> values."""

    def _extra_state(self, i: int) -> tuple[dict[str, torch.Tensor], dict]:
        """Algorithm state beyond weights and Adam moments to save for member i."""
        return {}, {}

    def _load_extra_state(self, i: int, tensors: dict[str, torch.Tensor], meta: dict) -> None:
        """Restore what :meth:`_extra_state` saved."""

    # ----------------------------------------------------------------- training
    def learn(self, thetas: Sequence[Theta | None], steps: int) -> np.ndarray:
        """Train member i on ``thetas[i]`` for ``steps`` env steps; return steps taken each."""
        if not isinstance(steps, (int, np.integer)) or steps < 0:
            raise UTSDError(f"learn: steps={steps!r} must be a non-negative integer")
        if len(thetas) != self.size:
            raise UTSDError(
                f"learn: expected {self.size} θ (None to skip a member), got {len(thetas)}"
            )
        active = np.array([i for i, t in enumerate(thetas) if t is not None], dtype=np.int64)
        valid = {i: self.family.validate(thetas[i], bounds="any") for i in active}
        for i, theta in valid.items():
            self._last_obs[i] = self.envs.set_thetas(i, [theta] * self.n_envs)
            self._last_starts[i] = 1.0
        before = self.steps.copy()
        if steps and active.size:
            self._train(active, int(steps))
        return self.steps - before

    def _member_params(self, active: np.ndarray) -> list[torch.Tensor]:
        if active.size == self.size:
            return self.params
        idx = torch.as_tensor(active)
        return [p[idx] for p in self.params]

    def _step_envs(self, active: np.ndarray, actions: np.ndarray) -> PopulationStep:
        """Step the active members' envs with ``actions`` (k, E)."""
        return self.envs.step(active, actions)

    def apply_gradients(
        self,
        idx: torch.Tensor,
        full: bool,
        max_grad_norm: float,
        grads: torch.Tensor,
        scratch: torch.Tensor | None = None,
    ) -> None:
        """Per-member gradient clipping and one Adam step on the members ``idx``.

        ``grads`` is (k, groups, P) in the layout of the weight buffer (:meth:`flat_gradients`),
        one row per member of ``idx``; clipping and Adam are then a few calls on whole buffers.
        ``scratch``, a buffer shaped like ``grads``, takes the clipping's temporaries.
        """
        with torch.no_grad():
            g = grads.reshape(grads.shape[0], -1)
            work = None if scratch is None else scratch.view_as(g)
            coef = clip_coefficients([g], max_grad_norm, work)
            if bool((coef < 1.0).any()):  # g · 1 = g: skip the pass when no member is clipped
                g = (
                    g * coef.unsqueeze(1)
                    if work is None
                    else torch.mul(g, coef.unsqueeze(1), out=work)
                )
            flat = [x.view(self.size, -1) for x in (self._flat, self._flat_m, self._flat_v)]
            if full:
                self.adam_steps += 1
                if self._adam_rows is None:  # views of buffers only ever updated in place
                    self._adam_rows = [
                        member_rows(flat[:1]),
                        member_rows(flat[1:2]),
                        member_rows(flat[2:]),
                        list(self.adam_steps.unbind(0)),
                    ]
                batched_adam_step(
                    flat[:1],
                    [g],
                    flat[1:2],
                    flat[2:],
                    self.adam_steps,
                    self.spec.lr,
                    eps=self.adam_eps,
                    state_rows=self._adam_rows,
                )
                return
            self.adam_steps[idx] += 1
            rows = [x[idx] for x in flat]
            batched_adam_step(
                rows[:1],
                [g],
                rows[1:2],
                rows[2:],
                self.adam_steps[idx],
                self.spec.lr,
                eps=self.adam_eps,
            )
            for dst, src in zip(flat, rows):
                dst[idx] = src

    def flat_gradients(
        self, grads: Sequence[torch.Tensor], out: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Per-parameter gradients (each shaped like its parameter, k members) in the weight
        buffer's (k, groups, P) layout; written into ``out`` where given."""
        parts = [g.reshape(g.shape[0], self.param_groups, -1) for g in grads]
        return torch.cat(parts, dim=-1) if out is None else torch.cat(parts, dim=-1, out=out)

    def _flatten_params(self) -> None:
        """Move every weight, and both Adam moments, into one buffer each,
        (size, param_groups, P), leaving ``params``, ``exp_avg`` and ``exp_avg_sq`` as views of
        those buffers. Group g of every parameter is contiguous within a member's row, so
        ``p.reshape(size · groups, …)`` stays a view."""
        groups = self.param_groups

        def flatten(tensors: Sequence[torch.Tensor]) -> tuple[torch.Tensor, list[torch.Tensor]]:
            buf = torch.cat([t.detach().reshape(self.size, groups, -1) for t in tensors], dim=-1)
            return buf, buffer_views(buf, [t.shape for t in tensors])

        self._flat, self.params = flatten(self.params)
        self._flat_m, self.exp_avg = flatten(self.exp_avg)
        self._flat_v, self.exp_avg_sq = flatten(self.exp_avg_sq)

    # ----------------------------------------------------------------- acting
    def evaluate(
        self,
        thetas: Sequence[Theta],
        episodes: int,
        seed: int,
        members: Sequence[int] | None = None,
    ) -> np.ndarray:
        """Normalized scores, shape (len(members), len(thetas)): one batched rollout each."""
        members = range(self.size) if members is None else members
        return np.stack([self.member(i).evaluate(thetas, episodes, seed) for i in members])

    def member(self, i: int) -> BatchedStudent:
        if not 0 <= i < self.size:
            raise UTSDError(f"population member {i} is outside 0..{self.size - 1}")
        return BatchedStudent(self, i)

    # ----------------------------------------------------------------- persistence
    def save_member(self, i: int, directory: str) -> None:
        """Member i's weights and optimizer state (safetensors) and its counters (JSON)."""
        os.makedirs(directory, exist_ok=True)
        tensors = {}
        for j, p in enumerate(self.params):
            tensors[f"param.{j}"] = p[i].detach().contiguous()
            tensors[f"exp_avg.{j}"] = self.exp_avg[j][i].contiguous()
            tensors[f"exp_avg_sq.{j}"] = self.exp_avg_sq[j][i].contiguous()
        extra_t, extra_meta = self._extra_state(i)
        tensors.update({k: v.detach().contiguous() for k, v in extra_t.items()})
        save_file(tensors, os.path.join(directory, "student.safetensors"))
        with open(os.path.join(directory, "student.json"), "w") as fh:
            json.dump(
                {
                    "spec": self.spec.to_dict(),
                    "steps": int(self.steps[i]),
                    "adam_steps": int(self.adam_steps[i]),
                    **extra_meta,
                },
                fh,
            )

    def load_member(self, i: int, directory: str) -> None:
        """Restore member i from :meth:`save_member`; a mismatch raises :class:`UTSDError`."""
        try:
            tensors = load_file(os.path.join(directory, "student.safetensors"))
            with open(os.path.join(directory, "student.json")) as fh:
                meta = json.load(fh)
            with torch.no_grad():
                for j, p in enumerate(self.params):
                    p[i] = tensors[f"param.{j}"]
                    self.exp_avg[j][i] = tensors[f"exp_avg.{j}"]
                    self.exp_avg_sq[j][i] = tensors[f"exp_avg_sq.{j}"]
                self._load_extra_state(i, tensors, meta)
            self.steps[i] = int(meta["steps"])
            self.adam_steps[i] = float(meta["adam_steps"])
        except (OSError, KeyError, ValueError, RuntimeError) as exc:
            raise UTSDError(f"cannot load student from {directory}: {exc}") from None


class BatchedStudent(Student):
    """One member of a :class:`BatchedPopulation` behind the Student protocol.

    ``learn`` trains this member only (the others keep their state); to train many members at
    once, call the population's ``learn``.
    """

    def __init__(self, population: BatchedPopulation, index: int):
        self.population = population
        self.index = index
        self.family = population.family
        self.spec = population.spec.with_seed(population.seeds[index])

    def learn(self, theta: Theta, steps: int) -> int:
        thetas: list[Theta | None] = [None] * self.population.size
        thetas[self.index] = theta
        return int(self.population.learn(thetas, steps)[self.index])

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.population.policy(self.index)(obs)

    def policy(self) -> PolicyFn:
        return self.population.policy(self.index)

    has_value = True

    def value(self, obs: np.ndarray) -> np.ndarray:
        return self.population.value_fn(self.index)(obs)

    @property
    def steps_trained(self) -> int:
        return int(self.population.steps[self.index])

    def save(self, path: str) -> None:
        self.population.save_member(self.index, path)

    def load(self, path: str) -> None:
        self.population.load_member(self.index, path)

    def state_fingerprint(self) -> float:
        """Sum of this member's parameters (a cheap check that training changed the weights)."""
        return float(sum(p[self.index].detach().double().sum() for p in self.population.params))
