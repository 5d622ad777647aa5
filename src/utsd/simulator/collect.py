"""``utsd simulator collect``: real transitions for a domain without records, from cheap teachers.

The teachers are the human sequence, Domain Randomization, direct training and ``random``
fixed sequences (each H θ drawn with the family's ``sample`` from the collection's seed, the
same for every seed and student), on the *training* population only: for seed k, member i of
the population is taught with the student seed ``derive_seed(k, "cl-student", i)``.

Layout (resumable: a run with its ``summary.json`` is never redone, an unfinished one is redone
from its start)::

    DIR/config.yaml
    DIR/runs/<teacher>/seed<k>/<i>-<student>/summary.json, steps.jsonl

Runs of one (teacher, sequence, student spec) on the batched backend train together in
lockstep (``lockstep_runs_job``), which gives the same numbers as one at a time.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from utsd.errors import UTSDError
from utsd.experiments.jobs import SUMMARY_EXTRAS, lockstep_runs_job, sequence_job
from utsd.experiments.protocol import ExperimentProtocol
from utsd.runtime import derive_seed, prepare_run_dir, setup_process
from utsd.runtime.executor import make_executor
from utsd.runtime.rundir import claim_directory, finish_run_dir, read_json, write_yaml_atomic
from utsd.runtime.seeding import seeded_by_config
from utsd.students.backends import auto_backend
from utsd.students.population import load_population

CHEAP_TEACHERS = ("human", "dr", "direct", "random")


@dataclasses.dataclass
class CollectConfig(ExperimentProtocol):
    """What ``utsd simulator collect`` runs (saved as ``DIR/config.yaml``)."""

    teachers: list[str] = dataclasses.field(default_factory=lambda: list(CHEAP_TEACHERS))
    #: Random fixed sequences (the ``random`` teacher), each of H θ.
    random_sequences: int = 3
    seeds: int = 2
    workers: int = 1
    student_backend: str = "auto"

    def __post_init__(self) -> None:
        bad = [t for t in self.teachers if t not in CHEAP_TEACHERS]
        if bad or not self.teachers:
            raise UTSDError(
                f"collect teachers {bad or self.teachers}: choose among {', '.join(CHEAP_TEACHERS)}"
            )
        for key in ("seeds", "workers"):
            v = getattr(self, key)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise UTSDError(f"{key}={v!r} must be a positive integer")
        if not isinstance(self.random_sequences, int) or self.random_sequences < 0:
            raise UTSDError(f"random_sequences={self.random_sequences!r} must be an integer ≥ 0")


def random_sequences(family, count: int, horizon: int, seed: int) -> list[list[Any]]:
    """``count`` fixed sequences of ``horizon`` θ drawn by the family's DR ``sample``."""
    rng = np.random.default_rng(derive_seed(seed, "cl-random"))
    return [
        [family.theta_to_json(family.sample(rng)) for _ in range(horizon)] for _ in range(count)
    ]


def plan_collection(config: CollectConfig, root: str, family) -> list[dict[str, Any]]:
    """Every run of the collection, as :func:`~utsd.experiments.jobs.sequence_job` jobs."""
    mdp = config.mdp_config(family)
    validation_set = config.validation_set(family)
    members = load_population(family, "train", config.population).members
    teachers: list[tuple[str, str, dict[str, Any]]] = []
    for name in config.teachers:
        if name != "random":
            teachers.append((name, name, {}))
            continue
        for j, seq in enumerate(
            random_sequences(family, config.random_sequences, mdp.horizon, config.seed)
        ):
            teachers.append((f"random{j}", "fixed", {"sequence": seq}))
    jobs = []
    for label, teacher, options in teachers:
        for k in range(config.seed, config.seed + config.seeds):
            for i, member in enumerate(members):
                spec = member.with_seed(derive_seed(k, "cl-student", i))
                jobs.append(
                    {
                        "domain": config.domain,
                        "domain_options": config.domain_options,
                        "teacher": teacher,
                        "teacher_options": options,
                        "student": spec.to_dict(),
                        "run_seed": derive_seed(k, "cl-run", i),
                        "student_backend": auto_backend(family, spec, config.student_backend),
                        "mdp": dataclasses.asdict(mdp),
                        "validation_set": validation_set,
                        "out": os.path.join(root, "runs", label, f"seed{k}", f"{i}-{spec.label}"),
                        SUMMARY_EXTRAS: {"collect_teacher": label, "teacher_seed": k},
                    }
                )
    return jobs


def _groups(jobs: list[dict[str, Any]]) -> list[list[dict[str, Any]]]:
    """Jobs that can train in lockstep (batched, same teacher, options and spec) together."""
    groups: dict[str, list[dict[str, Any]]] = {}
    out = []
    for job in jobs:
        if job["student_backend"] != "batched":
            out.append([job])
            continue
        spec = {k: v for k, v in job["student"].items() if k != "seed"}
        key = json.dumps([job["teacher"], job["teacher_options"], spec], sort_keys=True)
        if key not in groups:
            groups[key] = []
            out.append(groups[key])
        groups[key].append(job)
    return out


def _run_group(group: list[dict[str, Any]]) -> list[int]:
    if len(group) == 1:
        return [sequence_job(group[0])["sequence_length"]]
    return [s["sequence_length"] for s in lockstep_runs_job(group)]


@seeded_by_config
def collect(config: CollectConfig, out: str, resume: bool = False, progress: bool = True) -> dict:
    """Run (or, with ``resume``, finish) the collection in ``out``; returns its totals."""
    family = config.make_family()
    config.check(family)
    root = Path(out)
    if resume and (root / "config.yaml").is_file():
        claim_directory(out, "collect", resume=True)
        old = CollectConfig.from_yaml(str(root / "config.yaml")).to_dict()
        changed = sorted(k for k, v in config.to_dict().items() if old.get(k) != v)
        if changed:
            raise UTSDError(
                f"--resume: {out} was collected with other settings ({', '.join(changed)}); "
                "give the same settings, or another --out"
            )
    else:
        prepare_run_dir(out, kind="collect")
    setup_process()
    write_yaml_atomic(root / "config.yaml", config.to_dict())
    jobs = plan_collection(config, str(root), family)
    todo = [j for j in jobs if not (Path(j["out"]) / "summary.json").is_file()]
    groups = _groups(todo)
    bar = tqdm(
        total=len(jobs),
        initial=len(jobs) - len(todo),
        unit="run",
        desc="collect",
        disable=not progress,
    )
    with bar, make_executor(config.workers, "process", None) as executor:
        if config.workers == 1:
            results = (_run_group(g) for g in groups)
        else:
            results = (r for _, r in executor.map(_run_group, groups))
        for lengths in results:
            bar.update(len(lengths))
    finish_run_dir(root, "collect")
    envs = sum(read_json(Path(j["out"]) / "summary.json")["sequence_length"] for j in jobs)
    return {"runs": len(jobs), "student_environments": int(envs), "out": str(root)}
