"""A utsd teacher inside a training loop that is not utsd's.

- :class:`TeacherEnv` and :class:`TeacherVecEnv` (gymnasium): the env of the teacher's current
  θ, built from an :class:`~utsd.domains.EnvFamily` or a ``make_env(theta)``; every B student
  steps a validation pass measures the user's policy, tells the teacher and switches θ;
- :mod:`utsd.integrations.sb3`: ``TeacherCallback`` and ``TeacherSB3VecEnv`` for any
  stable-baselines3 algorithm (imported on its own, so these envs need no SB3 import);
- :class:`TeacherLoop`: the counting and measuring they share, over an ask/tell session.

docs/integrations.md compares the routes (wrapper, callback, ask/tell).
"""

from __future__ import annotations

from utsd.integrations.envs import TeacherEnv, TeacherVecEnv
from utsd.integrations.loop import OwnEnvFamily, TeacherLoop

__all__ = ["OwnEnvFamily", "TeacherEnv", "TeacherLoop", "TeacherVecEnv"]
