"""``compare --only``: one call works on some of a comparison's teachers; its config keeps them
all, and the report is built by the call that leaves no run missing."""

from __future__ import annotations

import json
import os

import pytest
from click.testing import CliRunner

from utsd.cli import main
from utsd.errors import UTSDError
from utsd.experiments.compare import CompareConfig, check_only, run_comparison


def _config() -> CompareConfig:
    return CompareConfig(
        teachers=["human", "dr"],
        students=[{"algo": "ppo", "n_envs": 2, "n_steps": 32, "batch_size": 32, "n_epochs": 1}],
        seeds=2,
        mdp={"budget": 64, "horizon": 2, "eval_episodes": 4},
        student_backend="batched",
    )


def _single_task_config() -> CompareConfig:
    """A comparison of the single-task teacher, trained for two episodes per seed."""
    config = _config()
    config.teachers = ["single-task"]
    config.train = {
        "episodes": 2,
        "checkpoint_every": 2,
        "student_backend": "batched",
        "batch_students": 2,
        "workers": 1,
    }
    return config


def _runs(root) -> list[str]:
    """teacher/seed of every finished run."""
    found = root.glob("runs/*/*/*/summary.json")
    return sorted(str(p.relative_to(root / "runs").parent.parent) for p in found)


def test_only_runs_its_teachers_and_the_last_call_builds_the_report(tmp_path):
    root = tmp_path / "cmp"
    assert run_comparison(_config(), str(root), only=["dr"], progress=False) is None
    assert _runs(root) == ["dr/seed0", "dr/seed1"]
    assert not (root / "results.json").exists()
    first = {p: p.read_text() for p in root.glob("runs/dr/*/*/summary.json")}
    stored = (root / "config.yaml").read_text()
    assert "- human" in stored and "- dr" in stored
    results = run_comparison(_config(), str(root), resume=True, only=["human"], progress=False)
    assert results is not None and set(results["teachers"]) == {"human", "dr"}
    assert len(_runs(root)) == 4 and (root / "results.json").exists()
    # dr's runs were not redone
    assert all(p.read_text() == s for p, s in first.items())


def test_only_names_what_is_not_a_teacher_of_the_comparison():
    assert check_only(None, ["human", "dr"]) == ["human", "dr"]
    assert check_only(["dr", "human"], ["human", "dr"]) == ["human", "dr"]
    with pytest.raises(UTSDError, match="--only meta: not a teacher of this comparison"):
        check_only(["meta"], ["human", "dr"])


def test_cli_only_says_what_is_left(tmp_path):
    out = tmp_path / "cmp"
    args = ["compare", "--teachers", "human,dr", "--students", "ppo:n_envs=2,n_steps=32"]
    args += ["--seeds", "1", "--budget", "64", "--horizon", "2", "--eval-episodes", "4"]
    args += ["--student-backend", "batched", "--workers", "1", "--no-progress", "--out", str(out)]
    res = CliRunner().invoke(main, [*args, "--only", "human"])
    assert res.exit_code == 0, res.output
    assert "other teachers' runs are left" in res.output
    assert [json.loads(p.read_text())["teacher"] for p in out.glob("runs/*/*/*/summary.json")] == [
        "human"
    ]
    bad = CliRunner().invoke(main, [*args, "--resume", "--only", "paired"])
    assert bad.exit_code != 0 and "--only paired: not a teacher" in bad.output
    assert "Traceback" not in bad.output


def test_a_teacher_left_out_needs_no_checkpoint_yet(tmp_path):
    # e.g. the stress comparison's cheap runs, made before the headline's trainings finish
    config = _config()
    config.teachers = ["human", "meta"]
    config.teacher_checkpoints = {"meta": str(tmp_path / "not-trained" / "seed{seed}")}
    assert run_comparison(config, str(tmp_path / "cmp"), only=["human"], progress=False) is None
    assert _runs(tmp_path / "cmp") == ["human/seed0", "human/seed1"]
    with pytest.raises(UTSDError):
        run_comparison(config, str(tmp_path / "cmp"), resume=True, progress=False)


def test_the_run_backend_may_change_only_until_a_run_exists(tmp_path):
    # e.g. a comparison whose trainings are done and whose runs have not started
    from utsd.runtime.rundir import write_yaml_atomic

    root = tmp_path / "cmp"
    root.mkdir()
    earlier = _config()
    earlier.student_backend = "sb3"
    write_yaml_atomic(str(root / "config.yaml"), earlier.to_dict())
    now = _config()  # batched
    run_comparison(now, str(root), resume=True, only=["dr"], progress=False)
    assert "student_backend: batched" in (root / "config.yaml").read_text()
    with pytest.raises(UTSDError, match="changed: student_backend"):
        run_comparison(earlier, str(root), resume=True, progress=False)


def test_a_training_compacted_while_the_comparison_goes_on_is_found_again(tmp_path):
    # `utsd compact` of seed 0's finished training while seed 1 trains replaces the checkpoint
    # that seed 0's training returned; the runs must use the compacted one
    from utsd.experiments.compare import train_for_comparison
    from utsd.experiments.train import compact_training

    config = _single_task_config()
    root = tmp_path / "cmp"
    returned = []

    def train_then_compact(cfg, teacher, k, out, *args, **kwargs):
        if k == 1:
            assert compact_training(root / "train" / teacher / "seed0") is not None
        returned.append(train_for_comparison(cfg, teacher, k, out, *args, **kwargs))
        return returned[-1]

    results = run_comparison(config, str(root), train_fn=train_then_compact, progress=False)
    assert results is not None and _runs(root) == ["single-task/seed0", "single-task/seed1"]
    summary = json.loads(next(root.glob("runs/single-task/seed0/*/summary.json")).read_text())
    assert not os.path.exists(returned[0]) and summary["checkpoint"].endswith("-policy")


def test_a_training_compacted_while_the_runs_go_on_is_loaded_compacted(tmp_path, monkeypatch):
    # `utsd compact` of a finished training after the comparison planned its runs (while they
    # run) removes the full checkpoint the planned jobs name; they load the policy-only one
    from utsd.experiments import compare
    from utsd.experiments.jobs import job_checkpoint
    from utsd.experiments.train import compact_training

    config = _single_task_config()
    root = tmp_path / "cmp"
    planned, run_job = [], compare.run_job

    def compact_then_run(job):
        if not planned:
            for k in (0, 1):
                assert compact_training(root / "train" / "single-task" / f"seed{k}") is not None
        planned.append(job["checkpoint"])
        return run_job(job)

    monkeypatch.setattr(compare, "run_job", compact_then_run)
    assert run_comparison(config, str(root), workers=1, progress=False) is not None
    assert _runs(root) == ["single-task/seed0", "single-task/seed1"]
    assert planned and not any(os.path.exists(p) for p in planned)
    assert all(job_checkpoint(p).endswith("-policy") for p in planned)
    # a checkpoint folder that is not a compacted one is left as named (and fails to load)
    assert job_checkpoint(str(tmp_path / "nowhere" / "ep000002")) == str(
        tmp_path / "nowhere" / "ep000002"
    )


def test_a_teacher_added_beside_a_running_call_keeps_the_report_waiting(tmp_path, monkeypatch):
    """Two calls side by side: one runs dr of (human, dr) while another adds direct to the
    stored comparison (`--teachers human,dr,direct --only direct`). The first to finish must
    not build a report that counts direct's missing runs as none."""
    import utsd.experiments.compare as compare

    root = tmp_path / "cmp"
    assert run_comparison(_config(), str(root), only=["human"], progress=False) is None
    wider = _config()
    wider.teachers = ["human", "dr", "direct"]
    real_plan = compare.plan_runs

    def plan_while_another_call_adds_direct(*args, **kwargs):
        jobs = real_plan(*args, **kwargs)  # this call's runs are planned, then the other starts
        compare.write_yaml_atomic(str(root / "config.yaml"), wider.to_dict())
        return jobs

    monkeypatch.setattr(compare, "plan_runs", plan_while_another_call_adds_direct)
    assert run_comparison(_config(), str(root), resume=True, only=["dr"], progress=False) is None
    assert len(_runs(root)) == 4
    assert not (root / "results.json").exists() and not (root / "report.md").exists()
    monkeypatch.setattr(compare, "plan_runs", real_plan)
    results = run_comparison(wider, str(root), resume=True, only=["direct"], progress=False)
    assert results is not None and set(results["teachers"]) == {"human", "dr", "direct"}


def test_only_one_seed_of_a_training_trains_it_and_leaves_the_runs(tmp_path):
    """``single-task@1`` trains that seed only and makes none of its runs; a call without it
    reuses that training as it is and trains the other seed, then runs both."""
    root = tmp_path / "cmp"
    config = _single_task_config()
    assert run_comparison(config, str(root), only=["single-task@1"], progress=False) is None
    train = root / "train" / "single-task"
    assert (train / "seed1" / "checkpoints" / "latest.json").is_file()
    assert not (train / "seed0").exists() and _runs(root) == []
    rows = (train / "seed1" / "metrics.jsonl").read_text()
    results = run_comparison(_single_task_config(), str(root), resume=True, progress=False)
    assert results is not None and (train / "seed0" / "checkpoints" / "latest.json").is_file()
    assert (train / "seed1" / "metrics.jsonl").read_text() == rows  # reused, not retrained
    assert _runs(root) == ["single-task/seed0", "single-task/seed1"]


@pytest.mark.parametrize(
    "entry, message",
    [
        ("human@1", "human trains nothing"),
        ("single-task@2", "seed 2 is outside this comparison's seeds (0..1)"),
        ("single-task@x", "the seed after @ must be an integer"),
        ("meta@0", "meta: not a teacher of this comparison"),
    ],
)
def test_only_a_seed_names_a_training_of_the_comparison(tmp_path, entry, message):
    config = _single_task_config()
    config.teachers = ["human", "single-task"]
    with pytest.raises(UTSDError, match=message.replace("(", r"\(").replace(")", r"\)")):
        run_comparison(config, str(tmp_path / "cmp"), only=[entry], progress=False)
