"""A family of a user's own, written against the public API only, with a 2-D continuous θ.

"Reach": a point on a line starts at 0 and must reach a goal at distance θ₀ ∈ [1, 3] moving θ₁ ∈
[0.5, 1.5] per step (left, stay, right), within 8 steps; below −1 it crashes. Success is the
env's own ``info["is_success"]``: a crash terminates the episode too, and is no success. The
family has no config folder: its calibrated settings (a tiny protocol) come from ``defaults()``
in code. Every teacher runs on it, and every student backend that applies (SB3's PPO, DQN and
A2C; the batched PPO through the default population env built from ``make_env``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from utsd.domains import EnvFamily, FamilyDefaults, RolloutResult, register_family
from utsd.experiments.run import RunConfig, execute_run
from utsd.experiments.train import TrainConfig, train_teacher
from utsd.students import make_student, parse_spec

LOW, HIGH = np.array([1.0, 0.5]), np.array([3.0, 1.5])
MAX_STEPS = 8


class ReachEnv(gym.Env):
    """Observation (position, goal, step size); actions 0 left, 1 stay, 2 right."""

    def __init__(self, goal: float, step: float):
        self.goal, self.step_size = float(goal), float(step)
        self.observation_space = spaces.Box(-10.0, 10.0, (3,), dtype=np.float32)
        self.action_space = spaces.Discrete(3)

    def _obs(self) -> np.ndarray:
        return np.array([self.x, self.goal, self.step_size], dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = 0.0, 0
        return self._obs(), {}

    def step(self, action):
        self.x += (int(action) - 1) * self.step_size
        self.t += 1
        if self.x < -1.0:  # a crash: the episode terminates, and the env says nothing of success
            return self._obs(), -1.0, True, False, {}
        success = abs(self.x - self.goal) <= self.step_size / 2
        truncated = not success and self.t >= MAX_STEPS
        return self._obs(), (1.0 if success else -0.1), success, truncated, {"is_success": success}


class ReachFamily(EnvFamily):
    name = "reach"

    teacher_action_space = spaces.Box(LOW.astype(np.float32), HIGH.astype(np.float32))
    theta_low, theta_high = LOW, HIGH
    observation_space = spaces.Box(-10.0, 10.0, (3,), dtype=np.float32)
    action_space = spaces.Discrete(3)

    def defaults(self) -> FamilyDefaults:
        small = {"net": [16], "n_envs": 2}
        return FamilyDefaults(
            mdp={"budget": 128, "horizon": 3, "eval_episodes": 4},
            students={
                "ppo": {**small, "n_steps": 32, "batch_size": 32, "n_epochs": 1},
                "a2c": {**small, "n_steps": 8},
                "dqn": {"net": [16], "n_envs": 1, "learning_starts": 32},
            },
            references=("ppo@0", "ppo@128"),
            populations={
                "default": {
                    "train": [{"algo": "ppo"}, {"algo": "ppo", "lr": 1e-3}],
                    "heldout": [{"algo": "ppo", "net": [8]}],
                }
            },
        )

    def decode(self, action):
        return self.validate(np.clip(np.asarray(action, dtype=float).reshape(-1), LOW, HIGH))

    def encode(self, theta):
        return np.asarray(self.validate(theta), dtype=np.float32)

    def mutate(self, theta, rng):
        return np.clip(self.validate(theta) + rng.normal(0.0, 0.1, 2), LOW, HIGH)

    def test_set(self):
        return [np.array([1.0, 1.0]), np.array([2.0, 1.0]), np.array([3.0, 1.5])]

    def make_env(self, theta):
        goal, step = self.validate(theta, bounds="any")
        return ReachEnv(goal, step)

    def score(self, result: RolloutResult) -> np.ndarray:
        return result.successes.mean(axis=1)


register_family("reach", ReachFamily)
HUMAN = [[1.0, 1.0], [2.0, 1.0], [3.0, 1.5]]


@pytest.fixture
def family():
    return ReachFamily()


def test_success_comes_from_the_env_not_from_termination(family):
    crash = family.rollout(lambda obs: np.zeros(len(obs), dtype=int), family.test_set(), 2, 0)
    assert crash.lengths.max() <= 2  # every episode crashed (terminated) within two steps
    assert crash.successes.sum() == 0 and family.score(crash).tolist() == [0.0, 0.0, 0.0]
    right = family.rollout(lambda obs: np.full(len(obs), 2), family.test_set(), 2, 0)
    assert family.score(right).tolist() == [1.0, 1.0, 1.0]


def test_theta_is_validated(family):
    from utsd.errors import UTSDError

    for bad, needle in (([1.0], "shape"), ([np.nan, 1.0], "finite"), ([5.0, 1.0], "outside")):
        with pytest.raises(UTSDError, match=needle):
            family.validate(bad)


@pytest.mark.parametrize(
    "student, backend", [("ppo", "sb3"), ("a2c", "sb3"), ("dqn", "sb3"), ("ppo", "batched")]
)
def test_every_student_backend_learns_and_is_measured(family, student, backend):
    spec = parse_spec(student, family.student_defaults).with_seed(0)
    s = make_student(family, spec, backend)
    assert s.learn(np.array([2.0, 1.0]), 64) >= 64
    scores = s.evaluate(family.test_set(), 3, 0)
    assert scores.shape == (3,) and np.all((scores >= 0) & (scores <= 1))


def _run(tmp_path, teacher, **kwargs):
    cfg = RunConfig(domain="reach", teacher=teacher, student="ppo", seed=1, **kwargs)
    summary = execute_run(cfg, str(tmp_path / teacher), progress=False)
    assert 1 <= summary["sequence_length"] <= 3
    for theta in summary["sequence"]:
        assert (
            len(theta) == 2
            and np.all(np.asarray(theta) >= LOW - 1e-9)
            and np.all(np.asarray(theta) <= HIGH + 1e-9)
        )
    return summary


@pytest.mark.parametrize("teacher", ["dr", "plr", "accel", "alp-gmm"])
def test_non_learning_teachers_design_sequences_in_the_teacher_range(tmp_path, teacher):
    _run(tmp_path, teacher)


def test_human_sequence_is_given_explicitly(tmp_path):
    summary = _run(tmp_path, "human", teacher_options={"sequence": HUMAN})
    assert summary["sequence"] == HUMAN[: summary["sequence_length"]]


@pytest.mark.parametrize(
    "teacher, backend",
    [
        ("meta", "sb3"),
        ("single-task", "sb3"),
        ("paired", "sb3"),
        ("minimax", "sb3"),
        ("meta", "batched"),
    ],
)
def test_learning_teachers_train_and_then_teach(tmp_path, teacher, backend):
    out = tmp_path / f"train-{teacher}-{backend}"
    options = {"updates_per_episode": 2} if teacher in ("meta", "single-task") else {}
    result = train_teacher(
        TrainConfig(
            domain="reach",
            teacher=teacher,
            episodes=2,
            workers=1,
            student_backend=backend,
            batch_students=2,
            teacher_options=options,
        ),
        str(out),
        progress=False,
    )
    assert result["episodes_done"] == 2
    summary = _run(tmp_path, teacher, teacher_checkpoint=str(out))
    assert summary["teacher"] == teacher
