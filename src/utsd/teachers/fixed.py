"""The fixed (human-designed) training sequence: θ_1, θ_2, ... in a given order."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from utsd.domains.base import EnvFamily, Theta
from utsd.errors import UTSDError
from utsd.teachers.base import Teacher


class FixedTeacher(Teacher):
    """Replays a fixed sequence (default: the family's human-designed one, e.g. 1, 2, …, 12).

    Past the end of the sequence it repeats the last environment.
    """

    name = "fixed"

    def __init__(self, family: EnvFamily, sequence: Sequence[Any] | None = None):
        raw = family.human_sequence() if sequence is None else list(sequence)
        if not raw:
            raise UTSDError("the fixed teacher's sequence is empty")
        self.family = family
        self.sequence: list[Theta] = [family.validate(t) for t in raw]
        self._t = 0

    def begin(self, ctx) -> None:
        super().begin(ctx)
        self._t = 0

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        theta = self.sequence[min(self._t, len(self.sequence) - 1)]
        self._t += 1
        return self.family.encode(theta)


class FixedBestTeacher(FixedTeacher):
    """``fixed-best``: the fixed sequence a search found best for the training population
    (``utsd fixed-search``), frozen in the domain's ``family.yaml`` as ``fixed_best``."""

    name = "fixed-best"

    def __init__(self, family: EnvFamily, sequence: Sequence[Any] | None = None):
        if sequence is None:
            sequence = list(family.defaults().fixed_best)
        if not sequence:
            raise UTSDError(
                f"domain {family.name!r} has no fixed_best sequence in its family.yaml: find "
                f"one with `utsd fixed-search --domain {family.name}` and freeze it there"
            )
        super().__init__(family, sequence)
