"""``utsd compare``: every teacher on the same held-out students, seeds and protocol.

Layout of a comparison directory::

    DIR/config.yaml                                   the resolved comparison config
    DIR/train/<teacher>/seed<k>/                      trained teachers (checkpoints, metrics)
    DIR/runs/<teacher>/seed<k>/<i>-<student>/         one training sequence each:
        summary.json, steps.jsonl
    DIR/results.json, DIR/report.md, DIR/figures/     built by ``utsd report DIR``

Fairness: for seed k, student i gets the same seed under every teacher, so every teacher meets
exactly the same students; teachers that learn are trained with seed k on the training
population only and meet the held-out students first here. Runs are independent jobs on an
executor; a finished run (its ``summary.json`` exists, written atomically) is never redone with
``--resume``, an unfinished one is redone from its start. Teacher trainings that each use one
process (``train: {workers: 1}``) run side by side on the same executor; other trainings run
one after another, each spreading its own episodes over its workers.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from tqdm.auto import tqdm

from utsd.errors import UTSDError
from utsd.experiments.compare_config import CompareConfig, checkpoint_for
from utsd.experiments.compare_resume import (  # noqa: F401 (resume_conflicts: public here too)
    any_run_made,
    check_only,
    only_seeds,
    resume_conflicts,
)
from utsd.experiments.jobs import SUMMARY_EXTRAS, lockstep_runs_job, sequence_job
from utsd.experiments.train_config import SIMULATOR_REFUSED, TrainConfig
from utsd.runtime import derive_seed, setup_process
from utsd.runtime.config import load_yaml_mapping
from utsd.runtime.executor import (
    check_capacity,
    check_workers,
    executor_workers,
    make_executor,
)
from utsd.runtime.lock import (
    LOCK_FILE,
    directory_lock,
    lock_directory,
    releasing_locks,
    unlock_directory,
)
from utsd.runtime.rundir import claim_directory, finish_run_dir, write_manifest, write_yaml_atomic
from utsd.runtime.seeding import LEGACY_SEEDING, seeded_by_config
from utsd.teachers import is_trainable

__all__ = ["CompareConfig", "checkpoint_for", "plan_runs", "run_comparison", "run_job"]

#: Seconds a call waits for another call's short hold of a comparison directory (setting it
#: up, building its report) before it is refused.
SETUP_WAIT = 60.0


def teacher_lock(teacher: str) -> str:
    """The lock file of one teacher's part of a comparison (its runs and trainings): calls
    with ``--only`` on different teachers share the directory, two on one teacher do not."""
    return f"{LOCK_FILE}.teacher.{re.sub(r'[^A-Za-z0-9_.-]', '_', teacher)}"


def run_job(job: dict[str, Any]) -> dict[str, Any]:
    """One training sequence of the comparison (:func:`~utsd.experiments.jobs.sequence_job`,
    which writes its run directory); the numbers the progress bar shows."""
    return progress_row(job, sequence_job(job))


def progress_row(job: dict[str, Any], summary: dict[str, Any]) -> dict[str, Any]:
    """What the progress bar shows of one finished run."""
    return {
        "out": job["out"],
        "sequence_length": summary["sequence_length"],
        "final_test_score": summary["final_test_score"],
    }


def plan_runs(
    config: CompareConfig,
    root: str,
    checkpoints: Mapping[tuple[str, int], str],
    validation_set: list[Any],
    teachers: Sequence[str] | None = None,
) -> list[dict[str, Any]]:
    """Every (teacher, seed, held-out student) job of the comparison, or of its ``teachers``
    (:func:`~utsd.experiments.jobs.sequence_job` descriptions)."""
    family = config.make_family()
    specs = config.held_out_specs(family)
    backends = [config.run_backend(family, spec) for spec in specs]
    jobs = []
    for teacher in config.teachers if teachers is None else teachers:
        mdp = dataclasses.asdict(config.mdp_config(family, config.mdp_for(teacher)))
        for k in config.seed_range:
            for i, spec in enumerate(specs):
                checkpoint = checkpoints.get((teacher, k))
                jobs.append(
                    {
                        "domain": config.domain,
                        "domain_options": config.domain_options,
                        "teacher": teacher,
                        "teacher_options": config.teacher_options.get(teacher, {}),
                        "checkpoint": checkpoint,
                        "student": spec.with_seed(derive_seed(k, "heldout-student", i)).to_dict(),
                        "run_seed": derive_seed(k, "run", i),
                        "student_backend": backends[i],
                        "mdp": mdp,
                        "validation_set": validation_set,
                        "out": os.path.join(root, "runs", teacher, f"seed{k}", f"{i}-{spec.label}"),
                        SUMMARY_EXTRAS: {
                            "teacher_seed": k,
                            "student_index": i,
                            "checkpoint": checkpoint,
                            # recorded where it is not the default (absent = sb3), so records
                            # made before the option existed still reproduce to the letter
                            **({"student_backend": backends[i]} if backends[i] != "sb3" else {}),
                        },
                    }
                )
    return jobs


def work_items(config: CompareConfig, jobs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The comparison's jobs as units of work, ``{"jobs": [...], "lockstep": bool}``: one job
    each, or with ``lockstep_runs`` = N the batched-backend jobs of one (teacher, held-out
    student) in blocks of the seeds k with the same k // N."""
    items: list[dict[str, Any]] = []
    blocks: dict[tuple[str, int, int], list[dict[str, Any]]] = {}
    for job in jobs:
        if config.lockstep_runs and job["student_backend"] == "batched":
            extras = job[SUMMARY_EXTRAS]
            key = (
                job["teacher"],
                extras["student_index"],
                extras["teacher_seed"] // config.lockstep_runs,
            )
            if key not in blocks:
                blocks[key] = []
                items.append({"jobs": blocks[key], "lockstep": True})
            blocks[key].append(job)
        else:
            items.append({"jobs": [job], "lockstep": False})
    return items


def run_item(item: dict[str, Any], run: Callable = run_job) -> list[dict[str, Any]]:
    """Run one unit of :func:`work_items` (a single job with ``run``) and return what
    :func:`run_job` returns for each of its jobs."""
    if not item["lockstep"]:
        return [run(job) for job in item["jobs"]]
    return [progress_row(j, s) for j, s in zip(item["jobs"], lockstep_runs_job(item["jobs"]))]


TrainFn = Callable[..., str]


def comparison_training(
    config: CompareConfig, teacher: str, seed: int, validation: Any
) -> TrainConfig:
    """The training config of ``teacher``'s seed ``seed`` in a comparison: its protocol and
    training population, the comparison's ``train:`` settings, and ``validation`` (θ, or the
    comparison's own setting where only the plan matters)."""
    train = dict(config.train)
    if teacher in SIMULATOR_REFUSED:  # they learn from returns on θ: real students only
        train.pop("simulator", None)
        train.pop("sim_episodes", None)
    # the training's own test tracking (the teacher never sees it; see TeacherMDPConfig)
    track = {"track_test": train.pop("track_test")} if "track_test" in train else {}
    return TrainConfig(
        domain=config.domain,
        domain_options=config.domain_options,
        teacher=teacher,
        teacher_options=config.teacher_options.get(teacher, {}),
        population=config.population,
        validation=validation,
        mdp={**config.mdp_for(teacher), **track},
        seed=seed,
        seeding=config.seeding,
        executor=config.executor,
        address=config.address,
        **train,
    )


def train_for_comparison(
    config: CompareConfig,
    teacher: str,
    seed: int,
    out: str,
    resume: bool,
    validation_set: list[Any],
    progress: bool = False,
    tensorboard: bool = False,
) -> str:
    """Train ``teacher`` with seed ``seed`` on the training population; return its checkpoint.

    With ``resume`` a finished training is reused and an interrupted one continues;
    ``tensorboard`` writes the training's ``tensorboard/`` logs.
    """
    from utsd.experiments.train import train_teacher
    from utsd.runtime.checkpoint import resolve_checkpoint

    train_cfg = comparison_training(config, teacher, seed, validation_set)
    started = os.path.isfile(os.path.join(out, "config.yaml"))
    if resume and started:
        metrics = os.path.join(out, "metrics.jsonl")
        done = sum(1 for _ in open(metrics)) if os.path.isfile(metrics) else 0
        if done >= train_cfg.episodes:
            try:
                return str(resolve_checkpoint(out))
            except UTSDError:
                pass
    train_teacher(
        train_cfg, out, resume=resume and started, progress=progress, tensorboard=tensorboard
    )
    return str(resolve_checkpoint(out))


def train_job(job: dict[str, Any]) -> str:
    """One teacher training of a comparison in a worker process (picklable); its checkpoint."""
    setup_process()
    return train_for_comparison(
        CompareConfig.from_mapping(job["config"]),
        job["teacher"],
        job["seed"],
        job["out"],
        job["resume"],
        job["validation_set"],
        tensorboard=job.get("tensorboard", False),
    )


@seeded_by_config
@releasing_locks
def run_comparison(
    config: CompareConfig,
    root: str,
    *,
    workers: int | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    train_fn: TrainFn | None = None,
    tensorboard: bool = False,
    only: Sequence[str] | None = None,
) -> dict[str, Any] | None:
    """Train what needs training, run every job, and build the report. ``tensorboard``: the
    trainings (``root/train/<teacher>/seed<k>/``) write TensorBoard logs.

    ``only``: this call trains and runs only these of the comparison's teachers; the stored
    config keeps every teacher, so a later call continues with the others. An entry
    ``TEACHER@K`` trains only that seed of the teacher, and its runs are left for later
    (:func:`only_seeds`). The report is built
    (and returned) once every teacher's runs exist, else None is returned."""
    from utsd.report.build import build_report

    chosen = check_only(only, config.teachers)
    restricted = only_seeds(only, config.seed_range)
    config.validate(now=chosen)
    check_workers(workers)
    check_capacity(workers, config.executor, config.address)
    if resume and overwrite:
        raise UTSDError("--resume continues a comparison and --overwrite replaces it: give one")
    now = json.loads(json.dumps(config.to_dict()))
    # One call at a time sets the comparison up (its directory checked, its config compared
    # and written), holding the directory's lock; the teachers it works on stay locked until
    # it ends (each training directory by its trainer too), so calls with --only on other
    # teachers share the directory and a second call on the same teacher is refused.
    # overwrite removes only what utsd wrote there (runs, trained teachers, report...)
    claim_directory(root, "compare", overwrite=overwrite, resume=resume, wait=SETUP_WAIT)
    try:
        for teacher in chosen:
            if teacher not in restricted:
                lock_directory(root, f"{teacher}'s part of comparison", name=teacher_lock(teacher))
        unchanged = False
        if resume and os.path.isfile(os.path.join(root, "config.yaml")):
            earlier = load_yaml_mapping(os.path.join(root, "config.yaml"), "comparison config")
            conflicts = resume_conflicts(earlier, now, runs_made=any_run_made(root))
            if conflicts:
                raise UTSDError(
                    f"{root} holds a comparison with a different config (changed: "
                    f"{', '.join(conflicts)}); resume it with the same settings or choose "
                    "another --out"
                )
            defaults = {
                **json.loads(json.dumps(CompareConfig().to_dict())),
                "seeding": LEGACY_SEEDING,
            }
            unchanged = {**defaults, **earlier} == now
        else:
            write_manifest(root, "compare", complete=False)
        if not unchanged:  # a record resumed as it was keeps its file as written
            write_yaml_atomic(os.path.join(root, "config.yaml"), config.to_dict())
    finally:
        unlock_directory(root)
    family = config.make_family()
    validation_set = [
        family.theta_to_json(t) for t in config.validation_set(family, progress=progress)
    ]
    checkpoints: dict[tuple[str, int], str] = {}
    to_train = []
    for teacher in filter(is_trainable, chosen):
        for k in config.seed_range:
            if teacher in restricted and k not in restricted[teacher]:
                continue
            if teacher in config.teacher_checkpoints:
                checkpoints[(teacher, k)] = checkpoint_for(config.teacher_checkpoints[teacher], k)
            else:
                to_train.append((teacher, k, os.path.join(root, "train", teacher, f"seed{k}")))
    n_workers = executor_workers(workers, config.executor, config.address)
    if (
        train_fn is None
        and n_workers > 1
        and config.train.get("workers") == 1
        and len(to_train) > 1
    ):
        # One-process trainings are independent: run them side by side, one per worker.
        jobs = [
            {
                "config": config.to_dict(),
                "teacher": t,
                "seed": k,
                "out": out,
                "resume": resume,
                "validation_set": validation_set,
                "tensorboard": tensorboard,
            }
            for t, k, out in to_train
        ]
        with tqdm(total=len(jobs), desc="train teachers", disable=not progress) as bar:
            trainers = make_executor(n_workers, config.executor, config.address)
            for i, ckpt in trainers.map(train_job, jobs):
                checkpoints[to_train[i][:2]] = ckpt
                bar.update(1)
    else:
        extra = {} if train_fn else {"tensorboard": tensorboard}
        train_fn = train_fn or train_for_comparison
        for teacher, k, out in tqdm(
            to_train, desc="train teachers", disable=not progress or not to_train
        ):
            checkpoints[(teacher, k)] = train_fn(
                config, teacher, k, out, resume, validation_set, progress=progress, **extra
            )
    for teacher, k, out in to_train:
        if not os.path.exists(checkpoints[(teacher, k)]):
            # compacted since it finished (e.g. `utsd compact` while other teachers trained):
            # its training directory now holds the policy-only checkpoint
            checkpoints[(teacher, k)] = checkpoint_for(out, k)
    # a teacher trained on some seeds only this time has its runs made by a later call
    jobs = plan_runs(
        config,
        root,
        checkpoints,
        validation_set,
        teachers=[t for t in chosen if t not in restricted],
    )
    # a block with an unfinished run is redone whole (its finished runs are rewritten too)
    todo = [
        item
        for item in work_items(config, jobs)
        if not all(os.path.isfile(os.path.join(j["out"], "summary.json")) for j in item["jobs"])
    ]
    executor = make_executor(workers, config.executor, config.address)
    with tqdm(
        total=len(jobs),
        initial=len(jobs) - sum(len(item["jobs"]) for item in todo),
        desc="runs",
        unit="run",
        disable=not progress,
    ) as bar:
        for _, results in executor.map(functools.partial(run_item, run=run_job), todo):
            bar.update(len(results))
            res = results[-1]
            bar.set_postfix(
                last=f"len {res['sequence_length']} score {res['final_test_score']:.2f}"
            )
    # The comparison as stored now: a call beside this one (``--only``) may have added teachers.
    with directory_lock(root, wait=SETUP_WAIT):
        current = CompareConfig.from_yaml(os.path.join(root, "config.yaml"))
        if runs_left(current, root, validation_set):
            return None
        results = build_report(root)
        finish_run_dir(root, "compare")
    return results


def runs_left(config: CompareConfig, root: str, validation_set: list[Any]) -> int:
    """How many of the comparison's runs (every teacher's) have no summary yet in ``root``."""
    jobs = plan_runs(config, root, {}, validation_set)
    return sum(not os.path.isfile(os.path.join(j["out"], "summary.json")) for j in jobs)
