"""Domain Randomization: θ uniform over the teacher's range, whatever the student does."""

from __future__ import annotations

from typing import Any

import numpy as np

from utsd.domains.base import EnvFamily
from utsd.teachers.base import Teacher


class DRTeacher(Teacher):
    """Draws each θ uniformly from the teacher range with the sequence's own generator."""

    name = "dr"

    def __init__(self, family: EnvFamily):
        self.family = family

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        return self.family.encode(self.family.sample(self.ctx.rng))
