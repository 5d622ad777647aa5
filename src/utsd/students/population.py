"""Student populations: the training and held-out students of the meta-teacher.

A population (``configs/<domain>/populations/<name>.yaml``, ``default`` unless a name or YAML
path is given, or a mapping of the family's :class:`~utsd.domains.defaults.FamilyDefaults`) has
two lists, ``train`` and ``heldout`` (and optionally ``stress``: students farther from the
training ones than the held-out set); each entry is a student spec mapping (``algo``, ``net``,
``lr``, ``pretrain``, any algorithm hyper-parameter) plus an optional sampling ``weight``
(default 1). Missing keys take the family's calibrated defaults. Students differ in learning
properties (paper §"Meta-teacher Training"): algorithm, network size, learning rate and initial
ability (pre-training).

Sampling is seeded: member i of episode e gets the seed ``derive_seed(seed, "student", e)``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from utsd.domains.base import EnvFamily
from utsd.errors import UTSDError
from utsd.runtime.seeding import derive_seed
from utsd.students.spec import StudentSpec, spec_from_mapping

SPLITS = ("train", "heldout", "stress")
#: The population of a domain used when none is named.
DEFAULT_POPULATION = "default"


@dataclasses.dataclass(frozen=True)
class Population:
    """A named list of student specs with sampling weights."""

    name: str
    members: tuple[StudentSpec, ...]
    weights: tuple[float, ...]

    def __len__(self) -> int:
        return len(self.members)

    def sample(self, seed: int, episode: int) -> tuple[int, StudentSpec]:
        """(member index, seeded spec) for a teacher episode; reproducible per (seed, episode)."""
        rng = np.random.default_rng(derive_seed(seed, "population", episode))
        p = np.asarray(self.weights) / np.sum(self.weights)
        i = int(rng.choice(len(self.members), p=p))
        return i, self.members[i].with_seed(derive_seed(seed, "student", episode))

    def labels(self) -> list[str]:
        return [m.label for m in self.members]


def _members(entries: Any, family: EnvFamily, where: str) -> tuple[list[StudentSpec], list[float]]:
    if not isinstance(entries, list) or not entries:
        raise UTSDError(f"{where} must be a non-empty list of student specs")
    specs, weights = [], []
    for j, entry in enumerate(entries):
        if not isinstance(entry, Mapping):
            raise UTSDError(f"{where}[{j}] must be a mapping like {{algo: ppo, net: [64, 64]}}")
        entry = dict(entry)
        weight = entry.pop("weight", 1.0)
        if (
            not isinstance(weight, (int, float))
            or isinstance(weight, bool)
            or not np.isfinite(weight)
            or weight <= 0
        ):
            raise UTSDError(f"{where}[{j}]: weight={weight!r} must be a positive finite number")
        try:
            specs.append(spec_from_mapping(entry, family.student_defaults))
        except UTSDError as exc:
            raise UTSDError(f"{where}[{j}]: {exc}") from None
        weights.append(float(weight))
    return specs, weights


def load_population(family: EnvFamily, split: str, source: str | None = None) -> Population:
    """The ``split`` ("train", "heldout" or "stress") population of ``source`` (a population
    name of the family's config folder or defaults, or a YAML path; default ``default``)."""
    if split not in SPLITS:
        raise UTSDError(f"unknown population split {split!r}; choose one of: {', '.join(SPLITS)}")
    name = source or DEFAULT_POPULATION
    data, where = family.defaults().population(name)
    if not isinstance(data, Mapping) or split not in data:
        raise UTSDError(f"{where} needs a {split!r} list")
    specs, weights = _members(data[split], family, f"{where}: {split}")
    stem = name.rsplit("/", 1)[-1].rsplit(".", 1)[0] if name.endswith((".yaml", ".yml")) else name
    return Population(f"{stem}:{split}", tuple(specs), tuple(weights))
