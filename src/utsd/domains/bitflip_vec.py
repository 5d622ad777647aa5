"""The numpy Bit-Flipping envs of :mod:`utsd.domains.bitflip`: :class:`BitFlipCore` steps many
episodes, each with its own m, in lockstep; the gymnasium env, the SB3 vector env and the
population vector env are built on it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

from utsd.domains.base import OneCoreEnv, Theta
from utsd.domains.population_vec import CorePopulationVec
from utsd.domains.vector import CoreVecEnv
from utsd.errors import UTSDError

if TYPE_CHECKING:
    from utsd.domains.bitflip import BitFlipFamily

REST_BITS = ("random", "zeros")


def _check_rest_bits(rest_bits: str) -> str:
    if rest_bits not in REST_BITS:
        raise UTSDError(f"bitflip: rest_bits={rest_bits!r} must be one of: {', '.join(REST_BITS)}")
    return rest_bits


class BitFlipCore:
    """Batched Bit-Flipping state for ``num_envs`` envs, each with its own number of free bits."""

    def __init__(
        self,
        n_bits: int,
        m: np.ndarray,
        max_steps: int,
        rng: np.random.Generator,
        xor_features: bool = True,
        rest_bits: str = "zeros",
    ):
        self.n_bits = n_bits
        self.max_steps = max_steps
        self.xor_features = xor_features
        self.rest_bits = _check_rest_bits(rest_bits)
        self.rng = rng
        self.m = np.asarray(m, dtype=np.int64).copy()
        num = self.m.shape[0]
        self.current = np.zeros((num, n_bits), dtype=np.int8)
        self.target = np.zeros((num, n_bits), dtype=np.int8)
        self.t = np.zeros(num, dtype=np.int64)
        self.distance = np.zeros(num, dtype=np.int64)
        self.touched = np.zeros((num, n_bits), dtype=bool)
        self._cols = np.arange(n_bits)

    @property
    def obs_dim(self) -> int:
        return self.n_bits * (3 if self.xor_features else 2)

    def reset_idx(self, idx: np.ndarray, rng: np.random.Generator | None = None) -> None:
        """Start new episodes in the envs ``idx``, drawing from ``rng`` (default: the core's)."""
        self.reset_groups([(idx, self.rng if rng is None else rng)])

    def reset_groups(self, groups: Sequence[tuple[np.ndarray, np.random.Generator]]) -> None:
        """Start new episodes in several groups of envs, group g's drawn from its own generator.

        Each generator sees exactly the draws :meth:`reset_idx` on its group alone would make
        (targets, starts, then the bit to flip where a start equals its target); the rest runs
        once for all groups.
        """
        groups = [(np.asarray(idx, dtype=np.int64), rng) for idx, rng in groups if len(idx)]
        if not groups:
            return
        n = self.n_bits
        idx = np.concatenate([g for g, _ in groups])
        draws = [
            (
                rng.integers(0, 2, size=(g.size, n), dtype=np.int8),
                rng.integers(0, 2, size=(g.size, n), dtype=np.int8),
            )
            for g, rng in groups
        ]
        target = np.concatenate([t for t, _ in draws])
        noise = np.concatenate([z for _, z in draws])
        free = self._cols[None, :] < self.m[idx, None]
        if self.rest_bits == "zeros":
            target = np.where(free, target, 0).astype(np.int8)
        start = np.where(free, noise, target).astype(np.int8)
        same = (start == target).all(axis=1)
        if same.any():
            offset = 0
            for g, rng in groups:
                rows = offset + np.flatnonzero(same[offset : offset + g.size])
                offset += g.size
                if rows.size:
                    j = (rng.random(rows.size) * self.m[idx[rows]]).astype(np.int64)
                    start[rows, j] ^= 1
        self.current[idx] = start
        self.target[idx] = target
        self.t[idx] = 0
        self.distance[idx] = (start != target).sum(axis=1)
        self.touched[idx] = False

    def obs(self, rows: np.ndarray | None = None) -> np.ndarray:
        """Observations of every env (or of the envs ``rows``): current, target [, xor]."""
        cur = self.current if rows is None else self.current[rows]
        tgt = self.target if rows is None else self.target[rows]
        parts = [cur, tgt]
        if self.xor_features:
            parts.append(cur ^ tgt)
        return np.concatenate(parts, axis=1).astype(np.float32)

    def step(
        self, actions: np.ndarray, idx: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Flip one bit in each env (or only in envs ``idx``); return (reward, terminated,
        truncated) for those envs."""
        a = np.asarray(actions, dtype=np.int64).reshape(-1)
        rows = np.arange(a.shape[0]) if idx is None else idx
        self.current[rows, a] ^= 1
        self.touched[rows, a] = True
        self.t[rows] += 1
        reached = (self.current[rows] == self.target[rows]).all(axis=1)
        reward = np.where(reached, 0.0, -1.0).astype(np.float32)
        truncated = (self.t[rows] >= self.max_steps) & ~reached
        return reward, reached, truncated


class BitFlipEnv(OneCoreEnv):
    """A single Bit-Flipping env (plain ``gymnasium.Env``), sharing :class:`BitFlipCore`."""

    metadata = {"render_modes": ["ansi"]}

    def __init__(
        self,
        n_bits: int = 12,
        m: int = 12,
        max_steps: int | None = None,
        xor_features: bool = True,
        render_mode: str | None = None,
        rest_bits: str = "zeros",
    ):
        if not 1 <= m <= n_bits:
            raise UTSDError(f"bitflip: m={m} must lie in 1..{n_bits}")
        self.n_bits, self.m = n_bits, int(m)
        self.max_steps = max_steps or n_bits
        self.xor_features = xor_features
        self.rest_bits = _check_rest_bits(rest_bits)
        self.render_mode = render_mode
        self.observation_space = spaces.Box(
            0.0, 1.0, (n_bits * (3 if xor_features else 2),), dtype=np.float32
        )
        self.action_space = spaces.Discrete(n_bits)
        self._core: BitFlipCore | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._core = BitFlipCore(
            self.n_bits,
            np.array([self.m]),
            self.max_steps,
            self.np_random,
            self.xor_features,
            self.rest_bits,
        )
        self._core.reset_idx(np.array([0]))
        return self._core.obs()[0], {"distance": int(self._core.distance[0])}

    def render(self):
        if self._core is None:
            return ""
        c, g = self._core.current[0], self._core.target[0]
        return f"current {''.join(map(str, c))}\ntarget  {''.join(map(str, g))}"


class BitFlipVecEnv(CoreVecEnv):
    """A natively batched SB3 ``VecEnv`` of Bit-Flipping envs with per-env m and auto-reset."""

    def __init__(self, family: BitFlipFamily, thetas: Sequence[Theta], seed: int | None = None):
        self.family = family
        m = np.array([int(family.validate(t, bounds="any")[0]) for t in thetas], dtype=np.int64)
        core = family.make_core(m, np.random.default_rng(seed))
        super().__init__(core, len(m), family.observation_space, family.action_space)

    def set_thetas(self, thetas: Sequence[Theta]) -> np.ndarray:
        """Give every env a new m (one θ per env) and start new episodes."""
        m = np.array([int(self.family.validate(t, bounds="any")[0]) for t in thetas])
        if m.shape[0] != self.num_envs:
            raise UTSDError(f"expected {self.num_envs} θ, got {m.shape[0]}")
        self.core.m[:] = m
        return self.reset()

    def seed(self, seed: int | None = None) -> list[int | None]:
        self.core.rng = np.random.default_rng(seed)
        return [seed] * self.num_envs


class BitFlipPopulationVec(CorePopulationVec):
    """Every member's Bit-Flipping envs in one :class:`BitFlipCore` of K × E rows; member i's
    episodes draw from its own stream, in the order its own ``BitFlipVecEnv`` would."""

    def __init__(self, family: BitFlipFamily, groups: Sequence[tuple[Sequence[Theta], int]]):
        self.family = family
        self.size = len(groups)
        self.n_envs = len(groups[0][0])
        if any(len(thetas) != self.n_envs for thetas, _ in groups):
            raise UTSDError("every population member needs the same number of envs")
        self.obs_dim = int(np.prod(family.observation_space.shape))
        m = np.array(
            [int(family.validate(t, bounds="any")[0]) for thetas, _ in groups for t in thetas],
            dtype=np.int64,
        )
        self.rngs = [np.random.default_rng(seed) for _, seed in groups]
        self.core = family.make_core(m, self.rngs[0])
        self._rows = np.arange(self.size * self.n_envs).reshape(self.size, self.n_envs)

    def _reset_member(self, i: int) -> None:
        self.core.reset_idx(self._rows[i], self.rngs[i])

    def reset(self) -> np.ndarray:
        for i in range(self.size):
            self._reset_member(i)
        return self.core.obs().reshape(self.size, self.n_envs, self.obs_dim)

    def set_thetas(self, member: int, thetas: Sequence[Theta]) -> np.ndarray:
        m = np.array([int(self.family.validate(t, bounds="any")[0]) for t in thetas])
        if m.shape[0] != self.n_envs:
            raise UTSDError(f"expected {self.n_envs} θ, got {m.shape[0]}")
        self.core.m[self._rows[member]] = m
        self._reset_member(member)
        return self.core.obs(self._rows[member])

    def _restart(self, rows: np.ndarray, owners: np.ndarray, members: np.ndarray) -> None:
        # a member's envs reset from its own stream, as its own vec env
        self.core.reset_groups(
            [(rows[owners == j], self.rngs[members[j]]) for j in np.unique(owners)]
        )
