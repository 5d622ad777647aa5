"""The stable-baselines3 student backend: any SB3 algorithm behind the Student protocol.

One model and one vectorized env live for the whole training sequence. ``learn(θ, steps)`` moves
every sub-env to θ in place (``set_thetas``), hands the fresh observations to the model and calls
``model.learn(steps, reset_num_timesteps=False)``, so optimizer state, replay buffers and
schedules carry over from task to task, as they do for a student trained on a curriculum.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from utsd.domains.base import EnvFamily, PolicyFn, Theta
from utsd.errors import UTSDError
from utsd.students.base import Student
from utsd.students.spec import StudentSpec, resolve_algorithm


class AbsoluteLinearEpsilon:
    """ε-greedy schedule over the student's whole life, not over one ``learn`` call.

    SB3 computes ε from the progress of the current ``learn`` call, which restarts for every
    task of a sequence; this reads the model's absolute step counter instead.
    """

    def __init__(self, model: Any, start: float, end: float, steps: int):
        self.model, self.start, self.end, self.steps = model, start, end, steps

    def __call__(self, _progress_remaining: float) -> float:
        frac = min(1.0, self.model.num_timesteps / self.steps)
        return self.start + frac * (self.end - self.start)


class SB3Student(Student):
    """A student backed by a stable-baselines3 algorithm (PPO, DQN, A2C, SAC, ...)."""

    def __init__(self, family: EnvFamily, spec: StudentSpec, device: str = "cpu"):
        self.family = family
        self.spec = spec
        cls = resolve_algorithm(spec.algo)
        rng = np.random.default_rng(spec.seed)
        # Pre-training draws one Domain-Randomized task per sub-env.
        thetas = [family.sample(rng) for _ in range(spec.n_envs)]
        self.vec = family.make_vec(thetas, seed=int(rng.integers(2**31 - 1)))
        kwargs = dict(spec.hyper)
        try:
            self.model = cls(
                "MlpPolicy", self.vec, learning_rate=spec.lr, seed=spec.seed, device=device,
                policy_kwargs={"net_arch": list(spec.net)}, verbose=0, **kwargs)
        except (ValueError, TypeError, AssertionError) as exc:
            raise UTSDError(f"cannot build student {spec.to_string()}: {exc}") from None
        if spec.explore_steps is not None:
            if not hasattr(self.model, "exploration_schedule"):
                raise UTSDError(f"student key explore_steps: {spec.algo} has no ε-greedy "
                                "exploration")
            self.model.exploration_schedule = AbsoluteLinearEpsilon(
                self.model, self.model.exploration_initial_eps,
                self.model.exploration_final_eps, spec.explore_steps)
        self._fresh_obs = True
        if spec.pretrain > 0:
            self._learn(spec.pretrain)

    # ----------------------------------------------------------------- training
    def learn(self, theta: Theta, steps: int) -> int:
        if not isinstance(steps, (int, np.integer)) or steps < 0:
            raise UTSDError(f"learn: steps={steps!r} must be a non-negative integer")
        theta = self.family.validate(theta, bounds="any")
        obs = self.vec.set_thetas([theta] * self.vec.num_envs)
        self.model._last_obs = obs
        self.model._last_episode_starts = np.ones(self.vec.num_envs, dtype=bool)
        return self._learn(int(steps)) if steps else 0

    def _learn(self, steps: int) -> int:
        before = self.model.num_timesteps
        self.model.learn(total_timesteps=steps, reset_num_timesteps=False, progress_bar=False)
        return self.model.num_timesteps - before

    @property
    def steps_trained(self) -> int:
        return int(self.model.num_timesteps)

    # ----------------------------------------------------------------- acting
    def policy(self) -> PolicyFn:
        policy = self.model.policy

        def act(obs: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                actions, _ = policy.predict(obs, deterministic=True)
            return actions

        return act

    def value_fn(self):
        """V(s) (actor-critic) or max_a Q(s, a) (DQN-style) as a batched function, for regret
        estimates; ``None`` where the algorithm has neither."""
        policy = self.model.policy
        if hasattr(policy, "predict_values"):
            def value(obs: np.ndarray) -> np.ndarray:
                with torch.no_grad():
                    t = policy.obs_to_tensor(obs)[0]
                    return policy.predict_values(t).cpu().numpy().reshape(-1)
            return value
        if hasattr(policy, "q_net"):
            def value(obs: np.ndarray) -> np.ndarray:
                with torch.no_grad():
                    t = policy.obs_to_tensor(obs)[0]
                    return policy.q_net(t).max(dim=1).values.cpu().numpy().reshape(-1)
            return value
        return None

    # ----------------------------------------------------------------- persistence
    def save(self, path: str) -> None:
        self.model.save(path, exclude=["exploration_schedule"])

    def state_fingerprint(self) -> float:
        """Sum of all policy parameters (a cheap check that training changed the weights)."""
        return float(sum(p.detach().double().sum() for p in self.model.policy.parameters()))


STUDENT_BACKENDS = ("sb3", "batched")


def check_student_backend(family: EnvFamily, spec: StudentSpec, backend: str) -> None:
    """Raise :class:`UTSDError` unless ``backend`` can build ``spec`` for ``family``."""
    if backend not in STUDENT_BACKENDS:
        raise UTSDError(f"unknown student backend {backend!r}; choose one of: "
                        f"{', '.join(STUDENT_BACKENDS)}")
    if backend == "batched":
        from utsd.students.batched import check_batched_spec

        check_batched_spec(family, spec)


def make_student(family: EnvFamily, spec: StudentSpec, backend: str = "sb3") -> Student:
    """Build a student for ``family`` from ``spec``.

    ``backend="batched"``: utsd's own population-batched PPO or DQN (students/batched.py),
    here as a population of one; build one with :func:`~utsd.students.batched.make_population`
    to train many.
    """
    check_student_backend(family, spec, backend)
    if backend == "batched":
        from utsd.students.batched import make_population

        return make_population(family, spec, [spec.seed]).member(0)
    return SB3Student(family, spec)

