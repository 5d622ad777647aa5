"""Training a trainable teacher across a population of students (``utsd train-teacher``).

The loop is the same for every teacher with ``trainable = True`` (meta, single-task, PAIRED,
Minimax, ...): for each teacher episode, sample a student spec from the training population,
build a fresh seeded student, let the teacher design one sequence with :func:`run_sequence`
(``teacher.training`` is True, so it explores), and let it learn in ``teacher.end()``. Each
episode appends one row to ``DIR/metrics.jsonl`` (return, sequence length, test score, the
teacher's losses); every ``checkpoint_every`` episodes the teacher is saved to
``DIR/checkpoints/epNNNNNN/`` with the loop's counters, and ``checkpoints/latest.json`` is
switched to it atomically. ``resume`` reloads the newest checkpoint, drops metric rows written
after it and continues the episode and teacher-step counters.

Collection (:meth:`TeacherTrainer.collect`) is serial (one episode in this process; the
teacher learns in ``end()``), or runs copies of the acting policy (a
:class:`~utsd.teachers.LearningTeacher`'s ``policy_state``) as jobs of
:mod:`utsd.experiments.jobs` — one episode per worker process, or lockstep batches of students
trained together by a population backend — and the teacher learns from all their records
(``learn_from``) before the next round. Episode e always gets the student seed
``derive_seed(seed, "student", e)`` and sequence seed ``derive_seed(seed, "episode", e)``,
whichever worker runs it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import time
from pathlib import Path
from typing import Any

import torch
from tqdm.auto import tqdm

from utsd.domains.base import EnvFamily
from utsd.errors import UTSDError
from utsd.experiments.compact import compact_training
from utsd.experiments.jobs import TRANSITIONS, timed_lockstep_job, timed_sequence_job
from utsd.experiments.run import run_sequence
from utsd.experiments.train_config import (
    TRAINER_STATE,
    TrainConfig,
    batchable,
    check_resume_workers,
    load_train_config,
    lockstep_backend,
    resolve_train_backend,
    round_jobs,
)
from utsd.runtime import (
    derive_seed,
    prepare_run_dir,
    read_json,
    setup_process,
    write_json_atomic,
    write_text_atomic,
    write_yaml_atomic,
)
from utsd.runtime.checkpoint import CHECKPOINTS, LATEST, resolve_checkpoint
from utsd.runtime.executor import executor_workers, make_executor
from utsd.runtime.rundir import claim_directory, finish_run_dir
from utsd.runtime.seeding import set_seeding_scheme
from utsd.runtime.tensorboard import TrainingLog, closing_log, resolve_tensorboard
from utsd.simulator.records import TRANSITIONS_FILE
from utsd.simulator.training import check_training_simulator
from utsd.students import make_student
from utsd.students.population import load_population
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import TEACHERS, LearningTeacher, Teacher, is_trainable, make_teacher

__all__ = ["TeacherTrainer", "compact_training", "train_teacher", "trainable_teachers"]

KEEP_CHECKPOINTS = 2


def sequence_summary(
    family: EnvFamily,
    teacher: Teacher,
    spec,
    mdp: TeacherMDPConfig,
    seed: int,
    validation_set: list,
) -> dict[str, Any]:
    """One teacher episode in this process (the teacher learns in ``end()``), with its
    steps' rows under ``transitions``."""
    rows: list[dict[str, Any]] = []
    summary = run_sequence(
        family,
        teacher,
        make_student(family, spec),
        mdp,
        seed,
        validation_set=validation_set,
        make_student_fn=lambda s: make_student(family, spec.with_seed(s)),
        on_step=rows.append,
    )
    return {**summary, TRANSITIONS: rows}


class TeacherTrainer:
    """The generic train-teacher loop over one training directory."""

    def __init__(
        self, config: TrainConfig, out: str | os.PathLike, tensorboard: bool | None = None
    ):
        self.config = config
        # every seed of this training derives by its scheme, the validation set's below included
        set_seeding_scheme(config.seeding)
        self.out = Path(out)
        #: Write ``out/tensorboard/`` (None: when the tensorboard extra is installed).
        self.tensorboard = resolve_tensorboard(tensorboard)
        self.family = config.make_family()
        config.check(self.family)
        self.population = load_population(self.family, "train", config.population)
        self.mdp = config.mdp_config(self.family)
        self.validation_set = config.validation_set(self.family)
        teacher = make_teacher(config.teacher, self.family, **config.teacher_options)
        if not isinstance(teacher, LearningTeacher):
            raise UTSDError(
                f"teacher {config.teacher!r} does not learn; train-teacher needs a "
                f"trainable teacher ({', '.join(trainable_teachers())})"
            )
        self.teacher: LearningTeacher = teacher
        self.workers = executor_workers(config.workers, config.executor, config.address)
        #: The backend in use (``auto`` resolved for this family and population).
        self.backend = resolve_train_backend(
            self.family, self.population, config.student_backend, self.teacher
        )
        #: Students of one spec trained together (a population backend: ``batched``, or
        #: ``simulator:SIM``), or one per episode (``sb3``).
        self.lockstep = lockstep_backend(self.backend)
        if self.lockstep:
            # Each worker trains one lockstep batch of ``batch_students`` students at a time.
            self.population = batchable(self.family, self.population, self.backend)
        self.episodes_done = 0
        self.teacher_steps = 0
        #: Real student-environments consumed: the simulator's data (collection), then every
        #: environment of a real teacher episode.
        self.real_envs = 0
        if config.simulator:
            self.real_envs = check_training_simulator(
                config.simulator, self.family, self.validation_set, self.mdp
            )
        #: Process seconds of the current round's jobs that ran in other processes (a
        #: round's own process time covers the jobs it runs itself).
        self.worker_seconds = 0.0

    # ----------------------------------------------------------------- directory
    @property
    def metrics_path(self) -> Path:
        return self.out / "metrics.jsonl"

    @property
    def transitions_path(self) -> Path:
        """Every teacher step's transition (``utsd simulator fit`` reads them)."""
        return self.out / TRANSITIONS_FILE

    def start(self) -> None:
        set_seeding_scheme(self.config.seeding)  # every seed of this training derives by it
        prepare_run_dir(self.out, kind="train")
        write_yaml_atomic(
            self.out / "config.yaml", {**self.config.to_dict(), "mdp": dataclasses.asdict(self.mdp)}
        )

    def resume(self) -> None:
        """Load the newest checkpoint and forget metric rows written after it. A run stopped
        before its first checkpoint (its config written, no ``checkpoints/latest.json``) had
        nothing to keep: it starts again from episode 0."""
        set_seeding_scheme(self.config.seeding)  # the scheme the training was started with
        claim_directory(self.out, "train", resume=True)  # a training, and one writer only
        if (self.out / "config.yaml").is_file() and not (self.out / CHECKPOINTS / LATEST).is_file():
            self.drop_rows_from(0)
            return
        ckpt = resolve_checkpoint(self.out)
        self.teacher.load(str(ckpt))
        state = read_json(ckpt / TRAINER_STATE)
        try:
            self.episodes_done = int(state["episodes_done"])
            self.teacher_steps = int(state["teacher_steps"])
            self.real_envs = int(state.get("real_student_environments", self.teacher_steps))
        except (KeyError, TypeError, ValueError):
            raise UTSDError(f"{ckpt / TRAINER_STATE} is corrupt (no episode counters)") from None
        before = state.get("workers")  # the workers it ran with (checkpoints of old: config's)
        if not isinstance(before, int) or isinstance(before, bool):
            before = load_train_config(self.out).workers
        check_resume_workers(self.config, self.backend, self.episodes_done, before, self.workers)
        if self.teacher.policy_only and self.episodes_done < self.config.episodes:
            raise UTSDError(
                f"{ckpt} is a policy-only checkpoint (utsd compact): training cannot "
                f"continue from episode {self.episodes_done} to "
                f"{self.config.episodes}; keep full checkpoints to train further"
            )
        self.drop_rows_from(self.episodes_done)

    def drop_rows_from(self, episode: int) -> None:
        """Forget the metric and transition rows of ``episode`` on (and lines cut off by the
        interruption); the rows kept stay byte for byte."""
        for path in (self.metrics_path, self.transitions_path):
            if path.is_file():
                kept = []
                for line in path.read_text().splitlines():
                    try:
                        row = json.loads(line)
                    except json.JSONDecodeError:
                        continue
                    if row.get("episode", 0) < episode:
                        kept.append(line + "\n")
                write_text_atomic(path, "".join(kept))

    def checkpoint(self) -> Path:
        name = f"ep{self.episodes_done:06d}"
        folder = self.out / CHECKPOINTS
        target = folder / name
        self.teacher.save(str(target))
        write_json_atomic(
            target / TRAINER_STATE,
            {
                "episodes_done": self.episodes_done,
                "teacher_steps": self.teacher_steps,
                "real_student_environments": self.real_envs,
                "teacher": self.config.teacher,
                "seed": self.config.seed,
                "workers": self.workers,  # a resume that splits rounds otherwise is refused
            },
        )
        write_json_atomic(folder / LATEST, {"checkpoint": name})
        old = sorted(p for p in folder.iterdir() if p.is_dir() and p.name.startswith("ep"))
        for stale in old[:-KEEP_CHECKPOINTS]:
            shutil.rmtree(stale, ignore_errors=True)
        return target

    # ----------------------------------------------------------------- collection
    def collect(self, executor) -> tuple[list[int], list[dict[str, Any]]]:
        """The next round of teacher episodes and their summaries; the teacher has learned from
        them when this returns.

        - serial (one worker, ``sb3``): one episode in this process, the teacher learns in
          ``end()``;
        - process pool (``workers`` > 1, ``sb3``): one episode per worker, acted by copies of
          the shipped policy (:func:`~utsd.experiments.jobs.sequence_job`);
        - lockstep (``batched``): a round of ``batch_students`` episodes split into one batch
          per worker, each of one sampled spec whose students train together
          (:func:`~utsd.experiments.jobs.lockstep_job`), so the teacher learns as often per
          episode whatever the number of workers.

        A round of one job runs in this process.
        """
        start = self.episodes_done
        backend, end = self.phase()
        lockstep = lockstep_backend(backend)
        if not lockstep and self.workers == 1:
            member, spec = self.population.sample(self.config.seed, start)
            summary = sequence_summary(
                self.family,
                self.teacher,
                spec,
                self.mdp,
                self.episode_seed(start),
                self.validation_set,
            )
            return [start], [{**summary, "member": member}]
        self.teacher.build(len(self.validation_set))
        state = self.teacher.policy_state()
        batches = round_jobs(start, end, self.config.batch_students, self.workers, lockstep)
        jobs, members = [], []
        for episodes in batches:
            member, spec = self.population.sample(self.config.seed, episodes[0])
            members.append([member] * len(episodes))
            job = {
                "domain": self.config.domain,
                "domain_options": self.config.domain_options,
                "teacher": self.config.teacher,
                "teacher_options": self.config.teacher_options,
                "policy_state": state,
                "mdp": dataclasses.asdict(self.mdp),
                "validation_set": self.validation_set,
                "student": spec.to_dict(),
            }
            if lockstep:
                job.update(
                    student_backend=backend,
                    student_seeds=[derive_seed(self.config.seed, "student", e) for e in episodes],
                    episode_seeds=[self.episode_seed(e) for e in episodes],
                )
            else:
                job.update(run_seed=self.episode_seed(episodes[0]))
            jobs.append(job)
        fn = timed_lockstep_job if lockstep else timed_sequence_job
        if len(jobs) == 1:
            results = [fn(jobs[0])[0]]  # in this process: its time is the round's own
        else:
            results = [None] * len(jobs)
            for i, (res, seconds) in executor.map(fn, jobs):
                results[i] = res
                self.worker_seconds += seconds
        flat = [(summary, m) for res, ms in zip(results, members) for summary, m in zip(res, ms)]
        metrics = self.teacher.learn_from([summary.pop("episode_record") for summary, _ in flat])
        episodes = [e for batch in batches for e in batch]
        return episodes, [
            {**summary, "member": m, "teacher_metrics": metrics} for summary, m in flat
        ]

    def phase(self) -> tuple[str, int]:
        """(student backend, first episode after the phase) of the next round: simulated
        students up to ``sim_episodes``, then the real backend up to ``episodes``."""
        if self.config.simulator and self.episodes_done < self.config.sim_episodes:
            return f"simulator:{self.config.simulator}", self.config.sim_episodes
        return self.backend, self.config.episodes

    def episode_seed(self, episode: int) -> int:
        return derive_seed(self.config.seed, "episode", episode)

    def _log(
        self, episode: int, summary: dict[str, Any], wall: float, cpu: float
    ) -> dict[str, Any]:
        self.teacher_steps += summary["sequence_length"]
        simulated = episode < self.config.sim_episodes
        if not simulated:
            self.real_envs += summary["sequence_length"]
        row = {
            "episode": episode,
            "member": summary["member"],
            "student": summary["student_label"],
            "return": summary["return"],
            "sequence_length": summary["sequence_length"],
            "terminated": summary["terminated"],
            "sequence": summary["sequence"],
            "final_validation_score": (summary["validation_scores"] or [None])[-1],
            "final_test_score": summary["final_test_score"],
            "teacher_steps": self.teacher_steps,
            "simulated": simulated,
            "real_student_environments": self.real_envs,
            "wall_seconds": wall,
            "process_seconds": cpu,
            **{k: v for k, v in (summary.get("teacher_metrics") or {}).items()},
        }
        with open(self.metrics_path, "a") as fh:
            fh.write(json.dumps(row) + "\n")
        shared = {
            "episode": episode,
            "simulated": simulated,
            "budget": self.mdp.budget,
            "validation_set_sha256": summary.get("validation_set_sha256"),
            "test_set_sha256": summary.get("test_set_sha256"),
        }
        if not simulated:  # a simulated student's steps are no data (and would be most rows)
            with open(self.transitions_path, "a") as fh:
                for step in summary.get(TRANSITIONS) or []:
                    fh.write(json.dumps({**shared, **step}) + "\n")
        return row

    def train(self, progress: bool = True) -> dict[str, Any]:
        setup_process()
        self.teacher.training = True
        total = self.config.episodes
        start = time.perf_counter()
        bar = tqdm(
            total=total,
            initial=min(self.episodes_done, total),
            unit="episode",
            desc=f"train {self.config.teacher}",
            disable=not progress,
        )
        last_ckpt = self.episodes_done
        executor = make_executor(self.workers, self.config.executor, self.config.address)
        board = (
            TrainingLog(self.out, self.episodes_done, self.teacher_steps)
            if self.tensorboard and self.episodes_done < total
            else None
        )
        with bar, executor, closing_log(board):
            while self.episodes_done < total:
                batch_start, cpu_start = time.perf_counter(), time.process_time()
                self.worker_seconds = 0.0
                # Exploration noise of in-process episodes and the updates' sampling noise,
                # seeded per round from the counter: a training resumed from a checkpoint
                # draws exactly what the uninterrupted one drew.
                torch.manual_seed(derive_seed(self.config.seed, "torch", self.episodes_done))
                eps, summaries = self.collect(executor)
                wall = (time.perf_counter() - batch_start) / len(eps)
                cpu = (time.process_time() - cpu_start + self.worker_seconds) / len(eps)
                for ep, summary in zip(eps, summaries):
                    row = self._log(ep, summary, wall, cpu)
                    if board is not None:
                        board.episode(row, summary)
                self.episodes_done += len(eps)
                bar.update(len(eps))
                bar.set_postfix(ret=f"{row['return']:.2f}", len=row["sequence_length"])
                if self.episodes_done - last_ckpt >= self.config.checkpoint_every:
                    self.checkpoint()
                    last_ckpt = self.episodes_done
        if last_ckpt != self.episodes_done or not (self.out / CHECKPOINTS / LATEST).is_file():
            self.checkpoint()
        finish_run_dir(self.out, "train")
        return {
            "episodes_done": self.episodes_done,
            "teacher_steps": self.teacher_steps,
            "wall_seconds": time.perf_counter() - start,
            "checkpoint": str(resolve_checkpoint(self.out)),
        }


def trainable_teachers() -> list[str]:
    return [name for name in TEACHERS if is_trainable(name)]


def train_teacher(
    config: TrainConfig,
    out: str | os.PathLike,
    *,
    resume: bool = False,
    progress: bool = True,
    tensorboard: bool | None = None,
) -> dict[str, Any]:
    """``utsd train-teacher``: start (or resume) training in ``out``; return the loop's totals.
    ``tensorboard``: write ``out/tensorboard/`` (None: when the extra is installed)."""
    trainer = TeacherTrainer(config, out, tensorboard=tensorboard)
    if resume:
        trainer.resume()
        write_yaml_atomic(
            Path(out) / "config.yaml", {**config.to_dict(), "mdp": dataclasses.asdict(trainer.mdp)}
        )
    else:
        trainer.start()
    return trainer.train(progress=progress)
