"""A training loop that is not utsd's, driven by a utsd teacher through the ask/tell API.

The user brings three things, and utsd sees none of them directly:

- an environment family: "reach the goal" on a line, θ = the goal's distance (1..8). The agent
  starts at 0, moves left or right (an action slips with probability 0.1) and must reach the
  goal within 3·θ steps;
- a student: a tabular Q-learner over the distance still to go, trained by its own loop;
- the measurement: the student's greedy success rate on each validation θ, in [0, 1].

The teacher only picks the next θ and is told the scores. Far goals are hard to discover from
scratch (a random walk rarely gets there in time), near ones teach the values far goals need,
so the order of the training environments matters.

Run it with ``python examples/own_loop.py [--teacher dr|human] [--seed N]``.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import utsd
from utsd.domains import EnvFamily, FamilyDefaults, RolloutResult

MAX_GOAL = 8


class ReachEnv(gym.Env):
    """Observation (position, goal); actions 0 left, 1 right; success at the goal."""

    def __init__(self, goal: int, slip: float = 0.1):
        self.goal, self.slip = int(goal), float(slip)
        self.observation_space = spaces.Box(-10.0, 100.0, (2,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = 0, 0
        return np.array([self.x, self.goal], dtype=np.float32), {}

    def step(self, action):
        move = 1 if int(action) == 1 else -1
        if self.np_random.random() < self.slip:
            move = -move
        self.x, self.t = max(self.x + move, -2), self.t + 1
        success = self.x == self.goal
        truncated = not success and self.t >= 3 * self.goal
        obs = np.array([self.x, self.goal], dtype=np.float32)
        return obs, float(success), success, truncated, {"is_success": success}


class ReachFamily(EnvFamily):
    """θ = the goal's distance, an integer in 1..8; the teacher's action is θ − 1."""

    name = "reach-line"
    integer_theta = True
    teacher_action_space = spaces.Discrete(MAX_GOAL)
    theta_low, theta_high = np.array([1.0]), np.array([float(MAX_GOAL)])
    observation_space = spaces.Box(-10.0, 100.0, (2,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def defaults(self) -> FamilyDefaults:
        # budget: student steps per environment; horizon: at most 8 environments
        return FamilyDefaults(mdp={"budget": 300, "horizon": 8, "eval_episodes": 20})

    def decode(self, action):
        return self.validate([int(np.asarray(action).reshape(-1)[0]) + 1])

    def encode(self, theta):
        return int(self.validate(theta)[0]) - 1

    def mutate(self, theta, rng):
        return self.validate(np.clip(self.validate(theta) + rng.choice([-1, 1]), 1, MAX_GOAL))

    def human_sequence(self):
        return [np.array([float(g)]) for g in range(1, MAX_GOAL + 1)]

    def test_set(self):
        return [np.array([float(g)]) for g in (2, 4, 6, 8)]

    def make_env(self, theta):
        return ReachEnv(int(self.validate(theta, bounds="any")[0]))

    def score(self, result: RolloutResult) -> np.ndarray:
        return result.successes.mean(axis=1)


class QLearner:
    """The user's own student: ε-greedy Q-learning over d = goal − position."""

    def __init__(self, seed: int, lr: float = 0.5, gamma: float = 0.95, epsilon: float = 0.2):
        self.q = np.zeros((MAX_GOAL + 4, 2))
        self.rng = np.random.default_rng(seed)
        self.lr, self.gamma, self.epsilon = lr, gamma, epsilon

    @staticmethod
    def state(obs) -> int:
        return int(np.clip(obs[1] - obs[0], -2, MAX_GOAL + 1)) + 2

    def act(self, obs, greedy: bool = True) -> int:
        q = self.q[self.state(obs)]
        if (not greedy and self.rng.random() < self.epsilon) or q[0] == q[1]:
            return int(self.rng.integers(2))
        return int(np.argmax(q))

    def train(self, env: gym.Env, steps: int) -> None:
        obs, _ = env.reset(seed=int(self.rng.integers(2**31)))
        for _ in range(steps):
            action = self.act(obs, greedy=False)
            nxt, reward, terminated, truncated, _ = env.step(action)
            s, s2 = self.state(obs), self.state(nxt)
            target = reward + (0.0 if terminated else self.gamma * self.q[s2].max())
            self.q[s, action] += self.lr * (target - self.q[s, action])
            obs = nxt
            if terminated or truncated:
                obs, _ = env.reset(seed=int(self.rng.integers(2**31)))

    def success_rate(self, env: gym.Env, episodes: int, seed: int) -> float:
        wins = 0
        for episode in range(episodes):
            obs, _ = env.reset(seed=seed + episode)
            done = False
            while not done:
                obs, _, terminated, truncated, info = env.step(self.act(obs))
                done = terminated or truncated
            wins += bool(info.get("is_success"))
        return wins / episodes


def teach(teacher_name: str, seed: int, verbose: bool = True) -> dict:
    """One sequence designed by ``teacher_name`` for a fresh QLearner; the session summary."""
    family = ReachFamily()
    session = utsd.load_teacher(teacher_name, domain=family).start(seed=seed)
    student = QLearner(seed)
    budget = session.config.budget

    def measure() -> list[float]:
        return [student.success_rate(ReachEnv(int(g)), 20, 1000) for g in session.validation_set]

    session.tell(measure())  # the initial scores, before any training
    while not session.done:
        theta = session.ask()  # θ as a JSON value: here one integer, the goal's distance
        student.train(ReachEnv(int(theta)), budget)
        row = session.tell(measure())
        if verbose:
            print(
                f"step {row['step']}: θ = {theta}, "
                f"mean validation score {row['validation_score']:.2f}"
            )
    summary = session.summary()
    if verbose:
        state = "competent" if session.terminated else "not competent"
        print(f"{teacher_name}: {summary['sequence']} ({state} after {session.t} environments)")
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--teacher", default="dr", help="dr or human (default: dr)")
    parser.add_argument("--seed", type=int, default=0, help="seed (default: 0)")
    args = parser.parse_args()
    teach(args.teacher, args.seed)


if __name__ == "__main__":
    main()
