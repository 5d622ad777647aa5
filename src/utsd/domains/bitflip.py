"""Bit-Flipping (Andrychowicz et al. 2017), parameterized by the number of free bits m.

Task m ∈ {1..n}: the first m bits of the start and target vectors are uniformly random, the
other n − m bits are equal in both: zero (``rest_bits="zeros"``, the default) or random
(``rest_bits="random"``); the student flips one bit per step, gets
reward −1 per step and 0 on the step that reaches the target, which ends the episode; at most
``max_steps`` (= n) steps. Start and target always differ: if the draw makes them equal, one
random free bit of the start is flipped.

Observation: current ‖ target ‖ (current ⊕ target), as float32 in {0, 1}. The ⊕ block is the
calibration choice documented in docs/results.md ("Bit-Flipping calibration"): without it the
default PPO student mastered no m beyond 1 along the human sequence (3 of 3 seeds; 0.00 on
m = 12), with it 4 of 5 seeds master every m. ``rest_bits="zeros"`` is the calibrated default
too: with random rest bits the default PPO student did not master m ≥ 5 along the human
sequence 1..12, with zero rest bits it does, while direct training on m = 12 still mostly
fails (docs/results.md, "Bit-Flipping calibration").

Normalized score of one episode (``bitflip_score``): with d the initial Hamming distance, a
success after k flips has return R = −(k − 1), the optimum is R* = −(d − 1) and a failure gives
R_min = −max_steps, so s = (R − R_min) / (R* − R_min) = (max_steps − k + 1) / (max_steps − d + 1):
1 when the student flips exactly the differing bits, 0 when it never reaches the target.

Everything is batched in numpy (the envs are in :mod:`utsd.domains.bitflip_vec`): one
:class:`BitFlipVecEnv` holds many envs, each with its own m, so training and evaluation never
create one Python env per episode.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from utsd.domains.base import EnvFamily, PolicyFn, RolloutResult, Theta
from utsd.domains.bitflip_vec import (
    BitFlipCore,
    BitFlipEnv,
    BitFlipPopulationVec,
    BitFlipVecEnv,
    _check_rest_bits,
)
from utsd.errors import UTSDError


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
        if not isinstance(xor_features, (bool, np.bool_)):
            raise UTSDError(f"bitflip: xor_features={xor_features!r} must be true or false")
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

    def make_core(self, m: np.ndarray, rng: np.random.Generator) -> BitFlipCore:
        """The batched Bit-Flipping state of one env per entry of ``m``, with this family's
        settings (shared by :meth:`rollout` and :class:`BitFlipVecEnv`)."""
        return BitFlipCore(self.n_bits, m, self.max_steps, rng, self.xor_features, self.rest_bits)

    def rollout(
        self, policy: PolicyFn, thetas: Sequence[Theta], episodes: int, seed: int
    ) -> RolloutResult:
        """All episodes of all θ in one batch; extras: ``distance`` (d) and ``distinct_bits``."""
        thetas = self.validate_many(thetas, bounds="any")
        if episodes < 1:
            raise UTSDError(f"episodes={episodes} must be ≥ 1")
        m = np.repeat([int(t[0]) for t in thetas], episodes)
        core = self.make_core(m, np.random.default_rng(seed))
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
