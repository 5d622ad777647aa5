"""The tracked full-protocol record ``results/compare-bitflip-full`` still reproduces.

The record was made from the repository root with::

    utsd compare --config configs/bitflip/compare_full.yaml --workers 2 \
        --out results/compare-bitflip-full --resume

Its trained teachers are kept (compacted) under ``train/<teacher>/seed<k>/``, so the runs can
be redone from them without training again. The claim checked here is exact reproduction on
the same machine: floats are compared exactly, through their JSON text.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
from pathlib import Path
from typing import Any

import pytest

from utsd.domains import make_family
from utsd.experiments.compare import (
    CompareConfig,
    checkpoint_for,
    plan_runs,
    run_comparison,
    run_job,
)
from utsd.runtime.seeding import LEGACY_SEEDING, using_seeding
from utsd.teachers import is_trainable

REPO = Path(__file__).resolve().parents[2]
RECORD = REPO / "results" / "compare-bitflip-full"
#: Summary keys that may differ between two runs of the same job: the times it took, and the
#: checkpoint path (the record's is relative to the repository root, a new run's is not).
UNSTABLE = {"wall_seconds", "process_seconds", "checkpoint"}
#: Keys utsd records since the record was made (the full teacher-MDP transitions of every
#: step, for the student simulator): a rerun has them, the record does not.
ADDED_SINCE = {
    "initial_validation_encoding",
    "initial_test_scores",
    "validation_set_sha256",
    "test_set_sha256",
    "student",
    "validation_before",
    "validation_after",
    "test_before",
    "test_after",
}


@pytest.fixture
def record(monkeypatch) -> Path:
    if (
        not (RECORD / "config.yaml").is_file()
        or not (RECORD / "runs").is_dir()
        or not (RECORD / "train").is_dir()
    ):
        pytest.skip("the record results/compare-bitflip-full is absent")
    # The record was made from the repository root, and a domain's configs (its populations)
    # are looked up relative to the working directory first.
    monkeypatch.chdir(REPO)
    return RECORD


def _config() -> CompareConfig:
    return CompareConfig.from_yaml(str(RECORD / "config.yaml"))


def _canon(value: Any) -> str:
    """Exact, type-preserving text of a JSON value (1 and 1.0 differ, NaN equals NaN)."""
    return json.dumps(value, sort_keys=True)


def _numbers(value: Any) -> list[float] | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return [float(value)]
    if isinstance(value, list):
        out = [_numbers(v) for v in value]
        return None if any(v is None for v in out) else [x for v in out for x in v]
    if isinstance(value, dict):
        return _numbers([value[k] for k in sorted(value)])
    return None


def _describe(key: str, old: Any, new: Any) -> str:
    """One line on how ``new`` differs from the recorded ``old``."""
    a, b = _numbers(old), _numbers(new)
    if (
        a is not None
        and b is not None
        and len(a) == len(b)
        and (not isinstance(old, dict) or sorted(old) == sorted(new))
    ):
        diffs = [abs(x - y) for x, y in zip(a, b) if not (math.isnan(x) and math.isnan(y))]
        rel = [
            abs(x - y) / max(abs(x), abs(y))
            for x, y in zip(a, b)
            if x != y and not (math.isnan(x) or math.isnan(y))
        ]
        return (
            f"{key}: {sum(d != 0 for d in diffs)}/{len(a)} numbers differ, max abs diff "
            f"{max(diffs, default=0.0):.3g}, max rel diff {max(rel, default=0.0):.3g}"
            f" (recorded {_canon(old)[:120]}, now {_canon(new)[:120]})"
        )
    return f"{key}: recorded {_canon(old)[:200]}, now {_canon(new)[:200]}"


def _summary_diffs(stored: dict[str, Any], new: dict[str, Any]) -> list[str]:
    out = []
    for key in sorted((set(stored) | set(new)) - UNSTABLE):
        if key not in new:
            out.append(f"{key}: recorded, missing now")
        elif key not in stored:
            if key not in ADDED_SINCE:
                out.append(f"{key}: new key (not in the record): {_canon(new[key])[:200]}")
        elif _canon(stored[key]) != _canon(new[key]):
            out.append(_describe(key, stored[key], new[key]))
    return out


def _rows(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _step_diffs(stored: Path, new: Path) -> list[str]:
    if not stored.is_file():
        return []
    if not new.is_file():
        return ["steps.jsonl: recorded, not written now"]
    old_rows, new_rows = _rows(stored), _rows(new)
    out = []
    if len(old_rows) != len(new_rows):
        out.append(f"steps.jsonl: {len(old_rows)} rows recorded, {len(new_rows)} now")
    for j, (a, b) in enumerate(zip(old_rows, new_rows)):
        for key in sorted(set(a) | (set(b) - ADDED_SINCE)):
            if key not in a or key not in b or _canon(a[key]) != _canon(b[key]):
                out.append(_describe(f"steps.jsonl row {j} {key}", a.get(key), b.get(key)))
    return out


def _cheapest(jobs: list[dict[str, Any]], root: Path) -> dict[str, dict[str, Any]]:
    """Per teacher, the job whose recorded run was fastest (ties: lowest seed, then index)."""
    best: dict[str, tuple[tuple[float, int, int], dict[str, Any]]] = {}
    for job in jobs:
        rel = Path(job["out"]).relative_to(root)  # runs/<teacher>/seed<k>/<i>-<student>
        wall = json.loads((RECORD / rel / "summary.json").read_text())["wall_seconds"]
        seed, index = int(rel.parts[2].removeprefix("seed")), int(rel.parts[3].split("-")[0])
        key = (float(wall), seed, index)
        if job["teacher"] not in best or key < best[job["teacher"]][0]:
            best[job["teacher"]] = (key, job)
    return {t: job for t, (_, job) in best.items()}


@pytest.mark.slow
def test_one_run_per_teacher_reproduces(record, tmp_path):
    config = _config()
    # the record's config names no seeding scheme: it was made with the legacy one, and its
    # jobs are planned and run here (not through run_comparison) under that scheme
    assert config.seeding == LEGACY_SEEDING
    with using_seeding(config.seeding):
        _reproduce_one_run_per_teacher(record, tmp_path, config)


def _reproduce_one_run_per_teacher(record: Path, tmp_path: Path, config: CompareConfig) -> None:
    family = make_family(config.domain, **config.domain_options)
    validation_set = [family.theta_to_json(t) for t in config.validation_set(family)]
    checkpoints = {
        (teacher, k): checkpoint_for(str(record / "train" / teacher / f"seed{k}"), k)
        for teacher in filter(is_trainable, config.teachers)
        for k in config.seed_range
    }
    jobs = plan_runs(config, str(tmp_path), checkpoints, validation_set)
    # the plan is the record's: one recorded run directory per job, and nothing else
    planned = {Path(j["out"]).relative_to(tmp_path) for j in jobs}
    recorded = {p.parent.relative_to(record) for p in (record / "runs").glob("*/*/*/summary.json")}
    assert planned == recorded

    chosen = _cheapest(jobs, tmp_path)
    assert sorted(chosen) == sorted(config.teachers)
    problems = {}
    for teacher in config.teachers:
        job = chosen[teacher]
        rel = Path(job["out"]).relative_to(tmp_path)
        stored = json.loads((record / rel / "summary.json").read_text())
        # the recorded run used the same trained teacher (its path is relative to the repo)
        if stored.get("checkpoint") is None or job["checkpoint"] is None:
            assert stored.get("checkpoint") is None and job["checkpoint"] is None, rel
        else:
            assert (REPO / stored["checkpoint"]).resolve() == Path(job["checkpoint"]).resolve()
        run_job(job)
        new = json.loads((Path(job["out"]) / "summary.json").read_text())
        diffs = _summary_diffs(stored, new) + _step_diffs(
            record / rel / "steps.jsonl", Path(job["out"]) / "steps.jsonl"
        )
        print(
            f"{rel}: recorded {stored['wall_seconds']:.1f} s, now {new['wall_seconds']:.1f} s, "
            f"{'reproduced exactly' if not diffs else f'{len(diffs)} difference(s)'}"
        )
        if diffs:
            problems[str(rel)] = diffs
    assert not problems, "runs that did not reproduce exactly:\n" + "\n".join(
        f"{rel}:\n  " + "\n  ".join(d) for rel, d in problems.items()
    )


def _tree(root: Path) -> dict[str, str | None]:
    """Every file (its SHA-256) and directory (None) under ``root``: the runs, the trained
    teachers, the config and the report with its figures."""
    return {
        str(path.relative_to(root)): (
            hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None
        )
        for path in sorted(root.rglob("*"))
    }


@pytest.mark.slow
def test_compare_resume_is_a_noop(record, tmp_path):
    copy = tmp_path / "compare-bitflip-full"
    shutil.copytree(record, copy)
    before = _tree(copy)
    assert sum(p.endswith("summary.json") for p in before) == len(
        list((record / "runs").glob("*/*/*/summary.json"))
    )
    run_comparison(_config(), str(copy), workers=1, resume=True, progress=False)
    after = _tree(copy)
    assert sorted(set(after) - set(before)) == [], "new files or run directories appeared"
    assert sorted(set(before) - set(after)) == [], "files or directories disappeared"
    changed = sorted(p for p in before if before[p] != after[p])
    assert changed == [], f"resume changed {len(changed)} file(s): {changed[:10]}"
