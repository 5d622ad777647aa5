"""The configuration of ``utsd compare`` (:class:`CompareConfig`): the protocol every teacher
shares, the teachers and their options, the held-out students and seeds, where and how runs
execute; everything is checked by :meth:`CompareConfig.validate` before any run starts."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from utsd.errors import UTSDError
from utsd.experiments.protocol import ExperimentProtocol
from utsd.experiments.train_config import trained_checkpoint
from utsd.runtime.executor import check_executor
from utsd.students import StudentSpec, check_student, parse_spec
from utsd.students.backends import auto_backend
from utsd.students.population import load_population
from utsd.teachers import is_trainable, make_teacher

REWARD_KEYS = {"step_cost"}
ALL_TEACHERS = ["human", "dr", "minimax", "paired", "plr", "accel", "single-task", "meta"]


@dataclasses.dataclass
class CompareConfig(ExperimentProtocol):
    """What ``utsd compare`` runs: the protocol every teacher shares (domain, MDP, validation
    set, population) plus the teachers, their held-out students and seeds ``seed`` ..
    ``seed + seeds − 1``; every field can be set in YAML and most from flags."""

    teachers: list[str] = dataclasses.field(default_factory=lambda: list(ALL_TEACHERS))
    teacher_options: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    #: Held-out students: a population split name ("heldout") or a list of specs.
    students: Any = "heldout"
    seeds: int = 5
    #: Settings of teacher training (``episodes``, ``workers``, ``checkpoint_every``,
    #: ``student_backend``, ``batch_students``, and ``track_test``: the trainings' own test
    #: tracking, e.g. ``final`` where measuring the test set costs more than training).
    train: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: Already trained teachers to use instead of training them here: teacher -> a checkpoint
    #: or train-teacher directory. The same teacher serves every seed, unless the path holds
    #: ``{seed}``: seed k then uses the path with k in its place (one training seed per
    #: comparison seed, e.g. ``runs/meta-s{seed}``).
    teacher_checkpoints: dict[str, str] = dataclasses.field(default_factory=dict)
    #: Per-teacher changes of the teacher's reward only (``step_cost``): the reward is part of
    #: a learning teacher's design and is what its context encoder saw in training, while the
    #: protocol every teacher is measured on (budget, horizon, ε, evaluation, validation and
    #: students) stays the same for all.
    teacher_mdp: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    #: Where trainings and runs execute: "process" (local worker processes) or "ray" (Ray tasks
    #: on a local Ray, or on the cluster at ``address``, e.g. "auto"). Results do not depend on
    #: it, so a comparison may be resumed with another.
    executor: str = "process"
    address: str | None = None
    #: Backend of the held-out runs: "sb3", "batched", or "auto" (batched for the specs it
    #: trains — PPO, DQN — and SB3 for the others, e.g. A2C).
    student_backend: str = "sb3"
    #: Held-out runs on the batched backend taught side by side: the seeds k of one (teacher,
    #: held-out student) with the same k // N in one lockstep population (0: every run in its
    #: own job), several times cheaper. A member has the seeds of the run it would be alone
    #: and differs from it only where batched kernels round differently with more members
    #: (a one-output layer's matrix-vector products), which a long sequence can amplify, so a
    #: lockstep run is an equally valid draw rather than the same run and a comparison keeps
    #: the setting it was made with. A block with an unfinished run is redone whole, so
    #: results do not depend on where a comparison was interrupted.
    lockstep_runs: int = 0

    def run_backend(self, family, spec) -> str:
        """The backend of the held-out runs of ``spec`` (``auto`` resolved)."""
        return auto_backend(family, spec, self.student_backend)

    @property
    def seed_range(self) -> range:
        """The comparison's seeds k (run directories ``seed<k>``)."""
        return range(self.seed, self.seed + self.seeds)

    def mdp_for(self, teacher: str) -> dict[str, Any]:
        """The teacher-MDP settings of ``teacher``'s runs."""
        return {**self.mdp, **self.teacher_mdp.get(teacher, {})}

    def validate(self, now: Sequence[str] | None = None) -> None:
        """Check everything before any run starts; a ``teacher_checkpoints`` entry must name
        a finished training only for the teachers run ``now`` (default: every teacher)."""
        if not isinstance(self.seeds, int) or isinstance(self.seeds, bool) or self.seeds < 1:
            raise UTSDError(f"seeds={self.seeds!r} must be a positive integer")
        check_executor(self.executor, self.address)
        if (
            not isinstance(self.lockstep_runs, int)
            or isinstance(self.lockstep_runs, bool)
            or self.lockstep_runs < 0
        ):
            raise UTSDError(
                f"lockstep_runs={self.lockstep_runs!r} must be a whole number of seeds (0: off)"
            )
        if not self.teachers:
            raise UTSDError("no teachers to compare")
        duplicates = sorted({t for t in self.teachers if self.teachers.count(t) > 1})
        if duplicates:
            raise UTSDError(f"teachers named more than once: {', '.join(duplicates)}")
        family = self.make_family()
        self.check(family)
        for name in self.teachers:
            make_teacher(name, family, **self.teacher_options.get(name, {}))
        unknown = sorted(set(self.teacher_options) - set(self.teachers))
        if unknown:
            raise UTSDError(f"teacher_options for teachers not compared: {', '.join(unknown)}")
        if self.student_backend not in ("sb3", "batched", "auto"):
            raise UTSDError(
                f"student_backend={self.student_backend!r}: choose sb3, batched or auto"
            )
        for spec in self.held_out_specs(family):
            check_student(family, spec, self.run_backend(family, spec))
        if any(is_trainable(t) and t not in self.teacher_checkpoints for t in self.teachers):
            load_population(family, "train", self.population)  # fail now, not after hours
        train_keys = {
            "episodes",
            "workers",
            "checkpoint_every",
            "student_backend",
            "batch_students",
            "track_test",
            "simulator",
            "sim_episodes",
        }
        unknown = sorted(set(self.train) - train_keys)
        if unknown:
            raise UTSDError(
                f"train: unknown key(s) {', '.join(unknown)}; valid keys: "
                f"{', '.join(sorted(train_keys))}"
            )
        if "track_test" in self.train:
            self.mdp_config(family, {"track_test": self.train["track_test"]})
        for name, changes in self.teacher_mdp.items():
            if (
                name not in self.teachers
                or not isinstance(changes, Mapping)
                or set(changes) - REWARD_KEYS
            ):
                raise UTSDError(
                    f"teacher_mdp: {name!r} must be a compared teacher with only "
                    f"reward settings ({', '.join(sorted(REWARD_KEYS))})"
                )
            self.mdp_config(family, self.mdp_for(name))
        for name, path in self.teacher_checkpoints.items():
            if name not in self.teachers or not is_trainable(name):
                raise UTSDError(f"teacher_checkpoints: {name!r} is not a compared learning teacher")
            for k in self.seed_range if now is None or name in now else ():
                checkpoint_for(path, k)

    def held_out_specs(self, family) -> list[StudentSpec]:
        """The held-out students every teacher is measured on."""
        if isinstance(self.students, str):
            return list(load_population(family, self.students, self.population).members)
        if not self.students:
            raise UTSDError("no held-out students")
        return [parse_spec(s, family.student_defaults) for s in self.students]


def checkpoint_for(path: str, seed: int) -> str:
    """The checkpoint that seed ``seed`` of a comparison uses: ``path`` with ``{seed}``
    replaced by the seed (a path without it serves every seed). A train-teacher directory
    must hold a finished training (its latest checkpoint is used); a checkpoint folder is
    used as it is."""
    rest = path.replace("{seed}", "")
    if "{" in rest or "}" in rest:
        raise UTSDError(f"teacher checkpoint {path!r}: the only placeholder is {{seed}}")
    return str(trained_checkpoint(path.replace("{seed}", str(seed))))
