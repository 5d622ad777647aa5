"""The stable-baselines3 student backend (``sb3``): any SB3 algorithm behind the Student protocol.

The algorithm is a name of :data:`ALGORITHMS` or any SB3-compatible class as ``module:Class``;
the spec's hyper-parameters are checked against its constructor (:func:`check_sb3_spec`).

One model and one vectorized env live for the whole training sequence. ``learn(θ, steps)`` moves
every sub-env to θ in place (``set_thetas``), hands the fresh observations to the model and calls
``model.learn(steps, reset_num_timesteps=False)``, so optimizer state, replay buffers and
schedules carry over from task to task, as they do for a student trained on a curriculum.
"""

from __future__ import annotations

import importlib
import inspect
import math
from typing import Any

import numpy as np
import torch

from utsd.domains.base import EnvFamily, Theta
from utsd.errors import UTSDError, unknown_name
from utsd.students.backends import StudentBackend
from utsd.students.base import Student
from utsd.students.spec import OWN_KEYS, StudentSpec

#: Algorithm names the SB3 backend knows; any SB3-compatible class also works as ``module:Class``.
ALGORITHMS = {
    "ppo": "stable_baselines3:PPO",
    "a2c": "stable_baselines3:A2C",
    "dqn": "stable_baselines3:DQN",
    "sac": "stable_baselines3:SAC",
    "td3": "stable_baselines3:TD3",
    "ddpg": "stable_baselines3:DDPG",
}
#: Hyper-parameters that are probabilities or discount factors.
UNIT_INTERVAL = {
    "gamma",
    "gae_lambda",
    "exploration_fraction",
    "exploration_initial_eps",
    "exploration_final_eps",
    "tau",
}
#: SB3 constructor arguments a spec may not set (utsd owns them).
RESERVED = {
    "policy",
    "env",
    "seed",
    "policy_kwargs",
    "verbose",
    "device",
    "tensorboard_log",
    "_init_setup_model",
    "learning_rate",
}


def resolve_algorithm(algo: str) -> type:
    """Return the SB3 algorithm class for a registry name or ``module:Class``."""
    target = ALGORITHMS.get(algo.lower()) if ":" not in algo else algo
    if target is None:
        raise unknown_name("algorithm", algo, list(ALGORITHMS))
    module, _, attr = target.partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise UTSDError(f"cannot import algorithm {algo!r}: {exc}") from None


def algorithm_params(cls: type) -> dict[str, inspect.Parameter]:
    """The constructor arguments of an SB3 algorithm that a spec may set."""
    return {
        k: p
        for k, p in inspect.signature(cls.__init__).parameters.items()
        if k not in RESERVED and k != "self" and p.kind is p.POSITIONAL_OR_KEYWORD
    }


def check_sb3_hyper(algo: str, hyper: dict[str, Any]) -> None:
    """Every key is a constructor argument of ``algo`` of the right type, else
    :class:`UTSDError` naming it."""
    params = algorithm_params(resolve_algorithm(algo))
    for key, val in hyper.items():
        if key not in params:
            raise UTSDError(
                f"unknown student key {key!r} for {algo}; valid keys: "
                f"{', '.join(sorted(set(OWN_KEYS) | set(params)))}"
            )
        default = params[key].default
        # Trust a float annotation over an int default (SB3's DQN: max_grad_norm: float = 10).
        if (
            "float" in str(params[key].annotation)
            and isinstance(default, int)
            and not isinstance(default, bool)
        ):
            default = float(default)
        if isinstance(default, bool):
            ok = isinstance(val, bool)
        elif isinstance(default, int):
            ok = isinstance(val, int) and not isinstance(val, bool)
        elif isinstance(default, float):
            ok = isinstance(val, (int, float)) and not isinstance(val, bool)
        elif isinstance(default, str):
            ok = isinstance(val, str)
        else:
            ok = True
        if not ok:
            raise UTSDError(
                f"student key {key}={val!r} for {algo}: expected a "
                f"{type(default).__name__} like {default!r}"
            )
        if isinstance(val, float) and not math.isfinite(val):
            raise UTSDError(f"student key {key}={val!r} for {algo} must be finite")
        if key in UNIT_INTERVAL and isinstance(val, (int, float)) and not 0.0 <= val <= 1.0:
            raise UTSDError(f"student key {key}={val!r} for {algo} must lie in [0, 1]")


def check_sb3_spec(family: EnvFamily, spec: StudentSpec) -> None:
    """Raise :class:`UTSDError` unless the SB3 backend can build ``spec``."""
    check_sb3_hyper(spec.algo, dict(spec.hyper))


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
        check_sb3_spec(family, spec)
        cls = resolve_algorithm(spec.algo)
        rng = np.random.default_rng(spec.seed)
        # Pre-training draws one Domain-Randomized task per sub-env.
        thetas = [family.sample(rng) for _ in range(spec.n_envs)]
        self.vec = family.make_vec(thetas, seed=int(rng.integers(2**31 - 1)))
        kwargs = dict(spec.hyper)
        try:
            self.model = cls(
                "MlpPolicy",
                self.vec,
                learning_rate=spec.lr,
                seed=spec.seed,
                device=device,
                policy_kwargs={"net_arch": list(spec.net)},
                verbose=0,
                **kwargs,
            )
        except (ValueError, TypeError, AssertionError) as exc:
            raise UTSDError(f"cannot build student {spec.to_string()}: {exc}") from None
        if spec.explore_steps is not None:
            if not hasattr(self.model, "exploration_schedule"):
                raise UTSDError(
                    f"student key explore_steps: {spec.algo} has no ε-greedy exploration"
                )
            self.model.exploration_schedule = AbsoluteLinearEpsilon(
                self.model,
                self.model.exploration_initial_eps,
                self.model.exploration_final_eps,
                spec.explore_steps,
            )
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
    def act(self, obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            actions, _ = self.model.policy.predict(obs, deterministic=True)
        return actions

    @property
    def has_value(self) -> bool:
        policy = self.model.policy
        return hasattr(policy, "predict_values") or hasattr(policy, "q_net")

    def value(self, obs: np.ndarray) -> np.ndarray:
        """V(s) (actor-critic) or max_a Q(s, a) (DQN-style), for regret estimates."""
        policy = self.model.policy
        if not self.has_value:
            return super().value(obs)
        with torch.no_grad():
            t = policy.obs_to_tensor(obs)[0]
            out = (
                policy.predict_values(t)
                if hasattr(policy, "predict_values")
                else policy.q_net(t).max(dim=1).values
            )
        return out.cpu().numpy().reshape(-1)

    # ----------------------------------------------------------------- persistence
    def save(self, path: str) -> None:
        self.model.save(path, exclude=["exploration_schedule"])

    def load(self, path: str) -> None:
        """Load the weights of a model saved by :meth:`save` into this student."""
        self.model.set_parameters(path, exact_match=True, device=self.model.device)

    def state_fingerprint(self) -> float:
        """Sum of all policy parameters (a cheap check that training changed the weights)."""
        return float(sum(p.detach().double().sum() for p in self.model.policy.parameters()))


SB3_BACKEND = StudentBackend(
    "sb3",
    check=check_sb3_spec,
    make_student=SB3Student,
    description="stable-baselines3: any algorithm (PPO, DQN, A2C, SAC, ...), one student each",
)
