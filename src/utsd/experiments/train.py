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

Parallel collection (``workers`` > 1) needs a teacher that splits acting from learning:

- ``build(validation_size)`` creates its networks;
- ``policy_state()`` returns picklable weights (+ context) for acting;
- ``load_policy_state(state, seed)`` turns a fresh teacher in a worker into a pure actor
  with its own exploration seed;
- ``episode_record()`` returns the worker's episode as plain data;
- ``learn_from(records)`` stores the records and updates in the main process.

A batch of ``workers`` episodes then runs in worker processes with the same policy, and the
teacher learns from all of them before the next batch. Episode e always gets the student seed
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
from typing import Any, Mapping

import torch
from tqdm.auto import tqdm

from utsd.domains import make_family
from utsd.domains.base import EnvFamily
from utsd.errors import UTSDError
from utsd.experiments.run import run_sequence
from utsd.runtime import (derive_seed, prepare_run_dir, read_json, setup_process,
                          write_json_atomic, write_text_atomic, write_yaml_atomic)
from utsd.runtime.config import dataclass_from_mapping, load_yaml_mapping
from utsd.runtime.checkpoint import CHECKPOINTS, LATEST, resolve_checkpoint
from utsd.runtime.executor import default_workers, make_executor
from utsd.students import make_student, parse_spec
from utsd.students.population import Population, load_population
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import Teacher, make_teacher

PARALLEL_API = ("build", "policy_state", "load_policy_state", "episode_record", "learn_from")
TRAINER_STATE = "trainer.json"
KEEP_CHECKPOINTS = 2


TRAIN_BACKENDS = ("auto", "batched", "sb3")


def resolve_train_backend(family: EnvFamily, population: Population, backend: str,
                          teacher: Teacher | None = None) -> str:
    """``auto`` → ``batched`` if ``family`` overrides ``make_population_vec`` (it steps a whole
    population natively), the teacher can act in lockstep copies, and the population has members
    the batched backend trains; else ``sb3``. Explicit choices pass through."""
    if backend != "auto":
        return backend
    if type(family).make_population_vec is EnvFamily.make_population_vec:
        return "sb3"
    if teacher is not None and not all(hasattr(teacher, m) for m in PARALLEL_API):
        return "sb3"
    try:
        batchable(family, population)
    except UTSDError:
        return "sb3"
    return "batched"


@dataclasses.dataclass
class TrainConfig:
    """Configuration of ``utsd train-teacher`` (saved as ``DIR/config.yaml``)."""

    domain: str = "bitflip"
    domain_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    teacher: str = "meta"
    teacher_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    population: str | None = None
    validation_set: list[Any] | None = None
    mdp: dict[str, Any] = dataclasses.field(default_factory=dict)
    episodes: int = 320
    workers: int | None = None
    checkpoint_every: int = 10
    seed: int = 0
    #: "sb3": one SB3 student per episode (serial or in worker processes); "batched": each
    #: round of ``batch_students`` episodes is split into one lockstep batch per worker, whose
    #: students (one sampled spec) the population-batched backend trains together (PPO and DQN
    #: members of the population only); "auto": batched where the family steps a population
    #: natively (Bit-Flipping), else sb3.
    student_backend: str = "auto"
    batch_students: int = 16

    def __post_init__(self) -> None:
        if self.student_backend not in TRAIN_BACKENDS:
            raise UTSDError(f"unknown student backend {self.student_backend!r}; choose one of: "
                            f"{', '.join(TRAIN_BACKENDS)}")
        if not isinstance(self.batch_students, int) or self.batch_students < 1:
            raise UTSDError(f"batch_students={self.batch_students!r} must be a positive integer")
        for key in ("episodes", "checkpoint_every"):
            val = getattr(self, key)
            if not isinstance(val, int) or isinstance(val, bool) or val < 1:
                raise UTSDError(f"{key}={val!r} must be a positive integer")
        if self.workers is not None and (not isinstance(self.workers, int) or self.workers < 1):
            raise UTSDError(f"workers={self.workers!r} must be a positive integer")

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "config") -> "TrainConfig":
        return dataclass_from_mapping(cls, data, source)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _collect_episode(job: dict[str, Any]) -> tuple[dict[str, Any], Any]:
    """Worker: act with a shipped policy for one whole teacher episode; return (summary,
    episode record). Module-level so spawned workers can import it."""
    setup_process()
    family = make_family(job["domain"], **job["domain_options"])
    teacher = make_teacher(job["teacher"], family, **job["teacher_options"])
    teacher.load_policy_state(job["policy_state"], derive_seed(job["episode_seed"], "actions"))
    teacher.training = True
    spec = parse_spec(job["spec"])
    summary = run_sequence(family, teacher, make_student(family, spec),
                           TeacherMDPConfig.from_dict(job["mdp"]), job["episode_seed"],
                           validation_set=job["validation_set"],
                           make_student_fn=lambda s: make_student(family, spec.with_seed(s)))
    return summary, teacher.episode_record()


def _collect_lockstep_job(job: dict[str, Any]) -> list[tuple[dict[str, Any], Any]]:
    """Worker: one lockstep batch (``collect_lockstep``) with a shipped policy."""
    from utsd.experiments.lockstep import collect_lockstep

    setup_process()
    family = make_family(job["domain"], **job["domain_options"])
    return collect_lockstep(family, job["teacher"], job["teacher_options"], job["policy_state"],
                            parse_spec(job["spec"]), job["student_seeds"], job["episode_seeds"],
                            TeacherMDPConfig.from_dict(job["mdp"]), job["validation_set"])


class TeacherTrainer:
    """The generic train-teacher loop over one training directory."""

    def __init__(self, config: TrainConfig, out: str | os.PathLike):
        self.config = config
        self.out = Path(out)
        self.family = make_family(config.domain, **config.domain_options)
        self.population = load_population(self.family, "train", config.population)
        self.mdp = TeacherMDPConfig.from_dict(config.mdp)
        self.validation_set = [self.family.validate(t, bounds="any") for t in
                               (config.validation_set or self.family.default_validation_set())]
        self.teacher: Teacher = make_teacher(config.teacher, self.family,
                                             **config.teacher_options)
        if not self.teacher.trainable:
            raise UTSDError(f"teacher {config.teacher!r} does not learn; train-teacher needs a "
                            "trainable teacher (meta, single-task, ...)")
        self.workers = config.workers or default_workers()
        #: The backend in use (``auto`` resolved for this family and population).
        self.backend = resolve_train_backend(self.family, self.population,
                                             config.student_backend, self.teacher)
        if self.backend == "batched":
            # Each worker trains one lockstep batch of ``batch_students`` students at a time.
            self.population = batchable(self.family, self.population)
        needs_actors = self.workers > 1 or self.backend == "batched"
        if needs_actors and not all(hasattr(self.teacher, m) for m in PARALLEL_API):
            raise UTSDError(f"teacher {config.teacher!r} cannot collect episodes in worker "
                            "processes; use --workers 1")
        self.episodes_done = 0
        self.teacher_steps = 0

    # ----------------------------------------------------------------- directory
    @property
    def metrics_path(self) -> Path:
        return self.out / "metrics.jsonl"

    def start(self) -> None:
        prepare_run_dir(self.out)
        write_yaml_atomic(self.out / "config.yaml",
                          {**self.config.to_dict(), "mdp": dataclasses.asdict(self.mdp)})

    def resume(self) -> None:
        """Load the newest checkpoint and forget metric rows written after it. A run stopped
        before its first checkpoint (its config written, no ``checkpoints/latest.json``) had
        nothing to keep: it starts again from episode 0."""
        if (self.out / "config.yaml").is_file() and not (self.out / CHECKPOINTS / LATEST).is_file():
            if self.metrics_path.is_file():
                write_text_atomic(self.metrics_path, "")
            return
        ckpt = resolve_checkpoint(self.out)
        self.teacher.load(str(ckpt))
        state = read_json(ckpt / TRAINER_STATE)
        try:
            self.episodes_done = int(state["episodes_done"])
            self.teacher_steps = int(state["teacher_steps"])
        except (KeyError, TypeError, ValueError):
            raise UTSDError(f"{ckpt / TRAINER_STATE} is corrupt (no episode counters)") from None
        if getattr(self.teacher, "policy_only", False) and self.episodes_done < self.config.episodes:
            raise UTSDError(f"{ckpt} is a policy-only checkpoint (utsd compact): training cannot "
                            f"continue from episode {self.episodes_done} to "
                            f"{self.config.episodes}; keep full checkpoints to train further")
        if self.metrics_path.is_file():
            kept = []
            for line in self.metrics_path.read_text().splitlines():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a line cut off by the interruption
                if row.get("episode", 0) < self.episodes_done:
                    kept.append(line)
            write_text_atomic(self.metrics_path, "".join(k + "\n" for k in kept))

    def checkpoint(self) -> Path:
        name = f"ep{self.episodes_done:06d}"
        folder = self.out / CHECKPOINTS
        target = folder / name
        self.teacher.save(str(target))
        write_json_atomic(target / TRAINER_STATE, {
            "episodes_done": self.episodes_done, "teacher_steps": self.teacher_steps,
            "teacher": self.config.teacher, "seed": self.config.seed})
        write_json_atomic(folder / LATEST, {"checkpoint": name})
        old = sorted(p for p in folder.iterdir() if p.is_dir() and p.name.startswith("ep"))
        for stale in old[:-KEEP_CHECKPOINTS]:
            shutil.rmtree(stale, ignore_errors=True)
        return target

    # ----------------------------------------------------------------- collection
    def _episode_job(self, episode: int) -> tuple[int, Any, int]:
        member, spec = self.population.sample(self.config.seed, episode)
        return member, spec, derive_seed(self.config.seed, "episode", episode)

    def _run_serial(self, episode: int) -> dict[str, Any]:
        member, spec, seed = self._episode_job(episode)
        family = self.family
        summary = run_sequence(family, self.teacher, make_student(family, spec), self.mdp, seed,
                               validation_set=self.validation_set,
                               make_student_fn=lambda s: make_student(family, spec.with_seed(s)))
        return {**summary, "member": member}

    def _worker_job(self, state: Any, spec) -> dict[str, Any]:
        """What a worker needs to act with the shipped policy ``state`` on students of
        ``spec`` (plain data, picklable)."""
        return {"domain": self.config.domain, "domain_options": self.config.domain_options,
                "teacher": self.config.teacher, "teacher_options": self.config.teacher_options,
                "policy_state": state, "spec": spec.to_dict(), "mdp": self.config.mdp,
                "validation_set": self.validation_set}

    def _run_parallel(self, executor, episodes: list[int]) -> list[dict[str, Any]]:
        self.teacher.build(len(self.validation_set))
        state = self.teacher.policy_state()
        jobs, members = [], []
        for ep in episodes:
            member, spec, seed = self._episode_job(ep)
            members.append(member)
            jobs.append({**self._worker_job(state, spec), "episode_seed": seed})
        results: list[Any] = [None] * len(jobs)
        for i, res in executor.map(_collect_episode, jobs):
            results[i] = res
        metrics = self.teacher.learn_from([rec for _, rec in results])
        return [{**summary, "member": m, "teacher_metrics": metrics}
                for (summary, _), m in zip(results, members)]

    def _lockstep_batches(self, start: int) -> list[list[int]]:
        """The next round of ``batch_students`` episodes, split into one lockstep batch per
        worker (each of one sampled spec), so the teacher learns as often as with one worker."""
        episodes = list(range(start, min(self.config.episodes, start + self.config.batch_students)))
        size = -(-len(episodes) // min(self.workers, len(episodes)))
        return [episodes[i:i + size] for i in range(0, len(episodes), size)]

    def _run_lockstep(self, executor, batches: list[list[int]]) -> list[dict[str, Any]]:
        """A round of lockstep batches (one sampled spec's students each, trained together):
        in this process with one worker, else one batch per worker process; the teacher then
        learns from every episode of the round."""
        from utsd.experiments.lockstep import collect_lockstep

        self.teacher.build(len(self.validation_set))
        state = self.teacher.policy_state()
        jobs, members = [], []
        for episodes in batches:
            member, spec = self.population.sample(self.config.seed, episodes[0])
            members.append(member)
            jobs.append({**self._worker_job(state, spec),
                         "student_seeds": [derive_seed(self.config.seed, "student", e)
                                           for e in episodes],
                         "episode_seeds": [derive_seed(self.config.seed, "episode", e)
                                           for e in episodes]})
        if len(jobs) == 1:
            job = jobs[0]
            results = [collect_lockstep(
                self.family, self.config.teacher, self.config.teacher_options, state,
                parse_spec(job["spec"]), job["student_seeds"], job["episode_seeds"], self.mdp,
                self.validation_set)]
        else:
            results = [None] * len(jobs)
            for i, res in executor.map(_collect_lockstep_job, jobs):
                results[i] = res
        flat = [(summary, rec, m) for res, m in zip(results, members) for summary, rec in res]
        metrics = self.teacher.learn_from([rec for _, rec, _ in flat])
        return [{**summary, "member": m, "teacher_metrics": metrics} for summary, _, m in flat]

    def _log(self, episode: int, summary: dict[str, Any], wall: float) -> dict[str, Any]:
        self.teacher_steps += summary["sequence_length"]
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
            "wall_seconds": wall,
            **{k: v for k, v in (summary.get("teacher_metrics") or {}).items()},
        }
        with open(self.metrics_path, "a") as fh:
            fh.write(json.dumps(row) + "\n")
        return row

    def train(self, progress: bool = True) -> dict[str, Any]:
        setup_process()
        # Exploration noise of in-process episodes, reproducible from the seed and the counter.
        torch.manual_seed(derive_seed(self.config.seed, "torch", self.episodes_done))
        self.teacher.training = True
        total = self.config.episodes
        start = time.perf_counter()
        bar = tqdm(total=total, initial=min(self.episodes_done, total), unit="episode",
                   desc=f"train {self.config.teacher}", disable=not progress)
        last_ckpt = self.episodes_done
        with bar, make_executor(self.workers) as executor:
            while self.episodes_done < total:
                batch_start = time.perf_counter()
                if self.backend == "batched":
                    batches = self._lockstep_batches(self.episodes_done)
                    eps = [e for batch in batches for e in batch]
                    summaries = self._run_lockstep(executor, batches)
                elif self.workers == 1:
                    eps = [self.episodes_done]
                    summaries = [self._run_serial(self.episodes_done)]
                else:
                    eps = list(range(self.episodes_done,
                                     min(total, self.episodes_done + self.workers)))
                    summaries = self._run_parallel(executor, eps)
                wall = (time.perf_counter() - batch_start) / len(eps)
                for ep, summary in zip(eps, summaries):
                    row = self._log(ep, summary, wall)
                self.episodes_done += len(eps)
                bar.update(len(eps))
                bar.set_postfix(ret=f"{row['return']:.2f}", len=row["sequence_length"])
                if self.episodes_done - last_ckpt >= self.config.checkpoint_every:
                    self.checkpoint()
                    last_ckpt = self.episodes_done
        if last_ckpt != self.episodes_done or not (self.out / CHECKPOINTS / LATEST).is_file():
            self.checkpoint()
        return {"episodes_done": self.episodes_done, "teacher_steps": self.teacher_steps,
                "wall_seconds": time.perf_counter() - start,
                "checkpoint": str(resolve_checkpoint(self.out))}


def batchable(family, population: Population) -> Population:
    """The members of ``population`` that the population-batched backend can train."""
    from utsd.students.batched import check_batched_spec

    keep = []
    for spec, weight in zip(population.members, population.weights):
        try:
            check_batched_spec(family, spec)
        except UTSDError:
            continue
        keep.append((spec, weight))
    if not keep:
        raise UTSDError(f"population {population.name} has no member the batched backend can "
                        "train (PPO and DQN only); use --student-backend sb3")
    return Population(population.name + "(batched)", tuple(s for s, _ in keep),
                      tuple(w for _, w in keep))


def compact_training(out: str | os.PathLike) -> Path | None:
    """Shrink a finished training directory to one policy-only checkpoint (``utsd compact``).

    The newest checkpoint is loaded and saved again with only what acting needs (see the
    teacher's ``save(policy_only=True)``), ``checkpoints/latest.json`` is switched to it, and
    only then are the full checkpoints removed, so an interruption leaves a usable directory.
    Teachers without policy-only checkpoints (small already, e.g. PAIRED) and directories
    compacted before are left alone (None). A training that has not finished raises: it still
    needs its full checkpoint to resume.
    """
    out = Path(out)
    config = load_train_config(out)
    ckpt = resolve_checkpoint(out)
    state = read_json(ckpt / TRAINER_STATE)
    done = int(state.get("episodes_done", 0)) if isinstance(state, dict) else 0
    if done < config.episodes:
        raise UTSDError(f"{out}: training stopped at episode {done} of {config.episodes}; "
                        "finish it (--resume) before compacting")
    family = make_family(config.domain, **config.domain_options)
    teacher = make_teacher(config.teacher, family, **config.teacher_options)
    if not teacher.policy_checkpoints:
        return None
    teacher.load(str(ckpt))
    if getattr(teacher, "policy_only", False):
        return None
    folder = out / CHECKPOINTS
    target = folder / f"{ckpt.name}-policy"
    teacher.save(str(target), policy_only=True)
    write_json_atomic(target / TRAINER_STATE, state)
    write_json_atomic(folder / LATEST, {"checkpoint": target.name})
    for stale in folder.iterdir():
        if stale.is_dir() and stale != target:
            shutil.rmtree(stale, ignore_errors=True)
    return target


def load_train_config(out: str | os.PathLike) -> TrainConfig:
    path = Path(out) / "config.yaml"
    if not path.is_file():
        raise UTSDError(f"--resume: {out} holds no training run (no config.yaml)")
    return TrainConfig.from_mapping(load_yaml_mapping(path), source=str(path))


def train_teacher(config: TrainConfig, out: str | os.PathLike, *, resume: bool = False,
                  progress: bool = True) -> dict[str, Any]:
    """``utsd train-teacher``: start (or resume) training in ``out``; return the loop's totals."""
    trainer = TeacherTrainer(config, out)
    if resume:
        trainer.resume()
        write_yaml_atomic(Path(out) / "config.yaml",
                          {**config.to_dict(), "mdp": dataclasses.asdict(trainer.mdp)})
    else:
        trainer.start()
    return trainer.train(progress=progress)
