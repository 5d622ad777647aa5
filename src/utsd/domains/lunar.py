"""Lunar-Lander (paper §"Lunar-Lander Domain"), parameterized by the engine powers θ = (MEP, SEP).

Li & Varakantham (AAAI 2024) train students on gymnasium's Lunar Lander (Brockman et al. 2016)
whose main engine power MEP and side engine power SEP the teacher sets: θ ∈ [10, 18] × [1, 6]
for training, H = 12 environments of 25k student steps each, and a test set drawn uniformly
from the wider [8, 22] × [0, 8], out of distribution on purpose. Where the paper is silent we
chose as follows.

**Units of θ.** MEP and SEP are gymnasium's ``MAIN_ENGINE_POWER`` and ``SIDE_ENGINE_POWER``
literally (stock 13 and 0.6), so the stock env is θ = (13, 0.6), outside the teacher range in
SEP: a literal SEP ∈ [1, 6] is 1.7–10× the stock side power. That is the natural reading of
the paper and the one that learns faster. Measured by the issue's author (tuned SB3 PPO, θ
uniform over the teacher range, 20 test θ): literal SEP gives ~17% landings after 319k steps
and ~85% after 958k; SEP/10 (a stock-like [0.1, 0.6]) ~1% and ~62%; SEP = 0 (no attitude
control) is nearly unsolvable. A weak main engine is the other hard edge: gymnasium's heuristic
controller lands 8/8 episodes at (14, 3.5), (18, 1) and (18, 6) but 1/8 at (10, 1) and (10, 6)
and none at MEP = 8 (our measurement, 8 episodes per θ).

**Per-instance powers.** The stock env reads the powers from module globals; our
:class:`~utsd.domains.lunar_env.ThetaLunarLander` swaps its own in for each ``step``/``reset``
and restores them in a ``finally``, so envs of different θ coexist in one process.

**Success** is the env's ``info["is_success"]``, never ``terminated`` (a crash terminates too):
the lander came to rest (Box2D put it to sleep) without its body touching the ground, inside
the screen, with its centre between the flags (|x| ≤ 0.2). Coming to rest elsewhere is
``landed`` (in the rollout's extras), not a success.

**Normalized score** of an episode with return R: s = clip((R − R₀) / (R* − R₀), 0, 1) with R* =
200 (gymnasium's "solved" return) and R₀ = −200, about the mean return of a uniformly random
policy on the stock env (our measurement: −179 discrete over 217 episodes, −206 continuous over
89), and s = 0 for an episode that crashed (a crash is a failure however good its approach). The
score of θ is the mean over episodes. It rewards getting close before a student ever lands
(hovering near the pad scores ~0.4–0.7) and only landings reach ~1; raw returns would be useless
as a mean, since spinning landers with strong side engines reach returns near −3700, and random
returns vary from −100 to −850 across the test range, hence one fixed R₀.

**Evaluation**: 20 greedy episodes per validation and test θ (``configs/lunar/family.yaml``),
episodes up to 1000 steps: a measurement of 6 validation + 20 test θ is 520 episodes, up to
520k env steps for a student that hovers until the time limit, so fewer episodes than
Bit-Flipping's 100. The default validation set (until a QD set is given) is a 3 × 2 grid of
cell centres over the teacher range, not the test set, which lies outside it.

**Action modes.** ``LunarFamily()`` is discrete (4 actions: PPO, DQN, A2C);
``LunarFamily(continuous=True)`` (``--domain-opt continuous=true``) is gymnasium's continuous
Lunar Lander (2 throttles: SAC, PPO, TD3). The family's ``default`` population follows the
mode: ``configs/lunar/populations/default.yaml`` (discrete) or ``continuous.yaml``.

**Test set**: 20 θ uniform over [8, 22] × [0, 8] from seed :data:`TEST_SEED`, written to
``configs/lunar/test_set.json`` by :func:`write_test_set` (``python -m utsd.domains.lunar
[PATH]``) and read by :meth:`LunarFamily.test_set` (regenerated from the seed where the file is
absent).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from utsd.domains.base import EnvFamily, PolicyFn, RolloutResult, Theta
from utsd.domains.defaults import FamilyDefaults
from utsd.domains.lunar_env import MAX_EPISODE_STEPS, ThetaLunarLander, make_lunar_env
from utsd.errors import UTSDError

#: The teacher's range of (MEP, SEP) (paper).
TEACHER_LOW, TEACHER_HIGH = np.array([10.0, 1.0]), np.array([18.0, 6.0])
#: The range the test set is drawn from (paper), and every θ the family accepts.
TEST_LOW, TEST_HIGH = np.array([8.0, 0.0]), np.array([22.0, 8.0])
TEST_SEED, TEST_SIZE = 2024, 20
TEST_SET_FILE = "test_set.json"
#: Score anchors: R* = gymnasium's "solved" return, R₀ = a random policy's return (stock θ).
SOLVED_RETURN, RANDOM_RETURN = 200.0, -200.0
#: ACCEL's edit: a Gaussian step of this fraction of each θ range.
MUTATION_SCALE = 0.05
#: The human-designed sequence, easy to hard. Easy = a strong main engine (the descent is easy
#: to stop; the heuristic controller lands every episode at MEP = 18) with a moderate side
#: engine (attitude correctable without over-spinning); hard = a main engine near its weakest
#: (MEP = 10) and side engines at either edge (1: sluggish attitude control, 6: twitchy).
HUMAN_SEQUENCE = (
    (18.0, 3.5),
    (17.0, 3.5),
    (16.0, 3.0),
    (16.0, 4.5),
    (15.0, 2.5),
    (14.0, 5.0),
    (14.0, 2.0),
    (13.0, 5.5),
    (12.0, 1.5),
    (11.0, 6.0),
    (10.0, 1.0),
    (10.0, 6.0),
)


def lunar_score(returns: np.ndarray, crashed: np.ndarray | None = None) -> np.ndarray:
    """Per-episode normalized score clip((R − R₀) / (R* − R₀), 0, 1), R* = 200, R₀ = −200, and 0
    for an episode that crashed: a crash is a failure however good the approach was (a free
    fall would otherwise score about 0.22, a crash after a good approach about 0.6)."""
    r = np.asarray(returns, dtype=float)
    score = np.clip((r - RANDOM_RETURN) / (SOLVED_RETURN - RANDOM_RETURN), 0.0, 1.0)
    return score if crashed is None else np.where(np.asarray(crashed, bool), 0.0, score)


def make_test_set(seed: int = TEST_SEED, size: int = TEST_SIZE) -> list[Theta]:
    """``size`` θ uniform over the test range [8, 22] × [0, 8], rounded to 4 decimals."""
    rng = np.random.default_rng(seed)
    return [np.round(t, 4) for t in rng.uniform(TEST_LOW, TEST_HIGH, size=(size, 2))]


def write_test_set(path: str | Path, seed: int = TEST_SEED, size: int = TEST_SIZE) -> Path:
    """Write the test set (:func:`make_test_set`) with its seed and range as JSON."""
    path = Path(path)
    data = {
        "domain": "lunar",
        "seed": seed,
        "low": TEST_LOW.tolist(),
        "high": TEST_HIGH.tolist(),
        "generator": "numpy.random.default_rng(seed).uniform(low, high, (size, 2)), 4 decimals",
    }
    head = json.dumps(data, indent=1)[:-2]  # without the closing brace: θ follow, one a line
    rows = ",\n".join(f"  {json.dumps(t.tolist())}" for t in make_test_set(seed, size))
    path.write_text(f'{head},\n "thetas": [\n{rows}\n ]\n}}\n')
    return path


class LunarFamily(EnvFamily):
    """Lunar Lander with θ = (main engine power, side engine power); see the module docstring.

    ``continuous`` selects gymnasium's continuous action mode (SAC, PPO, TD3) instead of the
    four discrete actions (PPO, DQN, A2C).
    """

    name = "lunar"

    def __init__(self, continuous: bool = False):
        if not isinstance(continuous, bool):
            raise UTSDError(f"lunar: continuous={continuous!r} must be true or false")
        self.continuous = continuous
        probe = ThetaLunarLander(continuous=continuous)
        self._obs_space, self._act_space = probe.observation_space, probe.action_space
        probe.close()
        self._teacher_space = spaces.Box(
            TEACHER_LOW.astype(np.float32), TEACHER_HIGH.astype(np.float32), dtype=np.float32
        )

    def defaults(self) -> FamilyDefaults:
        """``configs/lunar/family.yaml``; in continuous mode the ``default`` population is
        ``populations/continuous.yaml`` (the discrete one holds DQN, which needs 4 actions)."""
        base = super().defaults()
        if not self.continuous:
            return base
        cached = self.__dict__.get("_continuous_defaults")
        if cached is None:
            try:
                data, _ = base.population("continuous")
            except UTSDError:  # no config folder: nothing to swap in
                data = None
            pops = dict(base.populations)
            if data is not None:
                pops["default"] = data
            cached = dataclasses.replace(base, populations=pops)
            self.__dict__["_continuous_defaults"] = cached
        return cached

    # ----------------------------------------------------------------- parameter space
    @property
    def teacher_action_space(self) -> spaces.Box:
        """A Box over the teacher range (float32); an action is θ itself."""
        return self._teacher_space

    @property
    def theta_low(self) -> np.ndarray:
        return TEACHER_LOW.copy()

    @property
    def theta_high(self) -> np.ndarray:
        return TEACHER_HIGH.copy()

    def accepted_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The test range [8, 22] × [0, 8], which contains the teacher range."""
        return TEST_LOW.copy(), TEST_HIGH.copy()

    def decode(self, action: Any) -> Theta:
        """Clip a teacher action (MEP, SEP) to the teacher range and validate it."""
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise UTSDError(f"lunar: teacher action {action!r} is not numeric") from None
        if a.size != 2:
            raise UTSDError(f"lunar: teacher action {action!r} must be two numbers (MEP, SEP)")
        if not np.all(np.isfinite(a)):
            raise UTSDError(f"lunar: teacher action {action!r} is not finite")
        return self.validate(np.clip(a.reshape(-1), TEACHER_LOW, TEACHER_HIGH))

    def encode(self, theta: Theta) -> np.ndarray:
        return np.asarray(self.validate(theta), dtype=np.float32)

    def mutate(self, theta: Theta, rng: np.random.Generator) -> Theta:
        """θ plus N(0, (0.05 · range)²) per coordinate (σ = 0.4 MEP, 0.25 SEP), clipped to the
        teacher range."""
        theta = self.validate(theta, bounds="any")
        step = rng.normal(0.0, MUTATION_SCALE * (TEACHER_HIGH - TEACHER_LOW))
        return np.clip(theta + step, TEACHER_LOW, TEACHER_HIGH)

    def test_set(self) -> list[Theta]:
        """The 20 θ of ``configs/lunar/test_set.json`` (or :func:`make_test_set` without it)."""
        cached = self.__dict__.get("_test_set")
        if cached is None:
            folder = self.defaults().config_dir
            path = None if folder is None else Path(folder) / TEST_SET_FILE
            if path is not None and path.is_file():
                try:
                    raw = json.loads(path.read_text())["thetas"]
                except (ValueError, KeyError, TypeError) as exc:
                    raise UTSDError(f"{path}: not a lunar test set ({exc})") from None
                cached = [self.validate(t, bounds="any") for t in raw]
            else:
                cached = make_test_set()
            self.__dict__["_test_set"] = cached
        return [t.copy() for t in cached]

    def default_validation_set(self) -> list[Theta]:
        """Cell centres of a 3 × 2 grid over the teacher range: MEP 11.33, 14, 16.67 × SEP
        2.25, 4.75 (the test set lies outside the teacher range, so it is not reused here)."""
        meps = TEACHER_LOW[0] + (np.arange(3) + 0.5) * (TEACHER_HIGH[0] - TEACHER_LOW[0]) / 3
        seps = TEACHER_LOW[1] + (np.arange(2) + 0.5) * (TEACHER_HIGH[1] - TEACHER_LOW[1]) / 2
        return [np.array([m, s]) for m in meps for s in seps]

    def human_sequence(self) -> list[Theta]:
        return [np.array(t) for t in HUMAN_SEQUENCE]

    # ----------------------------------------------------------------- student environments
    @property
    def observation_space(self) -> gym.Space:
        return self._obs_space

    @property
    def action_space(self) -> gym.Space:
        return self._act_space

    def make_env(self, theta: Theta) -> gym.Env:
        mep, sep = self.validate(theta, bounds="any")
        return make_lunar_env(mep, sep, continuous=self.continuous)

    def rollout(
        self, policy: PolicyFn, thetas: Sequence[Theta], episodes: int, seed: int
    ) -> RolloutResult:
        """Every episode of every θ in lockstep, one policy call per step on the live episodes.

        Like the default rollout (success only from ``info["is_success"]``), and it records the
        extras the behaviour measures need: ``main_fraction`` and ``side_fraction`` (engine
        firings per step), ``final_x`` (horizontal position on the last step), ``landed`` (at
        rest anywhere) and ``crashed``.
        """
        thetas = self.validate_many(thetas, bounds="any")
        if episodes < 1:
            raise UTSDError(f"episodes={episodes} must be ≥ 1")
        envs = [
            ThetaLunarLander(t[0], t[1], continuous=self.continuous)
            for t in thetas
            for _ in range(episodes)
        ]
        n = len(envs)
        seeds = np.random.default_rng(seed).integers(0, 2**31 - 1, size=n)
        obs = np.stack([env.reset(seed=int(s))[0] for env, s in zip(envs, seeds)])
        returns = np.zeros(n)
        lengths = np.zeros(n, dtype=np.int64)
        successes = np.zeros(n, dtype=bool)
        alive = np.ones(n, dtype=bool)
        while alive.any():
            idx = np.flatnonzero(alive)
            actions = np.asarray(policy(obs[idx]))
            for j, i in enumerate(idx):
                a = actions[j] if self.continuous else int(actions[j])
                o, r, term, _, info = envs[i].step(a)
                obs[i] = o
                returns[i] += r
                lengths[i] += 1
                if term or lengths[i] >= MAX_EPISODE_STEPS:
                    alive[i] = False
                    successes[i] = bool(info.get("is_success", False))
        stats = [env.stats for env in envs]
        for env in envs:
            env.close()
        shape = (len(thetas), episodes)
        steps = np.maximum(lengths, 1)
        extras = {
            "main_fraction": np.array([s["main_firings"] for s in stats]) / steps,
            "side_fraction": np.array([s["side_firings"] for s in stats]) / steps,
            "final_x": np.array([s["last_x"] for s in stats]),
            "landed": np.array([s["landed"] for s in stats]),
            "crashed": np.array([s["crashed"] for s in stats]),
        }
        return RolloutResult(
            thetas,
            returns.reshape(shape),
            lengths.reshape(shape),
            successes.reshape(shape),
            extras={k: v.reshape(shape) for k, v in extras.items()},
        )

    def score(self, result: RolloutResult) -> np.ndarray:
        """Mean of :func:`lunar_score` over each θ's episodes (a crash scores 0)."""
        return lunar_score(result.returns, result.extras.get("crashed")).mean(axis=1)

    # ----------------------------------------------------------------- behaviour measures (QD)
    measure_names = ("episode length / 1000", "main-engine firings / step", "|x| at the end")

    @property
    def measure_bounds(self) -> list[tuple[float, float]]:
        return [(0.0, 1.0)] * 3

    def behavior(self, result: RolloutResult) -> np.ndarray:
        """Mean episode length (landing or crash time; 1 = hovering to the time limit), mean
        main-engine firings per step (fuel) and mean |x| at the end (horizontal drift at
        touchdown; ≥ 1 means it left the screen), each clipped to [0, 1].

        Rollouts of the base-class default lack these extras, so they are required here.
        """
        missing = [k for k in ("main_fraction", "final_x") if k not in result.extras]
        if missing:
            raise UTSDError(f"lunar: behavior needs the rollout extras {', '.join(missing)}")
        length = result.lengths.mean(axis=1) / MAX_EPISODE_STEPS
        fuel = result.extras["main_fraction"].mean(axis=1)
        drift = np.abs(result.extras["final_x"]).mean(axis=1)
        return np.clip(np.stack([length, fuel, drift], axis=1), 0.0, 1.0)


if __name__ == "__main__":  # python -m utsd.domains.lunar [PATH]: (re)write the test set
    import sys

    default = Path(__file__).resolve().parents[3] / "configs" / "lunar" / TEST_SET_FILE
    print(write_test_set(sys.argv[1] if len(sys.argv) > 1 else default))
