"""Adaptation to unseen students (``utsd transfer``): normalized test score vs teacher step.

For every student of a population split (default: the held-out students) and every seed, a
fresh copy of the teacher — a trained checkpoint, or a non-learning baseline such as ``human``
or ``dr`` — designs one sequence for a fresh student. The meta-teacher adapts through its
context only: it starts from the prior for a student it has never seen and re-infers the
posterior after every step; no weights change. Runs are independent jobs on an executor.

Curves: step 0 is the student before any environment; after the teacher MDP terminates (the
student is competent on the validation set) the student trains no more, so its last test score
is carried to the horizon. Output: ``results.json`` (every run, per-student and overall
aggregates) and ``curves.csv`` (one row per student, seed and step).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import os
import time
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from utsd.errors import UTSDError
from utsd.experiments.jobs import sequence_job
from utsd.experiments.protocol import ExperimentProtocol
from utsd.experiments.train_config import trained_checkpoint
from utsd.runtime import derive_seed, prepare_run_dir, write_json_atomic, write_text_atomic
from utsd.runtime.checkpoint import checkpoint_kind
from utsd.runtime.executor import check_capacity, check_executor, check_workers, make_executor
from utsd.runtime.lock import releasing_locks
from utsd.runtime.rundir import finish_run_dir
from utsd.runtime.seeding import seeded_by_config
from utsd.students.population import load_population
from utsd.teachers import make_teacher


@dataclasses.dataclass
class TransferConfig(ExperimentProtocol):
    """What ``utsd transfer`` runs: the protocol plus a teacher, a population split and the
    number of seeds per student."""

    teacher: str | None = None
    teacher_checkpoint: str | None = None
    teacher_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    students: str = "heldout"
    seeds: int = 5
    workers: int | None = None
    #: "process" (local worker processes) or "ray" (Ray tasks; ``address``: a cluster to join).
    executor: str = "process"
    address: str | None = None

    def resolve_teacher(self) -> str:
        """The teacher name: the checkpoint's kind, or the name given for a baseline."""
        if self.teacher_checkpoint is None:
            if self.teacher is None:
                raise UTSDError(
                    "transfer needs --teacher-checkpoint DIR (a trained teacher) or "
                    "--teacher NAME (a baseline such as human or dr)"
                )
            return self.teacher
        kind = checkpoint_kind(self.teacher_checkpoint)
        if self.teacher is not None and self.teacher != kind:
            raise UTSDError(f"--teacher {self.teacher} does not match the checkpoint's {kind!r}")
        return kind


def adaptation_curve(initial: float, scores: list[float], horizon: int) -> list[float]:
    """Test score at teacher steps 0..H, the last score carried past termination."""
    curve = [initial, *scores]
    return curve + [curve[-1]] * (horizon + 1 - len(curve))


def _transfer_job(job: dict[str, Any]) -> dict[str, Any]:
    """One (student, seed) run with a fresh copy of the teacher; module-level for workers."""
    summary = sequence_job(job)
    return {
        "student": job["label"],
        "member": job["member"],
        "seed_index": job["seed_index"],
        "spec": summary["student"],
        "sequence": summary["sequence"],
        "sequence_length": summary["sequence_length"],
        "terminated": summary["terminated"],
        "validation_scores": summary["validation_scores"],
        "curve": adaptation_curve(
            summary["initial_test_score"], summary["test_scores"], summary["horizon"]
        ),
        "final_test_score": summary["final_test_score"],
        "wall_seconds": summary["wall_seconds"],
    }


def _mean_sd(values: list[float]) -> dict[str, float]:
    arr = np.asarray(values, dtype=float)
    return {"mean": float(arr.mean()), "sd": float(arr.std(ddof=1)) if arr.size > 1 else 0.0}


def aggregate(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean ± sd of sequence length and final test score, and the mean curve."""
    return {
        "runs": len(runs),
        "sequence_length": _mean_sd([r["sequence_length"] for r in runs]),
        "final_test_score": _mean_sd([r["final_test_score"] for r in runs]),
        "competent_fraction": float(np.mean([r["terminated"] for r in runs])),
        "mean_curve": np.mean([r["curve"] for r in runs], axis=0).tolist(),
    }


def curves_csv(runs: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["student", "seed_index", "step", "theta", "test_score", "validation_score"])
    for r in runs:
        for step, score in enumerate(r["curve"]):
            theta = r["sequence"][step - 1] if 0 < step <= len(r["sequence"]) else ""
            val = r["validation_scores"][step - 1] if 0 < step <= len(r["sequence"]) else ""
            writer.writerow(
                [
                    r["student"],
                    r["seed_index"],
                    step,
                    theta,
                    f"{score:.6f}",
                    val if val == "" else f"{val:.6f}",
                ]
            )
    return buf.getvalue()


@seeded_by_config
@releasing_locks
def run_transfer(
    config: TransferConfig,
    out: str | os.PathLike,
    *,
    overwrite: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """``utsd transfer``: every (student, seed) run, written to ``out``; returns the results."""
    if not isinstance(config.seeds, int) or config.seeds < 1:
        raise UTSDError(f"--seeds {config.seeds!r} must be a positive integer")
    check_workers(config.workers)
    check_capacity(config.workers, config.executor, config.address)
    check_executor(config.executor, config.address)
    teacher_name = config.resolve_teacher()
    family = config.make_family()
    config.check(family)
    probe = make_teacher(teacher_name, family, **config.teacher_options)
    checkpoint = None
    if config.teacher_checkpoint is not None:
        checkpoint = str(trained_checkpoint(config.teacher_checkpoint))
        probe.load(checkpoint)  # fail here, not in every worker, on a bad checkpoint
    elif probe.trainable:
        raise UTSDError(f"teacher {teacher_name!r} is trainable: give --teacher-checkpoint")
    population = load_population(family, config.students, config.population)
    mdp = config.mdp_config(family)
    validation = config.validation_set(family, progress=progress)
    out_dir = prepare_run_dir(out, overwrite, kind="transfer")
    jobs = []
    for i, spec in enumerate(population.members):
        for s in range(config.seeds):
            jobs.append(
                {
                    "domain": config.domain,
                    "domain_options": config.domain_options,
                    "teacher": teacher_name,
                    "teacher_options": config.teacher_options,
                    "checkpoint": checkpoint,
                    "member": i,
                    "label": spec.label,
                    "seed_index": s,
                    "student": spec.with_seed(derive_seed(config.seed, "transfer", i, s)).to_dict(),
                    "run_seed": derive_seed(config.seed, "transfer-run", i, s),
                    "mdp": dataclasses.asdict(mdp),
                    "validation_set": validation,
                }
            )
    start = time.perf_counter()
    runs: list[dict[str, Any] | None] = [None] * len(jobs)
    with make_executor(config.workers, config.executor, config.address) as executor:
        for idx, res in tqdm(
            executor.map(_transfer_job, jobs),
            total=len(jobs),
            unit="run",
            desc=f"transfer {teacher_name}",
            disable=not progress,
        ):
            runs[idx] = res
    done = [r for r in runs if r is not None]
    per_student = {
        label: aggregate([r for r in done if r["student"] == label])
        for label in dict.fromkeys(r["student"] for r in done)
    }
    results = {
        "teacher": teacher_name,
        "teacher_checkpoint": checkpoint,
        "domain": family.name,
        "students": population.name,
        "seeds": config.seeds,
        "seed": config.seed,
        "seeding": config.seeding,
        "mdp": dataclasses.asdict(mdp),
        "overall": aggregate(done),
        "per_student": per_student,
        "runs": done,
        "wall_seconds": time.perf_counter() - start,
    }
    write_json_atomic(out_dir / "results.json", results)
    write_text_atomic(out_dir / "curves.csv", curves_csv(done))
    finish_run_dir(out_dir, "transfer")
    return results
