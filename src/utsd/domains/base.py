"""The EnvFamily protocol: a parameterized environment family (the UPOMDP's Θ).

A family knows its parameter space Θ, how a teacher's action maps to a θ, how to build
vectorized student environments for many θ at once, how to run a batched evaluation rollout, and
how to turn raw returns into a normalized score in [0, 1] (1 = optimal).

θ is always a 1-D ``numpy`` float array of length ``theta_dim`` inside utsd; families with integer
parameters round and check them in :meth:`EnvFamily.validate`.

The core a family must implement is small: the θ space (``teacher_action_space``, ``theta_low``,
``theta_high``, ``decode``, ``encode``), ``mutate``, ``test_set``, ``make_env``, the student's
spaces and ``score``. Its calibrated settings come from ``defaults()`` (the domain's config
folder ``configs/<name>/``, see :mod:`utsd.domains.defaults`). The batched interface
(``make_vec``, ``make_population_vec``, ``rollout``) is optional: its defaults step single
``make_env`` envs, and families that step natively in numpy override it.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from utsd.domains.defaults import FamilyDefaults, find_config_dir
from utsd.errors import UTSDError

Theta = np.ndarray
#: A batched policy: observations ``(N, *obs_shape)`` -> actions ``(N, *act_shape)``.
PolicyFn = Callable[[np.ndarray], np.ndarray]


class OneCoreEnv(gym.Env):
    """A ``gymnasium.Env`` over a natively batched core that holds one env (``self._core``,
    built by the subclass's ``reset``; None before). ``step`` steps it with one discrete action;
    the episode terminates only on success (Bit-Flipping, mazes), so ``info["is_success"]`` is
    the termination flag."""

    _core: Any = None

    def step(self, action):
        if self._core is None:
            raise RuntimeError("call reset() before step()")
        reward, term, trunc = self._core.step(np.array([int(action)]))
        info = {"is_success": bool(term[0])}
        return self._core.obs()[0], float(reward[0]), bool(term[0]), bool(trunc[0]), info


@dataclass
class RolloutResult:
    """Per-episode outcomes of a batched evaluation rollout.

    Arrays have shape ``(len(thetas), episodes)``. ``extras`` holds family-specific per-episode
    arrays of the same shape (e.g. Bit-Flipping's initial Hamming distance), used by
    :meth:`EnvFamily.score` and by behaviour measures for the QD validation set.
    """

    thetas: list[Theta]
    returns: np.ndarray
    lengths: np.ndarray
    successes: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)


class EnvFamily(abc.ABC):
    """A parameterized environment family. Subclass it to bring your own domain."""

    #: Registry name (``bitflip``, ``lunar``, ...); also the name of the config folder.
    name: str = "family"
    #: The domain's config folder; ``None`` looks up ``<name>/`` in the user's config folder
    #: (``--config-dir``, ``$UTSD_CONFIG_DIR``), then in the configs shipped with utsd
    #: (:func:`~utsd.domains.defaults.find_config_dir`).
    config_dir: str | None = None

    def defaults(self) -> FamilyDefaults:
        """The domain's calibrated settings (``config_dir/family.yaml``; cached).

        Override to give them in code (a family without a config folder).
        """
        cached = self.__dict__.get("_defaults")
        if cached is None:
            folder = self.config_dir or find_config_dir(self.name)
            cached = FamilyDefaults.from_folder(None if folder is None else Path(folder))
            self.__dict__["_defaults"] = cached
        return cached

    # ----------------------------------------------------------------- parameter space
    @property
    @abc.abstractmethod
    def teacher_action_space(self) -> gym.Space:
        """The teacher's action space; :meth:`decode` maps its elements to θ."""

    @property
    @abc.abstractmethod
    def theta_low(self) -> np.ndarray:
        """Lower bound of the teacher's range of θ (inclusive)."""

    @property
    @abc.abstractmethod
    def theta_high(self) -> np.ndarray:
        """Upper bound of the teacher's range of θ (inclusive)."""

    @property
    def theta_dim(self) -> int:
        return int(np.asarray(self.theta_low).shape[0])

    #: True where θ takes integer values only (Bit-Flipping's m).
    integer_theta: bool = False

    def validate(self, theta: Any, *, bounds: str = "teacher") -> Theta:
        """Return θ as a float array, or raise :class:`UTSDError` naming the problem.

        ``bounds="teacher"`` checks the teacher's range; ``bounds="any"`` checks the wider range
        the family accepts at all (e.g. out-of-distribution test θ).
        """
        try:
            arr = np.asarray(theta, dtype=np.float64).reshape(-1) if np.ndim(theta) <= 1 else None
        except (TypeError, ValueError):
            raise UTSDError(f"{self.name}: θ={theta!r} is not numeric") from None
        if arr is None or arr.shape != (self.theta_dim,):
            raise UTSDError(
                f"{self.name}: θ={theta!r} has the wrong shape; expected {self.theta_dim} value(s)"
            )
        if not np.all(np.isfinite(arr)):
            raise UTSDError(f"{self.name}: θ={theta!r} is not finite")
        if self.integer_theta:
            if not np.allclose(arr, np.round(arr)):
                raise UTSDError(f"{self.name}: θ={theta!r} must be integer")
            arr = np.round(arr)
        low, high = self.bounds(bounds)
        if np.any(arr < low - 1e-9) or np.any(arr > high + 1e-9):
            raise UTSDError(
                f"{self.name}: θ={self.theta_to_json(arr)} is outside the range "
                f"[{self.theta_to_json(low)}, {self.theta_to_json(high)}]"
            )
        return arr

    def validate_many(self, thetas: Sequence[Any], *, bounds: str = "teacher") -> list[Theta]:
        """:meth:`validate` of every θ, checked as one array (rollouts validate a hundred θ per
        evaluation); on any problem it falls back to :meth:`validate` θ by θ, so the error names
        the first bad θ exactly as :meth:`validate` would."""
        d = self.theta_dim
        try:
            arr = np.asarray(thetas, dtype=np.float64)
            if arr.ndim == 1 and d == 1:
                arr = arr.reshape(-1, 1)
            low, high = self.bounds(bounds)
            ok = (
                arr.ndim == 2
                and arr.shape[1] == d
                and bool(np.all(np.isfinite(arr)))
                and (not self.integer_theta or bool(np.allclose(arr, np.round(arr))))
            )
            if ok and self.integer_theta:
                arr = np.round(arr)
            ok = ok and not (np.any(arr < low - 1e-9) or np.any(arr > high + 1e-9))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            return [self.validate(t, bounds=bounds) for t in thetas]
        return list(arr)

    def bounds(self, which: str = "teacher") -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of the teacher range or of every θ the family accepts."""
        if which == "teacher":
            return np.asarray(self.theta_low, float), np.asarray(self.theta_high, float)
        return self.accepted_bounds()

    def accepted_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Widest range of θ the family can build (defaults to the teacher range)."""
        return np.asarray(self.theta_low, float), np.asarray(self.theta_high, float)

    @abc.abstractmethod
    def decode(self, action: Any) -> Theta:
        """Map a teacher action to θ (validated)."""

    @abc.abstractmethod
    def encode(self, theta: Theta) -> Any:
        """Map θ to the teacher action that decodes to it (inverse of :meth:`decode`)."""

    def sample(self, rng: np.random.Generator) -> Theta:
        """Draw θ uniformly from the teacher range (Domain Randomization)."""
        low, high = self.bounds("teacher")
        if self.integer_theta:
            return rng.integers(low.astype(int), high.astype(int) + 1).astype(float)
        return rng.uniform(low, high)

    @abc.abstractmethod
    def mutate(self, theta: Theta, rng: np.random.Generator) -> Theta:
        """A small random edit of θ that stays in the teacher range (ACCEL)."""

    @abc.abstractmethod
    def test_set(self) -> list[Theta]:
        """θ of the held-out test environments used to measure generalization."""

    def default_validation_set(self) -> list[Theta]:
        """The validation set of ``--validation default``: the set file that ``validation:`` in
        the domain's ``family.yaml`` names (built by ``utsd validation-set`` for the family's
        default settings), else — no such key, or a family built with other settings — the test
        set."""
        path = self.defaults().validation_path
        if path is None:
            return self.test_set()
        from utsd.validation.store import load_default_set  # the validation layer is above

        thetas = load_default_set(path, self)
        return self.test_set() if thetas is None else thetas

    def draw_theta(self, theta: Theta, ax: Any) -> None:
        """Draw the environment of θ on a matplotlib ``Axes``. Optional: where a family
        implements it (:attr:`can_draw`), ``utsd report`` pictures the designed sequences."""
        raise UTSDError(f"{self.name} does not draw its environments (it has no draw_theta)")

    @property
    def can_draw(self) -> bool:
        """Whether this family implements :meth:`draw_theta`."""
        return type(self).draw_theta is not EnvFamily.draw_theta

    def human_sequence(self) -> list[Theta]:
        """The human-designed training sequence (the ``fixed`` teacher's default)."""
        raise UTSDError(f"{self.name} defines no human-designed sequence; give one explicitly")

    def student_defaults(self, algo: str) -> dict[str, Any]:
        """Calibrated student settings for this family and algorithm (a spec overrides them):
        ``defaults().students[algo]``."""
        return self.defaults().student_defaults(algo)

    def theta_to_json(self, theta: Theta) -> Any:
        """θ as a JSON value: a scalar for 1-D families, a list otherwise."""
        arr = np.asarray(theta, dtype=float).reshape(-1)
        vals = [int(round(v)) if self.integer_theta else float(v) for v in arr]
        return vals[0] if len(vals) == 1 else vals

    # ----------------------------------------------------------------- student environments
    @property
    @abc.abstractmethod
    def observation_space(self) -> gym.Space:
        """The student's observation space (shared by every θ)."""

    @property
    @abc.abstractmethod
    def action_space(self) -> gym.Space:
        """The student's action space (shared by every θ)."""

    @abc.abstractmethod
    def make_env(self, theta: Theta) -> gym.Env:
        """One plain ``gymnasium.Env`` for θ."""

    # ----------------------------------------------------------------- batched interface
    def make_vec(self, thetas: Sequence[Theta], seed: int | None = None):
        """A vectorized env (stable-baselines3's ``VecEnv`` API) with one sub-env per θ,
        supporting ``set_thetas``.

        The default builds a :class:`~utsd.domains.vector.ThetaDummyVecEnv` of single envs;
        natively batched families override it.
        """
        from utsd.domains.vector import ThetaDummyVecEnv

        return ThetaDummyVecEnv(self, self.validate_many(thetas, bounds="any"), seed)

    @property
    def steps_natively(self) -> bool:
        """True where the family steps a whole student population in one batched state (it
        overrides :meth:`make_population_vec`), which makes lockstep training pay."""
        return type(self).make_population_vec is not EnvFamily.make_population_vec

    def make_population_vec(self, groups: Sequence[tuple[Sequence[Theta], int]]):
        """Envs for a batched student population: member i gets one env per θ of
        ``groups[i][0]`` and the random stream seeded by ``groups[i][1]``
        (:class:`~utsd.domains.population_vec.PopulationVecEnv`).

        The default steps one :meth:`make_vec` per member; natively batched families override
        it with one batched state for all members.
        """
        from utsd.domains.population_vec import PopulationVecEnv

        return PopulationVecEnv(self, groups)

    def rollout(
        self, policy: PolicyFn, thetas: Sequence[Theta], episodes: int, seed: int
    ) -> RolloutResult:
        """Run ``episodes`` episodes on every θ, all in lockstep, with one policy call per step.

        The default steps a list of single envs; natively batched families override it. An
        episode is a success only where the env says so in ``info["is_success"]`` on its last
        step (a crash terminates an episode too, and is no success).
        """
        thetas = self.validate_many(thetas, bounds="any")
        envs = [self.make_env(t) for t in thetas for _ in range(episodes)]
        n = len(envs)
        rng = np.random.default_rng(seed)
        seeds = rng.integers(0, 2**31 - 1, size=n)
        obs = np.stack([env.reset(seed=int(s))[0] for env, s in zip(envs, seeds)])
        returns = np.zeros(n)
        lengths = np.zeros(n, dtype=np.int64)
        successes = np.zeros(n, dtype=bool)
        alive = np.ones(n, dtype=bool)
        while alive.any():
            actions = policy(obs)
            for i in np.flatnonzero(alive):
                o, r, term, trunc, info = envs[i].step(actions[i])
                obs[i] = o
                returns[i] += r
                lengths[i] += 1
                if term or trunc:
                    alive[i] = False
                    successes[i] = bool(info.get("is_success", False))
        for env in envs:
            env.close()
        shape = (len(thetas), episodes)
        return RolloutResult(
            thetas, returns.reshape(shape), lengths.reshape(shape), successes.reshape(shape)
        )

    @abc.abstractmethod
    def score(self, result: RolloutResult) -> np.ndarray:
        """Normalized score per θ in [0, 1] (1 = optimal), averaged over episodes."""

    # ----------------------------------------------------------------- behaviour measures (QD)
    #: Names of the behaviour measures :meth:`behavior` returns, in order.
    measure_names: tuple[str, ...] = ("success rate", "normalized score")

    @property
    def measure_bounds(self) -> list[tuple[float, float]]:
        """(low, high) of each behaviour measure: the grid of the QD validation archive."""
        return [(0.0, 1.0)] * len(self.measure_names)

    def behavior(self, result: RolloutResult) -> np.ndarray:
        """Behaviour measures per θ, shape ``(len(thetas), len(measure_names))``.

        The QD validation set (m(θ, π) of the paper's QD background) spreads its environments
        over these. The default, success rate and normalized score, works for any family but
        describes performance more than behaviour; families override it with descriptors of
        how the policy acts (Bit-Flipping: episode length and distinct bits flipped).
        """
        return np.stack([result.successes.mean(axis=1), self.score(result)], axis=1)
