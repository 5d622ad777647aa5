"""Regret estimates of a student on one θ, as used by the UED baselines.

PLR⊥ and ACCEL score a level by an estimate of the student's regret on it, computed from
trajectories of the student on that level:

- positive value loss (eq. 1 of the paper; Jiang et al. 2021): the mean over t of the positive
  part of the GAE advantage;
- MaxMC (Jiang et al. 2021, "robust PLR"): the mean over t of the highest return ever seen on
  the level minus the value estimate V(s_t).

The formulas are small pure functions on zero-padded ``(episodes, T)`` arrays with a validity
mask; :func:`collect_trajectories` produces those arrays from any :class:`Student` with a value
function (V for actor-critic students, max_a Q for DQN-style ones) through the family's own
vectorized env, so no family needs a special recording hook.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from utsd.domains.base import Theta
from utsd.errors import UTSDError
from utsd.students.base import Student

#: SB3's defaults for the discount and the GAE λ, used when the student's spec sets neither.
DEFAULT_GAMMA = 0.99
DEFAULT_GAE_LAMBDA = 0.95


@dataclasses.dataclass
class Trajectories:
    """One episode per row, zero-padded to the longest episode.

    ``values[e, t]`` = V(s_t); ``next_values[e, t]`` = V(s_{t+1}), which is 0 after a terminal
    step and V(terminal observation) after a time-limit truncation (the bootstrap SB3 uses).
    """

    rewards: np.ndarray
    values: np.ndarray
    next_values: np.ndarray
    mask: np.ndarray
    returns: np.ndarray
    lengths: np.ndarray

    @property
    def env_steps(self) -> int:
        return int(self.lengths.sum())


def gae(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    mask: np.ndarray,
    gamma: float,
    gae_lambda: float,
) -> np.ndarray:
    """Generalized Advantage Estimation (Schulman et al. 2016), per step of each episode.

    A_t = Σ_{k=t}^{T} (γλ)^{k−t} δ_k with δ_k = r_k + γ V(s_{k+1}) − V(s_k); steps outside
    ``mask`` get 0 and do not contribute.
    """
    rewards, values, next_values = (
        np.asarray(a, dtype=float) for a in (rewards, values, next_values)
    )
    mask = np.asarray(mask, dtype=bool)
    delta = np.where(mask, rewards + gamma * next_values - values, 0.0)
    adv = np.zeros_like(delta)
    running = np.zeros(delta.shape[0])
    for t in range(delta.shape[1] - 1, -1, -1):
        running = np.where(mask[:, t], delta[:, t] + gamma * gae_lambda * running, 0.0)
        adv[:, t] = running
    return adv


def _masked_episode_mean(x: np.ndarray, mask: np.ndarray) -> float:
    """Mean over the valid steps of each episode, then over episodes."""
    mask = np.asarray(mask, dtype=bool)
    counts = mask.sum(axis=1)
    if np.any(counts == 0):
        raise UTSDError("a trajectory has no steps")
    return float(np.mean(np.where(mask, x, 0.0).sum(axis=1) / counts))


def positive_value_loss(advantages: np.ndarray, mask: np.ndarray) -> float:
    """Eq. 1: (1/T) Σ_t max(A_t, 0) for each episode, averaged over episodes."""
    return _masked_episode_mean(np.maximum(np.asarray(advantages, dtype=float), 0.0), mask)


def max_mc(values: np.ndarray, mask: np.ndarray, max_return: float) -> float:
    """MaxMC: (1/T) Σ_t (R_max − V(s_t)) for each episode, averaged over episodes.

    ``max_return`` is the highest episode return ever seen on the level (this evaluation's
    episodes included).
    """
    return _masked_episode_mean(max_return - np.asarray(values, dtype=float), mask)


SCORE_FUNCTIONS = ("positive_value_loss", "max_mc")


def student_discounts(student: Student) -> tuple[float, float]:
    """(γ, λ) from the student's spec, SB3's defaults where it sets neither."""
    hyper = student.spec.hyper
    return (
        float(hyper.get("gamma", DEFAULT_GAMMA)),
        float(hyper.get("gae_lambda", DEFAULT_GAE_LAMBDA)),
    )


def collect_trajectories(
    student: Student, theta: Theta, episodes: int, seed: int, max_env_steps: int = 100_000
) -> Trajectories:
    """Run ``episodes`` greedy episodes of ``student`` on θ, recording rewards and V(s_t).

    The episodes run side by side in one ``family.make_vec`` env; each sub-env is recorded until
    its first episode ends (the auto-reset episodes after it are ignored). The student is not
    trained.
    """
    if not student.has_value:
        raise UTSDError(
            f"student {student.spec.to_string()} has no value function; regret "
            "estimates need V(s) or Q(s, a)"
        )
    value_fn = student.value
    if episodes < 1:
        raise UTSDError(f"regret episodes={episodes} must be ≥ 1")
    vec = student.family.make_vec([theta] * episodes, seed=seed)
    policy = student.policy()
    obs = vec.reset()
    rewards: list[np.ndarray] = []
    values: list[np.ndarray] = []
    bootstrap = np.zeros(episodes)
    lengths = np.zeros(episodes, dtype=np.int64)
    alive = np.ones(episodes, dtype=bool)
    while alive.any():
        values.append(np.where(alive, value_fn(obs), 0.0))
        obs, reward, done, infos = vec.step(np.asarray(policy(obs)))
        rewards.append(np.where(alive, reward, 0.0))
        lengths[alive] += 1
        ended = np.flatnonzero(alive & done)
        for i in ended:
            # SB3 bootstraps a time-limit truncation with V(terminal observation); so do we.
            if infos[i].get("TimeLimit.truncated", False):
                terminal = np.asarray(infos[i]["terminal_observation"])[None]
                bootstrap[i] = float(value_fn(terminal)[0])
        alive[ended] = False
        if len(rewards) * episodes > max_env_steps and alive.any():
            vec.close()
            raise UTSDError(
                f"regret rollout on θ={student.family.theta_to_json(theta)} did not "
                f"end within {max_env_steps} env steps"
            )
    vec.close()
    r = np.stack(rewards, axis=1).astype(float)
    v = np.stack(values, axis=1).astype(float)
    return trajectories_from_steps(r, v, lengths, bootstrap)


def trajectories_from_steps(
    rewards: np.ndarray, values: np.ndarray, lengths: np.ndarray, bootstrap: np.ndarray
) -> Trajectories:
    """Build :class:`Trajectories` from padded per-step rewards and values.

    ``bootstrap[e]`` is V(s_T) after the last step of episode e: 0 when it terminated,
    V(terminal observation) when it was truncated.
    """
    rewards = np.asarray(rewards, dtype=float)
    values = np.asarray(values, dtype=float)
    lengths = np.asarray(lengths, dtype=np.int64)
    steps = np.arange(rewards.shape[1])[None, :]
    mask = steps < lengths[:, None]
    next_values = np.zeros_like(values)
    next_values[:, :-1] = values[:, 1:]
    last = lengths - 1
    next_values[np.arange(len(lengths)), last] = np.asarray(bootstrap, dtype=float)
    next_values = np.where(mask, next_values, 0.0)
    returns = np.where(mask, rewards, 0.0).sum(axis=1)
    return Trajectories(
        np.where(mask, rewards, 0.0),
        np.where(mask, values, 0.0),
        next_values,
        mask,
        returns,
        lengths,
    )


@dataclasses.dataclass
class RegretEstimate:
    """A level's score and what it was computed from."""

    score: float
    max_return: float
    mean_return: float
    env_steps: int


def estimate_regret(
    student: Student,
    theta: Theta,
    episodes: int,
    seed: int,
    score_function: str = "positive_value_loss",
    previous_max_return: float = -np.inf,
) -> RegretEstimate:
    """Score θ for ``student`` by evaluation rollouts only (the student does not train).

    ``previous_max_return`` is the best return seen on θ before (MaxMC keeps it per level).
    """
    if score_function not in SCORE_FUNCTIONS:
        raise UTSDError(
            f"unknown score_function {score_function!r}; choose one of: "
            f"{', '.join(SCORE_FUNCTIONS)}"
        )
    traj = collect_trajectories(student, theta, episodes, seed)
    best = max(float(previous_max_return), float(traj.returns.max()))
    if score_function == "max_mc":
        score = max_mc(traj.values, traj.mask, best)
    else:
        gamma, lam = student_discounts(student)
        adv = gae(traj.rewards, traj.values, traj.next_values, traj.mask, gamma, lam)
        score = positive_value_loss(adv, traj.mask)
    return RegretEstimate(score, best, float(traj.returns.mean()), traj.env_steps)
