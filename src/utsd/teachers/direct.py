"""Direct training: every environment is the target task, the hardest θ (no curriculum).

The baseline a user tries first: skip the curriculum and train on the task that the test set
ends with. By default that is the last θ of the family's human sequence (m = 12 on
Bit-Flipping); ``theta=`` names another.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from utsd.domains.base import EnvFamily
from utsd.teachers.base import Teacher


class DirectTeacher(Teacher):
    """Gives the same θ — the target task — at every step."""

    name = "direct"

    def __init__(self, family: EnvFamily, theta: Any = None):
        self.family = family
        self.theta = family.validate(family.human_sequence()[-1] if theta is None else theta)

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        return self.family.encode(self.theta)
