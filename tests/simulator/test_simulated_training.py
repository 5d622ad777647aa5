"""Transitions on record, and teachers trained on simulated students."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from synthetic import write_runs

from utsd.cli import main
from utsd.domains import make_family
from utsd.simulator.fit import fit_simulator
from utsd.simulator.model import ModelConfig
from utsd.simulator.records import load_transitions


@pytest.fixture(scope="module")
def sim_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("simtrain")
    write_runs(root / "data", 40, seed=4)
    config = ModelConfig(members=2, hidden=(32, 32), epochs=40, patience=10)
    sim = fit_simulator(make_family("bitflip"), [str(root / "data")], config=config)
    sim.save(root / "sim")
    return root / "sim"


def rows(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_run_records_full_transitions(tmp_path):
    out = tmp_path / "r"
    res = CliRunner().invoke(
        main,
        [
            "run",
            "--budget",
            "300",
            "--horizon",
            "2",
            "--eval-episodes",
            "5",
            "--out",
            str(out),
            "--no-progress",
        ],
    )
    assert res.exit_code == 0, res.output
    steps = rows(out / "steps.jsonl")
    summary = json.loads((out / "summary.json").read_text())
    assert len(steps) == summary["sequence_length"] == 2
    first, second = steps
    assert first["validation_before"] == summary["initial_validation_encoding"]
    assert second["validation_before"] == first["validation_after"]
    assert np.mean(second["validation_after"]) == pytest.approx(second["validation_score"], 1e-5)
    assert len(first["test_after"]) == len(summary["final_test_scores_per_theta"])
    assert first["student"] == summary["student"]
    data = load_transitions([str(tmp_path)])
    assert len(data.transitions) == 2 and data.transitions[0].budget == 300


def test_teacher_trains_on_the_simulator_without_a_real_student(tmp_path, sim_dir, monkeypatch):
    from utsd.students import batched_core, sb3

    def no_real_student(*args, **kwargs):
        raise AssertionError("a real student was built")

    monkeypatch.setattr(batched_core.BatchedPopulation, "__init__", no_real_student)
    monkeypatch.setattr(sb3.SB3Student, "__init__", no_real_student)
    args = [
        "train-teacher",
        "--teacher",
        "meta",
        "--simulator",
        str(sim_dir),
        "--sim-episodes",
        "8",
        "--real-episodes",
        "0",
        "--batch-students",
        "4",
        "--track-test",
        "none",
        "--checkpoint-every",
        "4",
        "--teacher-option",
        "updates_per_episode=2",
        "--no-progress",
    ]
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        res = CliRunner().invoke(main, [*args, "--out", str(out)])
        assert res.exit_code == 0, res.output
    metrics = [rows(out / "metrics.jsonl") for out in outs]
    assert len(metrics[0]) == 8 and all(r["simulated"] for r in metrics[0])
    assert {r["real_student_environments"] for r in metrics[0]} == {40 * 8}  # the data's
    drop = ("wall_seconds", "process_seconds")
    same = [[{k: v for k, v in r.items() if k not in drop} for r in m] for m in metrics]
    assert same[0] == same[1]  # the same seed: the same training, bit for bit
    ck = [(o / "checkpoints" / "ep000008" / "tensors.safetensors").read_bytes() for o in outs]
    assert ck[0] == ck[1]
    # a simulated student's steps are no data: a training writes only its real episodes'
    assert not (outs[0] / "transitions.jsonl").exists()
    assert load_transitions([str(outs[0])]).transitions == []


def test_simulated_steps_of_a_run_are_marked_and_never_read(tmp_path, sim_dir):
    out = tmp_path / "r"
    config = tmp_path / "run.yaml"
    config.write_text(f"student_backend: 'simulator:{sim_dir}'\nmdp: {{track_test: false}}\n")
    res = CliRunner().invoke(
        main, ["run", "--config", str(config), "--out", str(out), "--no-progress"]
    )
    assert res.exit_code == 0, res.output
    assert all(r["simulated"] for r in rows(out / "steps.jsonl"))
    data = load_transitions([str(tmp_path)])
    assert data.transitions == [] and data.skipped["transitions of simulated students"] > 0


def test_training_refuses_what_the_simulator_cannot_simulate(tmp_path, sim_dir):
    base = ["train-teacher", "--simulator", str(sim_dir), "--sim-episodes", "4", "--no-progress"]
    cases = [
        (["--teacher", "paired"], "train it on real students"),
        (["--budget", "64", "--track-test", "none"], "B = 5000, not 64"),
        ([], "no scores on this domain's test set"),
        (["--episodes", "2"], "at most episodes=2"),
        (["--domain", "lunar"], "of domain 'bitflip', not 'lunar'"),
    ]
    for i, (extra, message) in enumerate(cases):
        res = CliRunner().invoke(main, [*base, *extra, "--out", str(tmp_path / str(i))])
        assert res.exit_code == 2 and message in res.output, (extra, res.output)
    res = CliRunner().invoke(
        main, ["train-teacher", "--sim-episodes", "4", "--out", str(tmp_path / "x")]
    )
    assert res.exit_code == 2 and "need --simulator" in res.output


def test_training_transitions_are_data(tmp_path):
    """A real training's transitions.jsonl is read back (and cut back on resume)."""
    out = tmp_path / "t"
    args = [
        "train-teacher",
        "--teacher",
        "single-task",
        "--student-backend",
        "batched",
        "--batch-students",
        "2",
        "--episodes",
        "2",
        "--budget",
        "64",
        "--horizon",
        "2",
        "--eval-episodes",
        "3",
        "--no-progress",
        "--out",
        str(out),
    ]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    metrics = rows(out / "metrics.jsonl")
    steps = rows(out / "transitions.jsonl")
    assert len(steps) == sum(r["sequence_length"] for r in metrics)
    assert {r["episode"] for r in steps} == {0, 1} and not any(r["simulated"] for r in steps)
    data = load_transitions([str(out)])
    assert len(data.transitions) == len(steps) and data.transitions[0].budget == 64


def test_collect_is_resumable_and_refuses_changed_settings(tmp_path):
    from utsd.errors import UTSDError
    from utsd.simulator.collect import CollectConfig, collect

    def config(seeds=1):
        return CollectConfig(
            domain="bitflip",
            teachers=["human", "random"],
            random_sequences=1,
            seeds=seeds,
            mdp={"budget": 64, "horizon": 2, "eval_episodes": 3},
        )

    out = tmp_path / "c"
    first = collect(config(), str(out), progress=False)
    assert first["runs"] == 12  # 2 teachers x 6 training members
    runs = sorted(out.glob("runs/*/seed0/*/summary.json"))
    assert len(runs) == 12 and {p.parts[-4] for p in runs} == {"human", "random0"}
    kept = runs[0].read_text()
    runs[1].unlink()
    again = collect(config(), str(out), resume=True, progress=False)
    assert again == first and runs[1].is_file() and runs[0].read_text() == kept
    with pytest.raises(UTSDError, match="other settings.*seeds"):
        collect(config(seeds=2), str(out), resume=True, progress=False)
    data = load_transitions([str(out)])
    assert len(data.transitions) == first["student_environments"]
