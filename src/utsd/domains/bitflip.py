"""Bit-Flipping (Andrychowicz et al. 2017), parameterized by the number of free bits m.

Task m ∈ {1..n}: the first m bits of the start and target vectors are uniformly random, the
other n − m bits are equal in both: zero (``rest_bits="zeros"``, the default) or random
(``rest_bits="random"``); the student flips one bit per step, gets
reward −1 per step and 0 on the step that reaches the target, which ends the episode; at most
``max_steps`` (= n) steps. Start and target always differ: if the draw makes them equal, one
random free bit of the start is flipped.

Observation: current ‖ target ‖ (current ⊕ target), as float32 in {0, 1}. The ⊕ block is the
calibration choice documented in docs/results.md: without it no SB3 student learned the task,
with or without a curriculum. ``rest_bits="zeros"`` is the calibrated default too: with random
rest bits the default PPO student did not master m ≥ 5 along the human sequence 1..12, with
zero rest bits it does, while direct training on m = 12 still mostly fails (docs/results.md,
"Bit-Flipping calibration").

Normalized score of one episode (``bitflip_score``): with d the initial Hamming distance, a
success after k flips has return R = −(k − 1), the optimum is R* = −(d − 1) and a failure gives
R_min = −max_steps, so s = (R − R_min) / (R* − R_min) = (max_steps − k + 1) / (max_steps − d + 1):
1 when the student flips exactly the differing bits, 0 when it never reaches the target.

Everything is batched in numpy: one :class:`BitFlipVecEnv` holds many envs, each with its own
m, so training and evaluation never create one Python env per episode.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from utsd.domains.base import EnvFamily, OneCoreEnv, PolicyFn, RolloutResult, Theta
from utsd.domains.population_vec import CorePopulationVec
from utsd.domains.vector import CoreVecEnv
from utsd.errors import UTSDError

REST_BITS = ("random", "zeros")


def _check_rest_bits(rest_bits: str) -> str:
    if rest_bits not in REST_BITS:
        raise UTSDError(f"bitflip: rest_bits={rest_bits!r} must be one of: {', '.join(REST_BITS)}")
    return rest_bits


def bitflip_score(
    lengths: np.ndarray, successes: np.ndarray, distances: np.ndarray, max_steps: int
) -> np.ndarray:
    """Normalized episode score s = (max_steps − k + 1) / (max_steps − d + 1) on success, else 0.

    ``lengths`` = k (flips taken), ``distances`` = d (initial Hamming distance, ≥ 1).
    """
    k = np.asarray(lengths, dtype=float)
    d = np.asarray(distances, dtype=float)
    s = (max_steps - k + 1.0) / (max_steps - d + 1.0)
    return np.where(np.asarray(successes, bool), np.clip(s, 0.0, 1.0), 0.0)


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
        core = BitFlipCore(
            family.n_bits,
            m,
            family.max_steps,
            np.random.default_rng(seed),
            family.xor_features,
            family.rest_bits,
        )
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
        self.core = BitFlipCore(
            family.n_bits, m, family.max_steps, self.rngs[0], family.xor_features, family.rest_bits
        )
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


class BitFlipFamily(EnvFamily):
    """The Bit-Flipping family: θ = (m,), the number of free bits, in 1..n_bits.

    ``rest_bits`` says what the n − m non-free bits hold (equal in start and target): ``"zeros"``
    (default) or ``"random"``; ``xor_features`` appends current ⊕ target to the observation.
    """

    name = "bitflip"
    integer_theta = True

    def __init__(
        self,
        n_bits: int = 12,
        max_steps: int | None = None,
        xor_features: bool = True,
        rest_bits: str = "zeros",
    ):
        if n_bits < 1:
            raise UTSDError(f"bitflip: n_bits={n_bits} must be ≥ 1")
        self.n_bits = int(n_bits)
        self.max_steps = int(max_steps or n_bits)
        if self.max_steps < 1:
            raise UTSDError(f"bitflip: max_steps={max_steps} must be ≥ 1")
        self.xor_features = bool(xor_features)
        self.rest_bits = _check_rest_bits(rest_bits)
        self._obs_space = spaces.Box(
            0.0, 1.0, (self.n_bits * (3 if xor_features else 2),), dtype=np.float32
        )
        self._act_space = spaces.Discrete(self.n_bits)
        self._teacher_space = spaces.Discrete(self.n_bits)

    @property
    def teacher_action_space(self) -> spaces.Discrete:
        """Action a ∈ {0..n−1} picks m = a + 1."""
        return self._teacher_space

    @property
    def theta_low(self) -> np.ndarray:
        return np.array([1.0])

    @property
    def theta_high(self) -> np.ndarray:
        return np.array([float(self.n_bits)])

    @property
    def observation_space(self) -> spaces.Box:
        return self._obs_space

    @property
    def action_space(self) -> spaces.Discrete:
        return self._act_space

    def decode(self, action: Any) -> Theta:
        a = np.asarray(action)
        if a.size != 1 or not np.allclose(a, np.round(a)):
            raise UTSDError(
                f"bitflip: teacher action {action!r} must be one integer in 0..{self.n_bits - 1}"
            )
        a = int(np.round(a).reshape(-1)[0])
        if not 0 <= a < self.n_bits:
            raise UTSDError(f"bitflip: teacher action {a} is outside 0..{self.n_bits - 1}")
        return np.array([float(a + 1)])

    def encode(self, theta: Theta) -> int:
        return int(self.validate(theta)[0]) - 1

    def mutate(self, theta: Theta, rng: np.random.Generator) -> Theta:
        """±1 free bit, reflected at the ends of 1..n."""
        m = int(self.validate(theta)[0])
        step = 1 if rng.random() < 0.5 else -1
        if not 1 <= m + step <= self.n_bits:
            step = -step
        return np.array([float(min(max(m + step, 1), self.n_bits))])

    def test_set(self) -> list[Theta]:
        return [np.array([float(m)]) for m in range(1, self.n_bits + 1)]

    def human_sequence(self) -> list[Theta]:
        return [np.array([float(m)]) for m in range(1, self.n_bits + 1)]

    def make_env(self, theta: Theta) -> BitFlipEnv:
        m = int(self.validate(theta, bounds="any")[0])
        return BitFlipEnv(
            self.n_bits, m, self.max_steps, self.xor_features, rest_bits=self.rest_bits
        )

    def make_vec(self, thetas: Sequence[Theta], seed: int | None = None) -> BitFlipVecEnv:
        return BitFlipVecEnv(self, thetas, seed)

    def make_population_vec(
        self, groups: Sequence[tuple[Sequence[Theta], int]]
    ) -> BitFlipPopulationVec:
        return BitFlipPopulationVec(self, groups)

    def rollout(
        self, policy: PolicyFn, thetas: Sequence[Theta], episodes: int, seed: int
    ) -> RolloutResult:
        """All episodes of all θ in one batch; extras: ``distance`` (d) and ``distinct_bits``."""
        thetas = self.validate_many(thetas, bounds="any")
        if episodes < 1:
            raise UTSDError(f"episodes={episodes} must be ≥ 1")
        m = np.repeat([int(t[0]) for t in thetas], episodes)
        core = BitFlipCore(
            self.n_bits,
            m,
            self.max_steps,
            np.random.default_rng(seed),
            self.xor_features,
            self.rest_bits,
        )
        n = m.shape[0]
        core.reset_idx(np.arange(n))
        distance = core.distance.copy()
        returns = np.zeros(n)
        lengths = np.zeros(n, dtype=np.int64)
        successes = np.zeros(n, dtype=bool)
        alive = np.ones(n, dtype=bool)
        while alive.any():
            idx = np.flatnonzero(alive)
            actions = np.asarray(policy(core.obs()[idx])).reshape(-1)
            reward, term, trunc = core.step(actions, idx)
            returns[idx] += reward
            lengths[idx] += 1
            successes[idx] = term
            alive[idx[term | trunc]] = False
        shape = (len(thetas), episodes)
        touched = core.touched.sum(axis=1)
        return RolloutResult(
            thetas,
            returns.reshape(shape),
            lengths.reshape(shape),
            successes.reshape(shape),
            extras={"distance": distance.reshape(shape), "distinct_bits": touched.reshape(shape)},
        )

    def score(self, result: RolloutResult) -> np.ndarray:
        s = bitflip_score(
            result.lengths, result.successes, result.extras["distance"], self.max_steps
        )
        return s.mean(axis=1)

    measure_names = ("episode length / max_steps", "distinct bits flipped / n_bits")

    def behavior(self, result: RolloutResult) -> np.ndarray:
        """Mean episode length and mean number of distinct bits flipped, each in [0, 1].

        Together they tell a policy that solves the task in d flips from one that wanders
        (long episodes) and one that toggles the same few bits (long, but few distinct bits).
        """
        length = result.lengths.mean(axis=1) / self.max_steps
        distinct = result.extras["distinct_bits"].mean(axis=1) / self.n_bits
        return np.clip(np.stack([length, distinct], axis=1), 0.0, 1.0)
