"""One training sequence for one student: the loop behind ``utsd run``.

:func:`run_sequence` drives the teacher MDP with a teacher and returns the summary that
``utsd run`` writes to ``summary.json``; :class:`RunConfig` is the run's configuration (the
shared :class:`~utsd.experiments.protocol.ExperimentProtocol` plus a teacher and a student),
loaded from YAML (``configs/<domain>/run.yaml``) and overridden from the command line.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from utsd.domains import EnvFamily
from utsd.errors import UTSDError
from utsd.experiments.compare_resume import _changed_key
from utsd.experiments.protocol import ExperimentProtocol
from utsd.experiments.train_config import trained_checkpoint
from utsd.runtime import derive_seed, prepare_run_dir, setup_process, write_json_atomic
from utsd.runtime.config import load_yaml_mapping
from utsd.runtime.lock import releasing_locks
from utsd.runtime.rundir import finish_run_dir, read_json, read_manifest, write_yaml_atomic
from utsd.runtime.seeding import LEGACY_SEEDING, seeded_by_config
from utsd.runtime.tensorboard import log_run, resolve_tensorboard
from utsd.simulator.records import theta_digest
from utsd.students import Student, StudentSpec, check_student, make_student, parse_spec
from utsd.teacher_mdp import TeacherMDP, TeacherMDPConfig
from utsd.teachers import Teacher, TeachingContext, Transition, make_teacher
from utsd.validation.encoding import is_competent


@dataclasses.dataclass
class RunConfig(ExperimentProtocol):
    """Configuration of one ``utsd run``: the protocol plus one teacher and one student."""

    teacher: str = "human"
    teacher_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    student: Any = "ppo"
    #: A trainable teacher's checkpoint (``utsd train-teacher --out DIR`` or a checkpoint dir).
    teacher_checkpoint: str | None = None
    #: Student backend, a name of :data:`utsd.students.STUDENT_BACKENDS` (``sb3``, ``batched``).
    student_backend: str = "sb3"
    #: A learning teacher without a checkpoint acts with its untrained initial policy only
    #: when asked (an ablation); otherwise that is refused.
    untrained: bool = False

    def resolve(self) -> ResolvedRun:
        """Build and validate every part before anything is written or trained."""
        family = self.make_family()
        self.check(family)
        spec = parse_spec(self.student, family.student_defaults).with_seed(
            derive_seed(self.seed, "student")
        )
        check_student(family, spec, self.student_backend)
        teacher = make_teacher(self.teacher, family, **self.teacher_options)
        if self.teacher_checkpoint is not None:
            if not teacher.trainable:
                raise UTSDError(
                    f"teacher {self.teacher!r} learns nothing, so it takes no "
                    "checkpoint; use --teacher meta (or another trainable teacher)"
                )
            teacher.load(str(trained_checkpoint(self.teacher_checkpoint)))
        elif teacher.trainable and not self.untrained:
            raise UTSDError(
                f"teacher {self.teacher!r} learns across students: give --teacher-checkpoint "
                "(utsd train-teacher --out DIR), or --untrained to run its untrained policy"
            )
        return ResolvedRun(self, family, spec, self.mdp_config(family), teacher)


@dataclasses.dataclass
class ResolvedRun:
    config: RunConfig
    family: EnvFamily
    spec: StudentSpec
    mdp: TeacherMDPConfig
    teacher: Teacher


class SequenceRecord:
    """Collects one training sequence's rows and turns them into its ``summary.json``.

    Shared by :func:`run_sequence` (one student) and lockstep collection over a population.
    """

    def __init__(
        self,
        family: EnvFamily,
        teacher: Teacher,
        student: Student,
        mdp: TeacherMDP,
        seed: int,
        obs: np.ndarray,
        info: dict[str, Any],
    ):
        self.family, self.teacher, self.student, self.mdp, self.seed = (
            family,
            teacher,
            student,
            mdp,
            seed,
        )
        self.initial_validation = float(np.mean(obs))
        self.initial_test = info.get("test_score")
        #: The state before the next step (Enc(π) and the test scores where measured): each
        #: row records the full teacher-MDP transition (before, θ, after) for the simulator.
        self.before = (score_list(obs), score_list(info.get("test_scores")))
        self.student_text = student.spec.to_string()
        self.initial = self.before
        self.rows: list[dict[str, Any]] = []
        self.start = time.perf_counter()
        self.start_cpu = time.process_time()
        # first competent state (step, test score there): reported for runs that go on past it
        self.competent: tuple[int, float | None] | None = (
            (0, self.initial_test) if is_competent(obs, mdp.config.epsilon) else None
        )

    def add(self, next_obs: np.ndarray, reward: float, info: dict[str, Any]) -> dict[str, Any]:
        row = {
            "step": info["t"],
            "theta": self.family.theta_to_json(info["theta"]),
            "validation_score": float(np.mean(next_obs)),
            "test_score": info.get("test_score"),
            "reward": float(reward),
            "student_steps": info["student_steps"],
            "student": self.student_text,
            "validation_before": self.before[0],
            "validation_after": score_list(next_obs),
            "test_before": self.before[1],
            "test_after": score_list(info.get("test_scores")),
        }
        if self.student.simulated:
            row["simulated"] = True
        self.before = (row["validation_after"], row["test_after"])
        self.rows.append(row)
        if self.competent is None and is_competent(next_obs, self.mdp.config.epsilon):
            self.competent = (row["step"], row["test_score"])
        return row

    def summary(
        self,
        terminated: bool,
        obs: np.ndarray,
        info: dict[str, Any],
        teacher_metrics: dict[str, Any],
    ) -> dict[str, Any]:
        family, rows, cfg = self.family, self.rows, self.mdp.config
        test_scores = [r["test_score"] for r in rows]
        return {
            "domain": family.name,
            "teacher": self.teacher.name,
            "student": self.student.spec.to_string(),
            "student_label": self.student.spec.label,
            "seed": self.seed,
            "sequence": [r["theta"] for r in rows],
            "sequence_length": len(rows),
            "terminated": bool(terminated),
            "horizon": cfg.horizon,
            "budget": cfg.budget,
            "initial_validation_score": self.initial_validation,
            "initial_test_score": self.initial_test,
            "initial_validation_encoding": self.initial[0],
            "initial_test_scores": self.initial[1],
            "validation_scores": [r["validation_score"] for r in rows],
            "validation_encoding": [float(v) for v in obs],
            "test_scores": test_scores,
            "final_test_score": test_scores[-1] if test_scores else None,
            "final_test_scores_per_theta": (
                {
                    str(family.theta_to_json(t)): float(s)
                    for t, s in zip(self.mdp.test_set, info["test_scores"])
                }
                if "test_scores" in info
                else None
            ),
            "rewards": [r["reward"] for r in rows],
            "return": float(sum(r["reward"] for r in rows)),
            "student_steps": self.student.steps_trained,
            "validation_set": [family.theta_to_json(t) for t in self.mdp.validation_set],
            "validation_set_sha256": theta_digest(family, self.mdp.validation_set),
            "test_set_sha256": theta_digest(family, self.mdp.test_set),
            "teacher_metrics": teacher_metrics,
            **self.teacher.extra_summary(),
            **self.past_competence(),
            "wall_seconds": time.perf_counter() - self.start,
            "process_seconds": time.process_time() - self.start_cpu,
        }

    def past_competence(self) -> dict[str, Any]:
        """For a run that trains past competence (``stop_at_competence`` False): the step of
        first competence and the test score there (None if never competent); other runs end
        at that step, so their summaries keep the record's keys."""
        if self.mdp.config.stop_at_competence:
            return {}
        step, test = self.competent if self.competent is not None else (None, None)
        return {"stop_at_competence": False, "competent_at": step, "competent_test_score": test}


def score_list(scores: np.ndarray | None) -> list[float] | None:
    """A score vector as JSON (None stays None), rounded to 6 decimals: scores are means of
    at most ``eval_episodes`` float32 values, so nothing a model could use is lost."""
    if scores is None:
        return None
    return [round(float(v), 6) for v in np.asarray(scores).ravel()]


def run_sequence(
    family: EnvFamily,
    teacher: Teacher,
    student: Student,
    mdp_config: TeacherMDPConfig,
    seed: int,
    *,
    validation_set: list | None = None,
    make_student_fn: Callable[[int], Student] | None = None,
    progress: bool = False,
    on_step: Callable[[dict], None] | None = None,
) -> dict[str, Any]:
    """Let ``teacher`` design one training sequence for ``student``; return the summary."""
    val = validation_set if validation_set is not None else family.default_validation_set()
    mdp = TeacherMDP(family, None, val, mdp_config)
    obs, info = mdp.reset(seed=seed, options={"student": student})
    record = SequenceRecord(family, teacher, student, mdp, seed, obs, info)
    teacher.begin(teaching_context(family, student, mdp, seed, make_student_fn))
    terminated = truncated = False
    bar = tqdm(
        total=mdp_config.horizon,
        desc=f"{teacher.name}",
        unit="env",
        disable=not progress,
        leave=False,
    )
    with bar:
        while not (terminated or truncated):
            action = teacher.act(obs, info)
            next_obs, reward, terminated, truncated, info = mdp.step(action)
            teacher.observe(Transition(obs, action, reward, next_obs, terminated, truncated, info))
            row = record.add(next_obs, reward, info)
            if on_step is not None:
                on_step(row)
            bar.update(1)
            bar.set_postfix(theta=row["theta"], val=f"{row['validation_score']:.2f}")
            obs = next_obs
    return record.summary(terminated, obs, info, teacher.end())


def teaching_context(
    family: EnvFamily,
    student: Student,
    mdp: TeacherMDP,
    seed: int,
    make_student_fn: Callable[[int], Student] | None = None,
) -> TeachingContext:
    """The context a teacher gets for the sequence with run seed ``seed``."""
    return TeachingContext(
        family,
        student,
        mdp.config,
        mdp.validation_set,
        np.random.default_rng(derive_seed(seed, "teacher")),
        make_student_fn,
    )


def run_config_dict(config: RunConfig, resolved: ResolvedRun) -> dict[str, Any]:
    """A run's ``config.yaml``: its config with the student and the teacher MDP resolved."""
    return {
        **config.to_dict(),
        "student": resolved.spec.to_dict(),
        "mdp": dataclasses.asdict(resolved.mdp),
    }


def run_resume_conflicts(
    earlier: dict[str, Any], now: dict[str, Any], resolved: ResolvedRun
) -> list[str]:
    """The settings of a stored run (its ``config.yaml``) that ``now`` changes (none: it may
    be resumed). Every key of a run changes its result. Keys that a run written before they
    existed did not store hold their defaults (a config without ``seeding`` was seeded by the
    legacy scheme); a checkpoint path is compared as the directory it names."""
    earlier = dict(earlier)
    try:  # keys added to the MDP and the student spec since the run was written
        earlier["mdp"] = dataclasses.asdict(TeacherMDPConfig(**earlier.get("mdp", {})))
    except TypeError:
        pass
    if isinstance(earlier.get("student"), dict):
        try:
            earlier["student"] = parse_spec(
                earlier["student"], resolved.family.student_defaults
            ).to_dict()
        except UTSDError:
            pass
    earlier = json.loads(json.dumps({**RunConfig(seeding=LEGACY_SEEDING).to_dict(), **earlier}))
    now = json.loads(json.dumps(now))
    for side in (earlier, now):
        if isinstance(side.get("teacher_checkpoint"), str):
            side["teacher_checkpoint"] = os.path.realpath(side["teacher_checkpoint"])
    return [
        _changed_key(k, earlier.get(k), now.get(k))
        for k in sorted(set(earlier) | set(now))
        if earlier.get(k) != now.get(k)
    ]


@seeded_by_config
@releasing_locks
def execute_run(
    config: RunConfig,
    out: str,
    overwrite: bool = False,
    progress: bool = True,
    resume: bool = False,
    tensorboard: bool | None = False,
) -> dict[str, Any]:
    """``utsd run``: resolve, refuse a used directory, run, and write config + summary.

    A run that did not finish (interrupted, or failed) is simply started again by the same
    command; ``resume`` returns a finished run's summary instead of refusing its directory.
    ``tensorboard`` writes the run's curves to ``out/tensorboard/`` (None: when the extra is
    installed).
    """
    if resume and overwrite:
        raise UTSDError("--resume keeps a finished run and --overwrite replaces it: give one")
    resolved = config.resolve()
    tensorboard = resolve_tensorboard(tensorboard)
    manifest = read_manifest(out)
    stored = run_config_dict(config, resolved)
    if resume and (Path(out) / "config.yaml").is_file():
        conflicts = run_resume_conflicts(
            load_yaml_mapping(str(Path(out) / "config.yaml"), "run config"), stored, resolved
        )
        if conflicts:
            raise UTSDError(
                f"{out} holds a run with other settings (changed: {', '.join(conflicts)}); "
                "resume it with the same settings, or choose another --out (--overwrite "
                "replaces it)"
            )
    if resume and manifest is not None and manifest.get("complete"):
        return read_json(Path(out) / "summary.json")
    out_dir = prepare_run_dir(out, overwrite, kind="run", retry=True)
    setup_process()
    validation_set = config.validation_set(resolved.family, progress=progress)
    write_yaml_atomic(out_dir / "config.yaml", stored)
    family, spec = resolved.family, resolved.spec
    backend = config.student_backend
    student = make_student(family, spec, backend)
    with open(out_dir / "steps.jsonl", "w") as log:

        def on_step(row: dict[str, Any]) -> None:
            log.write(json.dumps(row) + "\n")
            log.flush()

        summary = run_sequence(
            family,
            resolved.teacher,
            student,
            resolved.mdp,
            config.seed,
            validation_set=validation_set,
            make_student_fn=lambda s: make_student(family, spec.with_seed(s), backend),
            progress=progress,
            on_step=on_step,
        )
    write_json_atomic(out_dir / "summary.json", summary)
    if tensorboard:
        log_run(out_dir, summary)
    finish_run_dir(out_dir, "run")
    return summary
