"""The default vectorized env of a family: stable-baselines3's ``DummyVecEnv`` of single envs.

Imported only where a vector env is built from single envs (the core family interface in
:mod:`utsd.domains.base` does not import stable-baselines3).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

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
        thetas = [self.family.validate(t, bounds="any") for t in thetas]
        if len(thetas) != self.num_envs:
            raise UTSDError(f"expected {self.num_envs} θ, got {len(thetas)}")
        for env in self.envs:
            env.close()
        self.thetas = thetas
        self.envs = [self.family.make_env(t) for t in thetas]
        self.seed(int(self._rng.integers(2**31 - 1)))
        return self.reset()
