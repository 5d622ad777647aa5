"""ACCEL (Parker-Holder et al. 2022, "Evolving Curricula with Regret-Based Environment Design").

PLR⊥ plus a third branch: after the student trained on a replayed (high-regret) level, the level
is edited ``num_edits`` times by the family's ``mutate`` — the human-defined step size, ±1 free
bit in Bit-Flipping — and the edited level is scored by evaluation rollouts only and offered to
the buffer like a new level. So curricula grow from levels at the frontier of the student's
ability instead of only from random draws.
"""

from __future__ import annotations

from utsd.domains.base import EnvFamily, Theta
from utsd.errors import UTSDError
from utsd.teachers.plr import PLRTeacher


def edit_level(family: EnvFamily, theta: Theta, num_edits: int, rng) -> Theta:
    """Apply ``num_edits`` successive ``family.mutate`` edits to θ (each stays in range)."""
    edited = family.validate(theta)
    for _ in range(num_edits):
        edited = family.validate(family.mutate(edited, rng))
    return edited


class ACCELTeacher(PLRTeacher):
    """PLR⊥ whose replayed levels are edited and the edits scored and inserted."""

    name = "accel"

    def __init__(self, family: EnvFamily, num_edits: int = 1, **plr_options):
        if not isinstance(num_edits, int) or num_edits < 1:
            raise UTSDError(f"num_edits={num_edits!r} must be an integer ≥ 1")
        super().__init__(family, **plr_options)
        self.num_edits = num_edits

    def after_replay(self, theta: Theta) -> None:
        self._offer(edit_level(self.family, theta, self.num_edits, self.ctx.rng), "edits")
