"""Environments for a whole population of students, stepped in one call.

A batched student population (``students/batched_core.py``) gives each of its K members
``n_envs`` envs of its own, with its own θ and its own random stream. :class:`PopulationVecEnv`
is that set of K × E envs behind one ``step``: observations, rewards and done flags come back as
(K, E, ...) arrays, and the terminal observation and time-limit flag of every finished episode
as arrays too (instead of SB3's per-env info dicts). The default implementation steps one
vectorized env per member; natively batched families override
:meth:`~utsd.domains.base.EnvFamily.make_population_vec` with one batched state for every
member (Bit-Flipping: one ``BitFlipCore`` of K × E rows), keeping each member's random stream so a
member sees exactly the episodes it would see alone.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from utsd.domains.base import EnvFamily, Theta


@dataclass
class PopulationStep:
    """One step of the members asked for, each array shaped (k, E, ...); every step returns
    fresh arrays (a caller may keep them)."""

    obs: np.ndarray  #: next observations (already reset where an episode ended)
    rewards: np.ndarray  #: float32
    dones: np.ndarray  #: float32, 1 where an episode ended
    truncated: np.ndarray  #: bool, the episode ended by the time limit (not terminal)
    terminal_obs: np.ndarray  #: the last observation of an ended episode (else = ``obs``)


class PopulationVecEnv:
    """K members × E envs. Member i's envs start on ``groups[i][0]`` (one θ per env) with the
    random stream seeded by ``groups[i][1]``."""

    #: Step a member's DummyVecEnv directly (its ``step_arrays``) rather than through the SB3
    #: ``VecEnv`` API: the same trajectories, faster (benchmarks/bench_lunar.py times both).
    direct_step: bool = True

    def __init__(self, family: EnvFamily, groups: Sequence[tuple[Sequence[Theta], int]]):
        self.family = family
        self.vecs = [family.make_vec(thetas, seed=seed) for thetas, seed in groups]
        self.size = len(self.vecs)
        self.n_envs = self.vecs[0].num_envs
        self.obs_dim = int(np.prod(family.observation_space.shape))

    def reset(self) -> np.ndarray:
        """Start new episodes in every env; observations (K, E, d)."""
        return np.stack([v.reset() for v in self.vecs]).astype(np.float32)

    def set_thetas(self, member: int, thetas: Sequence[Theta]) -> np.ndarray:
        """Give member ``member``'s envs new θ (one per env); its fresh observations (E, d)."""
        return np.asarray(self.vecs[member].set_thetas(thetas), dtype=np.float32)

    def step(self, members: np.ndarray, actions: np.ndarray) -> PopulationStep:
        """Step the envs of ``members`` with ``actions`` (k, E)."""
        k, e, d = len(members), self.n_envs, self.obs_dim
        obs = np.empty((k, e, d), dtype=np.float32)
        rewards = np.empty((k, e), dtype=np.float32)
        dones = np.empty((k, e), dtype=np.float32)
        truncated = np.zeros((k, e), dtype=bool)
        finished: list[tuple[int, int, np.ndarray]] = []
        for j, i in enumerate(members):
            vec = self.vecs[i]
            if self.direct_step and hasattr(vec, "step_arrays"):  # a DummyVecEnv of single envs
                obs[j], rewards[j], dones[j], truncated[j], ended = vec.step_arrays(actions[j])
                finished += [(j, env, last) for env, last in ended.items()]
                continue
            vec.step_async(actions[j])
            o, r, done, infos = vec.step_wait()
            obs[j], rewards[j], dones[j] = o, r, done
            for env in np.flatnonzero(done):
                info = infos[env]
                truncated[j, env] = bool(info.get("TimeLimit.truncated", False))
                if info.get("terminal_observation") is not None:
                    finished.append((j, env, info["terminal_observation"]))
        terminal = obs.copy()
        for j, env, last in finished:
            terminal[j, env] = last
        return PopulationStep(obs, rewards, dones, truncated, terminal)


class CorePopulationVec(PopulationVecEnv, abc.ABC):
    """A population over one natively batched core: ``self.core`` (``step(actions, rows)``,
    ``obs(rows)``) and ``self._rows`` (K, E), the core row of each member's env, both set by the
    subclass's ``__init__``, which also says how ended envs restart (:meth:`_restart`)."""

    @abc.abstractmethod
    def _restart(self, rows: np.ndarray, owners: np.ndarray, members: np.ndarray) -> None:
        """Start new episodes in the core ``rows`` that ended; ``owners[i]`` is the position in
        ``members`` of the member that row ``rows[i]`` belongs to."""

    def step(self, members: np.ndarray, actions: np.ndarray) -> PopulationStep:
        members = np.asarray(members)
        k, e = len(members), self.n_envs
        rows = self._rows[members].reshape(-1)
        reward, term, trunc = self.core.step(np.asarray(actions).reshape(-1), rows)
        done = term | trunc
        obs = self.core.obs(rows)
        terminal = obs.copy()
        ended = np.flatnonzero(done)
        if ended.size:
            self._restart(rows[ended], ended // e, members)
            obs[ended] = self.core.obs(rows[ended])
        shape = (k, e)
        return PopulationStep(
            obs.reshape(k, e, -1),
            reward.reshape(shape),
            done.reshape(shape).astype(np.float32),
            trunc.reshape(shape),
            terminal.reshape(k, e, -1),
        )
