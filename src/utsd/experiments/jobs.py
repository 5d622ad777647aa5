"""The one worker entry point: a job description in (plain data), a summary out.

Every experiment runs its sequences through :func:`sequence_job`, in this process or in a worker
of any executor: ``utsd compare``'s runs, ``utsd transfer``'s, and the episodes that
``utsd train-teacher`` collects with a shipped policy. :func:`lockstep_job` is its lockstep form
for training episodes (one sampled spec's students trained together by a batched population),
:func:`lockstep_runs_job` for several sequence jobs of one spec on the batched backend.

A job is a mapping with

- ``domain``, ``domain_options``; ``mdp`` (teacher-MDP settings over the domain's), and
  ``validation_set`` (a list of θ as JSON values);
- ``teacher``, ``teacher_options``, and either ``checkpoint`` (a trained teacher's directory),
  or ``policy_state`` (an actor of a teacher in training: it explores with its own seed and the
  result carries its ``episode_record``), or neither (a teacher that does not learn);
- ``student`` (a full spec mapping, seed included), ``student_backend`` (default ``sb3``);
- ``run_seed``; optionally ``out``, a run directory that gets ``steps.jsonl`` (one row per
  teacher step, as it happens) and ``summary.json`` (written atomically, last).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.runtime import derive_seed, setup_process, write_json_atomic
from utsd.runtime.checkpoint import LATEST, policy_checkpoint_name, resolve_checkpoint
from utsd.students import make_student, parse_spec
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import Teacher, make_teacher

#: Keys of a job copied into nothing but the summary (bookkeeping of the caller).
SUMMARY_EXTRAS = "summary_extras"
#: The key of a training episode's summary that carries its steps' rows (the teacher-MDP
#: transitions; ``utsd train-teacher`` writes them to ``transitions.jsonl``).
TRANSITIONS = "transitions"


def job_checkpoint(path: str) -> str:
    """The checkpoint folder a job loads: ``path``, or, where ``utsd compact`` replaced it
    since the job was planned (a finished training compacted while its comparison ran), the
    policy-only checkpoint of the same episode that its training now points to."""
    folder = Path(path)
    if folder.exists() or not (folder.parent / LATEST).is_file():
        return path
    latest = resolve_checkpoint(folder.parent)
    return str(latest) if latest.name == policy_checkpoint_name(folder.name) else path


def job_teacher(job: dict[str, Any], family) -> Teacher:
    """The job's teacher: loaded from its checkpoint, an actor of a shipped policy, or new."""
    teacher = make_teacher(job["teacher"], family, **job.get("teacher_options", {}))
    if job.get("checkpoint"):
        teacher.load(job_checkpoint(job["checkpoint"]))
    elif job.get("policy_state") is not None:
        teacher.load_policy_state(job["policy_state"], derive_seed(job["run_seed"], "actions"))
        teacher.training = True
    return teacher


def sequence_job(job: dict[str, Any]) -> dict[str, Any]:
    """Run one training sequence as the job describes; return its summary (with
    ``episode_record`` for an actor of a shipped policy). Module-level so that spawned workers
    can import it."""
    from utsd.experiments.run import run_sequence

    setup_process()
    family = make_family(job["domain"], **job.get("domain_options", {}))
    teacher = job_teacher(job, family)
    spec = parse_spec(job["student"], family.student_defaults)
    backend = job.get("student_backend", "sb3")
    mdp = TeacherMDPConfig.for_family(family, job.get("mdp"))
    out = job.get("out")
    log = _run_log(out)
    rows: list[dict[str, Any]] = []

    def on_step(row: dict[str, Any]) -> None:
        rows.append(row)
        if log is not None:
            log.write(json.dumps(row) + "\n")
            log.flush()

    try:
        summary = run_sequence(
            family,
            teacher,
            make_student(family, spec, backend),
            mdp,
            job["run_seed"],
            validation_set=job["validation_set"],
            make_student_fn=lambda s: make_student(family, spec.with_seed(s), backend),
            on_step=on_step,
        )
    finally:
        if log is not None:
            log.close()
    summary.update(job.get(SUMMARY_EXTRAS) or {})
    if out:
        write_json_atomic(os.path.join(out, "summary.json"), summary)
    if job.get("policy_state") is not None:
        summary["episode_record"] = teacher.episode_record()
        summary[TRANSITIONS] = rows
    return summary


def lockstep_job(job: dict[str, Any]) -> list[dict[str, Any]]:
    """One lockstep batch: a teacher episode per seed of ``student_seeds`` (with
    ``episode_seeds``), all students of the job's spec trained together; each summary carries
    its ``episode_record``."""
    from utsd.experiments.lockstep import collect_lockstep

    setup_process()
    family = make_family(job["domain"], **job.get("domain_options", {}))
    results = collect_lockstep(
        family,
        job["teacher"],
        job.get("teacher_options", {}),
        job["policy_state"],
        parse_spec(job["student"], family.student_defaults),
        job["student_seeds"],
        job["episode_seeds"],
        TeacherMDPConfig.for_family(family, job.get("mdp")),
        job["validation_set"],
        backend=job.get("student_backend", "batched"),
    )
    return [{**summary, "episode_record": record} for summary, record in results]


def _run_log(out: str | None):
    """The open ``steps.jsonl`` of a run directory (None without one)."""
    if not out:
        return None
    os.makedirs(out, exist_ok=True)
    return open(os.path.join(out, "steps.jsonl"), "w")


def lockstep_runs_job(jobs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Sequence jobs that differ only in their seeds, teacher checkpoint and run directory, of
    one spec on the batched backend, run as one lockstep population; each run directory gets
    what :func:`sequence_job` writes, and its summary ``lockstep_members`` (how many ran
    together: each summary's ``wall_seconds`` is the whole batch's)."""
    from utsd.experiments.lockstep import teach_lockstep

    setup_process()
    first = jobs[0]
    family = make_family(first["domain"], **first.get("domain_options", {}))
    specs = [parse_spec(j["student"], family.student_defaults) for j in jobs]
    shared = ("domain", "domain_options", "teacher", "teacher_options", "mdp", "validation_set")
    if any(j.get(k) != first.get(k) for j in jobs for k in shared) or any(
        s.with_seed(0) != specs[0].with_seed(0) or j.get("student_backend") != "batched"
        for s, j in zip(specs, jobs)
    ):
        raise UTSDError("lockstep runs must share teacher, protocol and student spec (batched)")
    logs = [_run_log(j.get("out")) for j in jobs]

    def on_step(i: int, row: dict[str, Any]) -> None:
        if logs[i] is not None:
            logs[i].write(json.dumps(row) + "\n")
            logs[i].flush()

    try:
        results = teach_lockstep(
            family,
            specs[0],
            [s.seed for s in specs],
            lambda i: job_teacher(jobs[i], family),
            [j["run_seed"] for j in jobs],
            TeacherMDPConfig.for_family(family, first.get("mdp")),
            first["validation_set"],
            on_step=on_step,
        )
    finally:
        for log in logs:
            if log is not None:
                log.close()
    summaries = []
    for job, (summary, _) in zip(jobs, results):
        summary.update(job.get(SUMMARY_EXTRAS) or {})
        summary["lockstep_members"] = len(jobs)
        if job.get("out"):
            write_json_atomic(os.path.join(job["out"], "summary.json"), summary)
        summaries.append(summary)
    return summaries


def timed_sequence_job(job: dict[str, Any]) -> tuple[list[dict[str, Any]], float]:
    """A worker's share of a training round without lockstep: one episode (a list, like a
    lockstep batch's), and the process seconds it took."""
    start = time.process_time()
    summary = sequence_job(job)
    return [summary], time.process_time() - start


def timed_lockstep_job(job: dict[str, Any]) -> tuple[list[dict[str, Any]], float]:
    """A worker's share of a lockstep training round: its batch's summaries, and the process
    seconds they took together."""
    start = time.process_time()
    summaries = lockstep_job(job)
    return summaries, time.process_time() - start
