"""Vectorized envs of families (stable-baselines3's ``VecEnv`` API): the default
``DummyVecEnv`` of single envs, and :class:`CoreVecEnv` over a natively batched numpy state.

The core family interface in :mod:`utsd.domains.base` does not import stable-baselines3; only
this module does.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from utsd.errors import UTSDError

if TYPE_CHECKING:
    from utsd.domains.base import EnvFamily, Theta


class ThetaDummyVecEnv(DummyVecEnv):
    """A ``DummyVecEnv`` of a family's single envs whose θ can be changed in place."""

    def __init__(self, family: EnvFamily, thetas: Sequence[Theta], seed: int | None = None):
        self.family = family
        self.thetas = list(thetas)
        self._rng = np.random.default_rng(seed)
        super().__init__([(lambda t=t: family.make_env(t)) for t in self.thetas])
        self.seed(int(self._rng.integers(2**31 - 1)))

    def set_thetas(self, thetas: Sequence[Theta]) -> np.ndarray:
        """Rebuild every sub-env for new θ and return the reset observations."""
        thetas = self.family.validate_many(thetas, bounds="any")
        if len(thetas) != self.num_envs:
            raise UTSDError(f"expected {self.num_envs} θ, got {len(thetas)}")
        for env in self.envs:
            env.close()
        self.thetas = thetas
        self.envs = [self.family.make_env(t) for t in thetas]
        self.seed(int(self._rng.integers(2**31 - 1)))
        return self.reset()

    def step_arrays(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[int, np.ndarray]]:
        """``step(actions)`` as arrays: observations (reset where an episode ended), rewards,
        done flags, time-limit flags (truncated, not terminated) and each ended env's terminal
        observation. The same sub-env calls in the same order as ``step`` (so the same
        trajectories, tested), without the deep copy of every info dict that ``step_wait``
        makes per call, about a sixth of a Box2D student's env time. Discrete actions go to
        the env as Python ints, which gymnasium's action check takes faster than numpy ones;
        an env compares them by value."""
        n = self.num_envs
        obs = np.empty((n, *self.observation_space.shape), dtype=self.observation_space.dtype)
        rewards = np.empty(n, dtype=np.float32)
        dones = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        ended: dict[int, np.ndarray] = {}
        discrete = isinstance(self.action_space, spaces.Discrete)
        for i, env in enumerate(self.envs):
            o, rewards[i], term, trunc, _ = env.step(int(actions[i]) if discrete else actions[i])
            if term or trunc:
                dones[i], truncated[i] = True, trunc and not term
                ended[i] = o
                o, self.reset_infos[i] = env.reset()
            obs[i] = o
        return obs, rewards, dones, truncated, ended


class CoreVecEnv(VecEnv):
    """An SB3 ``VecEnv`` over a family's batched numpy state ``core``, with auto-reset.

    The core holds every env's state in arrays and offers ``reset_idx(rows)``,
    ``step(actions) -> (reward, terminated, truncated)`` (arrays over envs), ``obs(rows=None)``
    and the step counters ``t``. A finished episode's info has ``terminal_observation``,
    ``TimeLimit.truncated``, ``is_success`` (terminated: reaching the goal) and SB3's
    ``episode``. Subclasses build the core and implement ``set_thetas`` and ``seed``.
    """

    def __init__(self, core: Any, num_envs: int, observation_space, action_space):
        self.core = core
        self.render_mode = None
        super().__init__(num_envs, observation_space, action_space)
        self._actions: np.ndarray | None = None
        self._returns = np.zeros(num_envs)

    def reset(self) -> np.ndarray:
        self.core.reset_idx(np.arange(self.num_envs))
        self._returns[:] = 0.0
        return self.core.obs()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        core = self.core
        reward, term, trunc = core.step(self._actions)
        self._returns += reward
        done = term | trunc
        obs = core.obs()
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        idx = np.flatnonzero(done)
        if idx.size:
            for i in idx:
                infos[i] = {
                    "terminal_observation": obs[i].copy(),
                    "TimeLimit.truncated": bool(trunc[i]),
                    "is_success": bool(term[i]),
                    "episode": {"r": float(self._returns[i]), "l": int(core.t[i])},
                }
            core.reset_idx(idx)
            self._returns[idx] = 0.0
            obs[idx] = core.obs(idx)
        return obs, reward, done, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name)] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        raise AttributeError(f"{type(self).__name__} has no per-env method {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))
