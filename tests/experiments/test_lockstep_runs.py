"""Held-out runs taught in lockstep (``compare`` with ``lockstep_runs``): on these small
Bit-Flipping runs the same runs as one job each (in general a member may differ by the rounding
of batched kernels), blocks of seeds k // N, a block with an unfinished run redone whole."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from utsd.cli import main
from utsd.errors import UTSDError
from utsd.experiments.compare import CompareConfig, plan_runs, run_comparison, work_items
from utsd.experiments.jobs import lockstep_runs_job, sequence_job

SPEC = {"algo": "ppo", "n_envs": 2, "n_steps": 32, "batch_size": 32, "n_epochs": 1}


def _config(lockstep: int, seeds: int = 3) -> CompareConfig:
    return CompareConfig(
        teachers=["human", "dr"],
        students=[SPEC, {"algo": "a2c", "n_envs": 2}],
        seeds=seeds,
        mdp={"budget": 128, "horizon": 3, "eval_episodes": 5},
        student_backend="auto",  # batched PPO, A2C on SB3
        lockstep_runs=lockstep,
    )


def _summaries(root) -> dict:
    """Every run's summary without its wall-clock time or lockstep bookkeeping."""
    out = {}
    for path in sorted(root.glob("runs/*/seed*/*/summary.json")):
        data = json.loads(path.read_text())
        for key in ("wall_seconds", "process_seconds", "lockstep_members"):
            data.pop(key, None)
        out[str(path.relative_to(root))] = data
    return out


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        x, y = a[key], b[key]
        assert x["sequence"] == y["sequence"], key
        np.testing.assert_allclose(x["test_scores"], y["test_scores"], atol=1e-6, err_msg=key)
        assert {k: v for k, v in x.items() if "score" not in k} == {
            k: v for k, v in y.items() if "score" not in k
        }, key


def test_blocks_group_batched_runs_of_one_teacher_and_student_by_seed():
    config = _config(lockstep=2)
    family = config.make_family()
    jobs = plan_runs(config, "R", {}, [family.theta_to_json(t) for t in family.test_set()])
    items = work_items(config, jobs)
    blocks = [[j["summary_extras"]["teacher_seed"] for j in it["jobs"]] for it in items]
    lockstep = [it for it in items if it["lockstep"]]
    # per teacher: PPO (batched) seeds {0, 1} and {2}; A2C (SB3) one job per seed
    assert len(lockstep) == 4 and len(items) == 4 + 6
    assert sorted(blocks[i] for i, it in enumerate(items) if it["lockstep"]) == [
        [0, 1],
        [0, 1],
        [2],
        [2],
    ]
    assert all(j["student_backend"] == "batched" for it in lockstep for j in it["jobs"])
    assert all(len(it["jobs"]) == 1 for it in items if not it["lockstep"])
    assert len(work_items(_config(lockstep=0), jobs)) == len(jobs)


def test_lockstep_members_are_the_runs_made_alone(tmp_path):
    config = _config(lockstep=3)
    family = config.make_family()
    jobs = [
        j
        for j in plan_runs(
            config, str(tmp_path), {}, [family.theta_to_json(t) for t in family.test_set()]
        )
        if j["teacher"] == "dr" and j["student_backend"] == "batched"
    ]
    alone = [sequence_job({**j, "out": None}) for j in jobs]
    together = lockstep_runs_job(jobs)
    assert [s["lockstep_members"] for s in together] == [3, 3, 3]
    for a, b in zip(alone, together):
        assert a["sequence"] == b["sequence"] and a["student_steps"] == b["student_steps"]
        np.testing.assert_allclose(a["test_scores"], b["test_scores"], atol=1e-6)
    # the members are three different students
    assert len({json.dumps(s["test_scores"]) for s in together}) > 1
    for job in jobs:  # and every run directory has what a run writes
        rows = (tmp_path / job["out"]).joinpath("steps.jsonl").read_text().splitlines()
        assert len(rows) == len(
            json.loads((tmp_path / job["out"] / "summary.json").read_text())["sequence"]
        )
    with pytest.raises(UTSDError, match="must share"):
        lockstep_runs_job([jobs[0], {**jobs[1], "teacher": "human"}])


def test_a_lockstep_comparison_matches_one_job_per_run_and_resumes_a_block_whole(tmp_path):
    run_comparison(_config(lockstep=0), str(tmp_path / "solo"), workers=1, progress=False)
    root = tmp_path / "lock"
    run_comparison(_config(lockstep=2), str(root), workers=1, progress=False)
    _same(_summaries(tmp_path / "solo"), _summaries(root))
    lock = json.loads((root / "runs/dr/seed0/0-ppo-64x64-lr0.001/summary.json").read_text())
    assert lock["lockstep_members"] == 2
    assert "lockstep_members" not in json.loads(
        (root / "runs/dr/seed0/1-a2c-64x64-lr0.001/summary.json").read_text()
    )
    # an interrupted block: seed 1's run is missing, so seeds 0 and 1 are taught again together
    before = _summaries(root)
    (root / "runs/dr/seed1/0-ppo-64x64-lr0.001/summary.json").unlink()
    seed0 = root / "runs/dr/seed0/0-ppo-64x64-lr0.001/summary.json"
    stamp = seed0.stat().st_mtime_ns
    run_comparison(_config(lockstep=2), str(root), workers=1, resume=True, progress=False)
    assert seed0.stat().st_mtime_ns != stamp  # rewritten with its block
    _same(before, _summaries(root))


def test_bad_lockstep_values_are_refused_with_one_line(tmp_path):
    for bad in (-1, True, 1.5):
        with pytest.raises(UTSDError, match="lockstep_runs"):
            _config(lockstep=bad).validate()
    result = CliRunner().invoke(
        main,
        ["compare", "--teachers", "human", "--lockstep-runs", "-2", "--out", str(tmp_path / "c")],
    )
    assert result.exit_code != 0 and "lockstep_runs=-2" in result.output + result.stderr
    assert not (tmp_path / "c").exists()
    help_text = CliRunner().invoke(main, ["compare", "--help"]).output
    assert "--lockstep-runs N" in help_text and "default: --config's, else 0" in help_text
