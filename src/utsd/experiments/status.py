"""Where a comparison stands (``utsd status DIR``): which teacher trainings and held-out runs
are finished, where each unfinished training would resume, and what is left, estimated from
the comparison's own timings. A long comparison is built over several sittings with
``--resume``; this says what the next one has to do before it starts, and reads files only.

Estimates are process seconds as measured in this directory (a training's episodes' and a
run's ``process_seconds``, a lockstep block's shared by its members; ``wall_seconds``, which a
busy machine inflates, only where no record kept process time), so they hold for the machine
they were measured on. An unfinished training is priced per student it will draw, a student
not measured yet at its teacher's mean (and marked so); a teacher with nothing measured yet is
counted as unknown, never guessed.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from utsd.errors import UTSDError
from utsd.experiments.compare import comparison_training, plan_runs
from utsd.experiments.compare_config import CompareConfig, checkpoint_for
from utsd.experiments.jobs import SUMMARY_EXTRAS
from utsd.experiments.train_config import TrainConfig, planned_students, training_progress
from utsd.report.aggregate import cost_seconds, run_seconds
from utsd.report.training import read_trainings
from utsd.runtime.checkpoint import resolve_checkpoint
from utsd.runtime.seeding import using_seeding
from utsd.students.population import load_population
from utsd.teachers import is_trainable


def training_state(out: Path, total: int, logged: int) -> dict[str, Any]:
    """One training directory with ``logged`` metric rows: the episode its newest checkpoint
    resumes from (``resume_from``; 0 where none) and whether it reached ``total``."""
    try:
        progress = training_progress(out, resolve_checkpoint(out))
    except UTSDError:
        progress = None
    resume_from = progress[0] if progress else 0
    return {
        "episodes": total,
        "logged": logged,
        "resume_from": resume_from,
        "finished": resume_from >= total,
    }


def comparison_status(root: str) -> dict[str, Any]:
    """The state of the comparison in ``root`` (see the module docstring), as plain data."""
    cfg_path = os.path.join(root, "config.yaml")
    if not os.path.isfile(cfg_path):
        raise UTSDError(f"{root} holds no comparison (no config.yaml): start it with utsd compare")
    config = CompareConfig.from_yaml(cfg_path)
    default_episodes = {f.name: f.default for f in dataclasses.fields(TrainConfig)}["episodes"]
    total = int(config.train.get("episodes", default_episodes))
    rows = read_trainings(root)
    trainings: dict[str, Any] = {}
    given: dict[str, Any] = {}
    for teacher in filter(is_trainable, config.teachers):
        if teacher in config.teacher_checkpoints:
            given[teacher] = given_status(config, teacher)
            continue
        logs = rows.get(teacher, {})
        seeds = {
            f"seed{k}": training_state(
                Path(root, "train", teacher, f"seed{k}"), total, len(logs.get(f"seed{k}", []))
            )
            for k in config.seed_range
        }
        logged = [r for name in seeds for r in logs.get(name, [])]
        per_episode = float(np.mean(best_costs(logged))) if logged else None
        left = sum(total - s["resume_from"] for s in seeds.values() if not s["finished"])
        trainings[teacher] = {
            "seeds": seeds,
            "seconds_per_episode": per_episode,
            "episodes_left": left,
            "seconds_left": None if per_episode is None else left * per_episode,
            "students_left": None,
        }
        students = students_left(config, teacher, seeds)
        if students is not None:
            priced = price_students(students, teacher, rows, per_episode)
            trainings[teacher]["students_left"] = priced
            if all(p["seconds_per_episode"] is not None for p in priced):
                trainings[teacher]["seconds_left"] = sum(
                    p["episodes"] * p["seconds_per_episode"] for p in priced
                )
    runs = run_status(config, root)
    return {
        "root": root,
        "domain": config.domain,
        "teachers": list(config.teachers),
        "seeds": config.seeds,
        "trainings": trainings,
        "given": given,
        "runs": runs,
        "complete": all(t["episodes_left"] == 0 for t in trainings.values())
        and all(r["done"] == r["expected"] for r in runs["teachers"].values()),
    }


def best_costs(rows: list[dict[str, Any]]) -> list[float]:
    """The process seconds of the rows that kept them, or, where none did, every row's
    :func:`cost_seconds` (wall time): a busy machine inflates wall time, so rows measured in
    process time are preferred wherever there are some."""
    kept = [float(r["process_seconds"]) for r in rows if r.get("process_seconds") is not None]
    return kept or [cost_seconds(r) for r in rows]


def students_left(
    config: CompareConfig, teacher: str, seeds: dict[str, Any]
) -> dict[str, int] | None:
    """Episodes left per student label over ``teacher``'s unfinished trainings (what each
    resumed training's population will draw: :func:`planned_students`); None where the plan
    cannot be made here (e.g. a population file that is not on this machine)."""
    out: dict[str, int] = {}
    built = None
    try:
        for k in config.seed_range:
            state = seeds[f"seed{k}"]
            if state["finished"]:
                continue
            plan = comparison_training(config, teacher, k, config.validation)
            if built is None:  # one family and population for all the seeds
                family = plan.make_family()
                built = family, load_population(family, "train", plan.population)
            with using_seeding(plan.seeding):
                planned = planned_students(plan, state["resume_from"], built)
            for label, n in planned:
                out[label] = out.get(label, 0) + n
    except UTSDError:
        return None
    return out


def price_students(
    students: dict[str, int],
    teacher: str,
    rows: dict[str, dict[str, list[dict[str, Any]]]],
    per_episode: float | None,
) -> list[dict[str, Any]]:
    """Each student label's episodes left and its price per episode, from the first of: this
    teacher's rows of that student that kept process time (``measured``: the teacher), any
    teacher's such rows ("any teacher"), this teacher's wall-time rows of it, any teacher's;
    else the teacher's mean over all its rows (``measured``: None), else None."""

    def of(label: str, teachers: list[str], kept: bool) -> list[float]:
        return [
            cost_seconds(r)
            for t in teachers
            for seed_rows in rows.get(t, {}).values()
            for r in seed_rows
            if r.get("student") == label and (r.get("process_seconds") is not None) == kept
        ]

    out = []
    for label, n in students.items():
        price, measured = per_episode, None
        for kept in (True, False):
            own, others = of(label, [teacher], kept), of(label, list(rows), kept)
            if own or others:
                price = float(np.mean(own or others))
                measured = teacher if own else "any teacher"
                break
        out.append(
            {"student": label, "episodes": n, "seconds_per_episode": price, "measured": measured}
        )
    return out


def given_status(config: CompareConfig, teacher: str) -> dict[str, Any]:
    """A teacher given as ``teacher_checkpoints``: its path and the seeds whose checkpoint is
    not ready yet (e.g. another comparison still training it)."""
    path = config.teacher_checkpoints[teacher]
    waiting = []
    for k in config.seed_range:
        try:
            checkpoint_for(path, k)
        except UTSDError:
            waiting.append(f"seed{k}")
    return {"path": path, "waiting": waiting}


def run_status(config: CompareConfig, root: str) -> dict[str, Any]:
    """Finished held-out runs per teacher, and the process seconds the missing ones should
    take: per held-out student, the mean over its finished runs (any teacher)."""
    jobs = plan_runs(config, root, {}, [])
    per_student: dict[int, list[float]] = defaultdict(list)
    done_of: dict[str, list[bool]] = defaultdict(list)
    missing = []
    for job in jobs:
        path = os.path.join(job["out"], "summary.json")
        student = job[SUMMARY_EXTRAS]["student_index"]
        done = os.path.isfile(path)
        done_of[job["teacher"]].append(done)
        if not done:
            missing.append(student)
            continue
        with open(path) as fh:
            summary = json.load(fh)
        per_student[student].append(run_seconds(summary))
    priced = [float(np.mean(per_student[s])) for s in missing if per_student.get(s)]
    seconds, unknown = sum(priced), len(missing) - len(priced)
    return {
        "teachers": {t: {"done": sum(d), "expected": len(d)} for t, d in done_of.items()},
        "seconds_left": seconds,
        "runs_not_estimated": unknown,
    }


def _priced(item: dict[str, Any]) -> str:
    """``LABEL N × S s`` (``*``: this student not measured yet, priced at the teacher's
    mean; ``†``: measured in another teacher's training only)."""
    price = item["seconds_per_episode"]
    mark = {None: "*", "any teacher": "†"}.get(item["measured"], "")
    return f"{item['student']} {item['episodes']} × " + (
        "?" if price is None else f"{price:.0f} s{mark}"
    )


def format_status(status: dict[str, Any], workers: int = 2) -> str:
    """The status as the lines ``utsd status`` prints."""
    runs = status["runs"]
    done = sum(r["done"] for r in runs["teachers"].values())
    expected = sum(r["expected"] for r in runs["teachers"].values())
    lines = [
        f"{status['root']}: {status['domain']}, {len(status['teachers'])} teachers, "
        f"{status['seeds']} seeds; " + ("complete" if status["complete"] else "not complete"),
    ]
    train_left, unknown = 0.0, []
    for teacher, t in status["trainings"].items():
        seeds = t["seeds"]
        finished = [n for n, s in seeds.items() if s["finished"]]
        fresh = [n for n, s in seeds.items() if not s["finished"] and not s["resume_from"]]
        parts = [f"{len(finished)}/{len(seeds)} done"]
        parts += [
            f"{n} at {s['resume_from']}/{s['episodes']}"
            for n, s in seeds.items()
            if not s["finished"] and s["resume_from"]
        ]
        if fresh:
            parts.append(f"{', '.join(fresh)} from the start")
        if t["seconds_per_episode"] is not None:
            parts.append(f"{t['seconds_per_episode']:.0f} s/episode")
        lines.append(f"  train {teacher}: {'; '.join(parts)}")
        if t.get("students_left"):
            lines.append("    left: " + ", ".join(map(_priced, t["students_left"])))
        if t["episodes_left"]:
            if t["seconds_left"] is None:
                unknown.append(teacher)
            else:
                train_left += t["seconds_left"]
    for teacher, g in status.get("given", {}).items():
        waiting = g["waiting"]
        lines.append(
            f"  given {teacher}: {g['path']}; "
            + (f"not ready yet: {', '.join(waiting)}" if waiting else "every seed ready")
        )
    lines.append(
        "  runs: "
        + ", ".join(f"{t} {r['done']}/{r['expected']}" for t, r in runs["teachers"].items())
    )
    lines.append(f"runs: {done} of {expected} finished")
    left = train_left + runs["seconds_left"]
    note = []
    if unknown:
        note.append(f"trainings of {', '.join(unknown)} not estimated (nothing measured yet)")
    marks = [
        i["measured"] for t in status["trainings"].values() for i in t.get("students_left") or []
    ]
    if None in marks:
        note.append("*: a student not measured yet, priced at its teacher's mean")
    if "any teacher" in marks:
        note.append("†: measured in another teacher's training")
    if runs["runs_not_estimated"]:
        note.append(f"{runs['runs_not_estimated']} runs not estimated")
    lines.append(
        f"left: about {train_left / 3600:.1f} process-hours of training and "
        f"{runs['seconds_left'] / 3600:.1f} of runs, so about {left / 3600 / workers:.1f} h "
        f"on {workers} workers" + (f" ({'; '.join(note)})" if note else "")
    )
    return "\n".join(lines)
