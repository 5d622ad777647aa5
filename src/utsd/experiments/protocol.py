"""The experiment protocol shared by ``run``, ``train-teacher``, ``transfer`` and ``compare``.

Every experiment is a domain (with its options), a teacher MDP (the domain's calibrated budget,
horizon and ε, with overrides), a validation set, a student population and a seed.
:class:`ExperimentProtocol` holds exactly these, and each command's config extends it with what
is its own (the teacher, the number of episodes, the teachers compared...), so the four commands
resolve the protocol the same way and cannot drift apart.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

from utsd.domains import DEFAULT_DOMAIN, EnvFamily, Theta, make_family
from utsd.errors import UTSDError
from utsd.runtime.config import dataclass_from_mapping, load_yaml_mapping
from utsd.runtime.seeding import LEGACY_SEEDING, check_seeding, default_seeding
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.validation.store import check_validation, resolve_validation

P = TypeVar("P", bound="ExperimentProtocol")


@dataclasses.dataclass
class ExperimentProtocol:
    """What every experiment shares; fields are config keys of every command."""

    domain: str = DEFAULT_DOMAIN
    domain_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: Teacher-MDP settings over the domain's calibrated ones (``family.defaults().mdp``).
    mdp: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: Validation set: default, qd, uniform, all, the path of a validation_set.json, or a list
    #: of θ.
    validation: Any = "default"
    #: Student population (a name of the domain's config folder or a YAML path; None: default).
    population: str | None = None
    seed: int = 0
    #: How child seeds are derived from ``seed`` (:func:`~utsd.runtime.seeding.derive_seed`):
    #: 2 for new runs; a config without the key has 1, the scheme of the records made before
    #: schemes were versioned, so that they rerun exactly.
    seeding: int = dataclasses.field(default_factory=default_seeding)

    #: Keys that older configs wrote under another name.
    LEGACY_KEYS = {"validation_set": "validation"}

    @classmethod
    def from_mapping(cls: type[P], data: Mapping[str, Any], source: str = "config") -> P:
        data = dict(data)
        for old, new in cls.LEGACY_KEYS.items():
            if old in data and new not in data and new in {f.name for f in dataclasses.fields(cls)}:
                value = data.pop(old)
                data[new] = "default" if value is None else value
        if data.get("seeding") is None:  # a config made before seeding schemes were versioned
            data["seeding"] = LEGACY_SEEDING
        return dataclass_from_mapping(cls, data, source)

    @classmethod
    def from_yaml(cls: type[P], path: str) -> P:
        return cls.from_mapping(load_yaml_mapping(path), source=path)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    # ----------------------------------------------------------------- resolution
    def make_family(self) -> EnvFamily:
        return make_family(self.domain, **self.domain_options)

    def mdp_config(
        self, family: EnvFamily, overrides: Mapping[str, Any] | None = None
    ) -> TeacherMDPConfig:
        """The teacher MDP: the domain's calibrated settings, this config's, then
        ``overrides``."""
        return TeacherMDPConfig.for_family(family, {**self.mdp, **(overrides or {})})

    def check(self, family: EnvFamily) -> None:
        """Reject a bad protocol before anything is trained or written."""
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise UTSDError(f"seed={self.seed!r} must be a non-negative integer")
        check_seeding(self.seeding)
        if self.population is not None and not isinstance(self.population, str):
            raise UTSDError(f"population={self.population!r} must be a name or a YAML path")
        self.mdp_config(family)
        check_validation(family, self.validation)

    def validation_set(self, family: EnvFamily, progress: bool = False) -> list[Theta]:
        """θ of the validation set (a ``qd`` set is built once and cached)."""
        return resolve_validation(family, self.validation, progress=progress)
