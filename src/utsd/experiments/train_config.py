"""The configuration of ``utsd train-teacher`` (:class:`TrainConfig`, saved as
``DIR/config.yaml``) and the choice of student backend for a training population."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

from utsd.domains.base import EnvFamily
from utsd.errors import UTSDError
from utsd.experiments.protocol import ExperimentProtocol
from utsd.runtime import read_json
from utsd.runtime.executor import check_executor, default_workers, executor_workers
from utsd.students import check_student
from utsd.students.population import Population, load_population
from utsd.teachers import LearningTeacher, Teacher

#: The loop's counters saved beside every checkpoint.
TRAINER_STATE = "trainer.json"
TRAIN_BACKENDS = ("auto", "batched", "sb3")
#: Trainable teachers that need real students: their regret comes from returns on θ.
SIMULATOR_REFUSED = ("paired", "minimax")


def resolve_train_backend(
    family: EnvFamily, population: Population, backend: str, teacher: Teacher | None = None
) -> str:
    """``auto`` → ``batched`` if ``family`` steps a whole population natively
    (``steps_natively``), the teacher learns (its actors run in lockstep copies), and the
    population has members the batched backend trains; else ``sb3``. Explicit choices pass
    through."""
    if backend != "auto":
        return backend
    if not family.steps_natively:
        return "sb3"
    if teacher is not None and not isinstance(teacher, LearningTeacher):
        return "sb3"
    try:
        batchable(family, population)
    except UTSDError:
        return "sb3"
    return "batched"


@dataclasses.dataclass
class TrainConfig(ExperimentProtocol):
    """Configuration of ``utsd train-teacher`` (saved as ``DIR/config.yaml``): the protocol
    (domain, MDP, validation set, training population, seed) plus the teacher and the loop."""

    teacher: str = "meta"
    teacher_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    episodes: int = 320
    workers: int | None = None
    #: Where collection jobs run: "process" (local worker processes) or "ray" (Ray tasks on a
    #: local Ray, or on the cluster at ``address``, e.g. "auto").
    executor: str = "process"
    address: str | None = None
    checkpoint_every: int = 10
    #: "sb3": one SB3 student per episode (serial or in worker processes); "batched": each
    #: round of ``batch_students`` episodes is split into one lockstep batch per worker, whose
    #: students (one sampled spec) the population-batched backend trains together (PPO and DQN
    #: members of the population only); "auto": batched where the family steps a population
    #: natively, else sb3.
    student_backend: str = "auto"
    batch_students: int = 16
    #: A student simulator (``utsd simulator fit --out SIM``): the first ``sim_episodes`` of
    #: the ``episodes`` are taught to simulated students (``simulator:SIM``, in lockstep
    #: batches of ``batch_students``), the rest to real students as without one.
    simulator: str | None = None
    sim_episodes: int = 0

    def __post_init__(self) -> None:
        if self.simulator is None and self.sim_episodes:
            raise UTSDError("sim_episodes needs a simulator (--simulator SIM)")
        if self.simulator is not None:
            if not isinstance(self.simulator, str) or not self.simulator:
                raise UTSDError(f"simulator={self.simulator!r} must be a simulator directory")
            n = self.sim_episodes
            if not isinstance(n, int) or isinstance(n, bool) or not 0 < n <= self.episodes:
                raise UTSDError(
                    f"sim_episodes={n!r} must be a positive integer of at most episodes="
                    f"{self.episodes!r}"
                )
            if self.teacher in SIMULATOR_REFUSED:
                raise UTSDError(
                    f"teacher {self.teacher!r} learns from its students' returns on θ, which a "
                    "simulated student does not have: train it on real students"
                )
        if self.student_backend not in TRAIN_BACKENDS and not str(self.student_backend).startswith(
            "simulator:"
        ):
            raise UTSDError(
                f"unknown student backend {self.student_backend!r}; choose one of: "
                f"{', '.join(TRAIN_BACKENDS)}"
            )
        if not isinstance(self.batch_students, int) or self.batch_students < 1:
            raise UTSDError(f"batch_students={self.batch_students!r} must be a positive integer")
        for key in ("episodes", "checkpoint_every"):
            val = getattr(self, key)
            if not isinstance(val, int) or isinstance(val, bool) or val < 1:
                raise UTSDError(f"{key}={val!r} must be a positive integer")
        if self.workers is not None and (not isinstance(self.workers, int) or self.workers < 1):
            raise UTSDError(f"workers={self.workers!r} must be a positive integer")
        check_executor(self.executor, self.address)


def lockstep_backend(backend: str) -> bool:
    """True where ``backend`` trains many students of one spec together (``batched``, or a
    backend with a population such as ``simulator:SIM``)."""
    from utsd.students import get_backend

    return backend != "sb3" and get_backend(backend).make_population is not None


def batchable(family, population: Population, backend: str = "batched") -> Population:
    """The members of ``population`` that the population backend ``backend`` can train."""
    keep = []
    for spec, weight in zip(population.members, population.weights):
        try:
            check_student(family, spec, backend)
        except UTSDError:
            continue
        keep.append((spec, weight))
    if not keep:
        raise UTSDError(
            f"population {population.name} has no member the {backend} backend can "
            "train; use --student-backend sb3"
        )
    return Population(
        population.name + "(batched)", tuple(s for s, _ in keep), tuple(w for _, w in keep)
    )


def round_jobs(
    start: int, total: int, batch_students: int, workers: int, lockstep: bool
) -> list[list[int]]:
    """The episodes of the training round that begins at ``start``, one list per job (a job's
    students are of one sampled spec): a lockstep round's ``batch_students`` episodes split
    into one batch per worker, so the teacher learns as often whatever the number of workers;
    without lockstep, one episode per worker."""
    if not lockstep:
        return [[e] for e in range(start, min(total, start + workers))]
    episodes = list(range(start, min(total, start + batch_students)))
    size = -(-len(episodes) // min(workers, len(episodes)))
    return [episodes[i : i + size] for i in range(0, len(episodes), size)]


def round_plan(
    config: TrainConfig, backend: str, workers: int, start: int
) -> list[tuple[bool, tuple[int, ...]]]:
    """Every job a training with ``config`` runs from episode ``start`` (a round's first) to
    its end with ``workers`` workers and the real-student backend ``backend``, in order, each
    as (run serially in the trainer, its episodes). Two worker counts give the same results
    from ``start`` on exactly where their plans are the same: each job's students are of the
    spec its first episode samples, and the teacher learns after every round."""
    out, episode = [], start
    while episode < config.episodes:
        simulated = bool(config.simulator) and episode < config.sim_episodes
        phase, end = (
            (f"simulator:{config.simulator}", config.sim_episodes)
            if simulated
            else (backend, config.episodes)
        )
        lockstep = lockstep_backend(phase)
        serial = not lockstep and workers == 1
        for episodes in round_jobs(episode, end, config.batch_students, workers, lockstep):
            out.append((serial, tuple(episodes)))
            episode = episodes[-1] + 1
    return out


def check_resume_workers(
    config: TrainConfig, backend: str, start: int, before: int | None, now: int
) -> None:
    """Refuse resuming a training at episode ``start`` with ``now`` workers where it ran with
    ``before`` (None: not known, a checkpoint written before they were recorded) and the
    change alters its results."""
    if before is None or before == now:
        return
    if round_plan(config, backend, before, start) != round_plan(config, backend, now, start):
        raise UTSDError(
            f"resuming with {now} workers: this training ran with {before}, and with {now} its "
            "rounds would split differently (each job trains students of the spec its first "
            "episode draws, the teacher learns after each round), so its results would differ "
            f"from an uninterrupted run; resume with --workers {before}"
        )


def planned_students(
    config: TrainConfig, start: int = 0, built: tuple[EnvFamily, Population] | None = None
) -> list[tuple[str, int]]:
    """(student label, episodes) of every job a training with ``config`` runs from episode
    ``start`` to its end, in order. What the training population draws is fixed by the seed
    (:meth:`Population.sample` of each job's first episode), so an unfinished training can be
    priced per student before it runs (``utsd status``). ``built``: the config's family and
    training population, where the caller has them already (they are built otherwise)."""
    if built is None:
        family = config.make_family()
        built = family, load_population(family, "train", config.population)
    family, population = built
    backend = resolve_train_backend(family, population, config.student_backend)
    lockstep = lockstep_backend(backend)
    if lockstep:
        population = batchable(family, population, backend)
    if config.workers is None and config.executor == "ray" and config.address is not None:
        workers = default_workers()  # the cluster's size is not asked for a plan
    elif config.workers is not None:
        workers = int(config.workers)  # a plan of a training made on another machine too
    else:
        workers = executor_workers(config.workers, config.executor, config.address)
    out, episode = [], start
    while episode < config.episodes:
        for episodes in round_jobs(
            episode, config.episodes, config.batch_students, workers, lockstep
        ):
            out.append((population.sample(config.seed, episodes[0])[1].label, len(episodes)))
            episode = episodes[-1] + 1
    return out


def load_train_config(out: str | os.PathLike) -> TrainConfig:
    path = Path(out) / "config.yaml"
    if not path.is_file():
        raise UTSDError(f"--resume: {out} holds no training run (no config.yaml)")
    return TrainConfig.from_yaml(str(path))


def training_progress(
    out: str | os.PathLike, checkpoint: str | os.PathLike
) -> tuple[int, int] | None:
    """(episodes done at ``checkpoint``, episodes asked for) where ``out`` is a train-teacher
    directory and ``checkpoint`` one of its checkpoints; None for anything else (a bare
    checkpoint folder, or one without the loop's counters)."""
    config, state = Path(out) / "config.yaml", Path(checkpoint) / TRAINER_STATE
    if not (Path(out) / "checkpoints").is_dir() or not config.is_file() or not state.is_file():
        return None
    try:
        done = int(read_json(state)["episodes_done"])
        episodes = int(TrainConfig.from_yaml(str(config)).episodes)
    except (UTSDError, KeyError, TypeError, ValueError):
        return None
    return done, episodes


def trained_checkpoint(where: str | os.PathLike) -> Path:
    """The checkpoint a run, transfer, design session or comparison uses for ``where``: a
    train-teacher directory must hold a finished training (its latest checkpoint); a checkpoint
    folder named directly is used as it is, finished or not."""
    from utsd.runtime.checkpoint import resolve_checkpoint

    checkpoint = resolve_checkpoint(where)
    progress = training_progress(where, checkpoint)
    if progress is not None and progress[0] < progress[1]:
        raise UTSDError(
            f"teacher checkpoint {where}: its training stopped at episode {progress[0]} of "
            f"{progress[1]}; finish it (--resume the command that made it) or name one of its "
            "checkpoints/epNNNNNN folders to use that one"
        )
    return checkpoint
