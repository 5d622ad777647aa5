"""Reference policies for the QD validation set: students snapshotted at several training amounts.

A reference is written ``SPEC@STEPS``, e.g. ``ppo@4000`` or ``dqn:lr=5e-4@8000``: a student of
that spec (the family's calibrated defaults fill in what the spec leaves out) trained for STEPS
environment steps on Domain-Randomized tasks, one θ drawn from the teacher range every
``chunk`` steps. References with the same spec share the seed and the DR task stream, so
``ppo@4000`` retraces the first 4000 steps of ``ppo@16000`` (up to the algorithm rounding a
``learn`` call to whole rollouts): snapshots of one training run. Each snapshot is trained
afresh through the Student protocol (no backend internals are copied), which costs the sum of
the stages rather than the largest one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from utsd.domains.base import EnvFamily, PolicyFn
from utsd.errors import UTSDError
from utsd.runtime.seeding import derive_seed
from utsd.students import make_student, parse_spec


@dataclass(frozen=True)
class ReferenceSpec:
    """One reference policy: a student spec string and its training amount."""

    spec: str
    steps: int

    @classmethod
    def parse(cls, text: str) -> ReferenceSpec:
        spec, sep, steps = str(text).strip().rpartition("@")
        if not sep or not spec:
            raise UTSDError(f"reference {text!r} must look like SPEC@STEPS, e.g. ppo@4000")
        try:
            n = int(steps)
        except ValueError:
            raise UTSDError(f"reference {text!r}: STEPS={steps!r} is not an integer") from None
        if n < 0:
            raise UTSDError(f"reference {text!r}: STEPS must not be negative")
        return cls(spec, n)

    def to_string(self) -> str:
        return f"{self.spec}@{self.steps}"


def parse_references(items: Sequence[str]) -> list[ReferenceSpec]:
    """Parse ``SPEC@STEPS`` strings; at least two are needed for a spread of scores."""
    refs = [ReferenceSpec.parse(t) for t in items]
    if len(refs) < 2:
        raise UTSDError(
            "the QD validation set needs at least two reference policies "
            "(its objective is the spread of their scores)"
        )
    return refs


def train_references(
    family: EnvFamily,
    references: Sequence[ReferenceSpec],
    seed: int,
    chunk: int = 1000,
    on_progress: Callable[[int], None] | None = None,
) -> list[PolicyFn]:
    """Train every reference student on DR tasks and return their greedy policies, in order.

    ``on_progress(steps)`` is called after every chunk with the steps just trained.
    """
    if chunk < 1:
        raise UTSDError(f"reference chunk={chunk} must be ≥ 1")
    policies: list[PolicyFn] = []
    for ref in references:
        spec = parse_spec(ref.spec, family.student_defaults)
        # Same spec string, same seed and task stream: the snapshots of one training run.
        spec_seed = derive_seed(seed, "reference", spec.to_string())
        student = make_student(family, spec.with_seed(spec_seed))
        tasks = np.random.default_rng(derive_seed(spec_seed, "dr-tasks"))
        while student.steps_trained < ref.steps:
            before = student.steps_trained
            student.learn(family.sample(tasks), min(chunk, ref.steps - before))
            if on_progress is not None:  # algorithms may round up to whole rollouts
                on_progress(min(student.steps_trained, ref.steps) - before)
        policies.append(student.policy())
    return policies
