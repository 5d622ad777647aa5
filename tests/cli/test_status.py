"""``utsd status``: what a comparison has finished and what is left, from its files alone."""

import json
import re

import pytest
import yaml
from click.testing import CliRunner

from utsd.cli import main
from utsd.experiments.status import comparison_status

ARGS = [
    "compare",
    "--teachers",
    "human,meta",
    "--seeds",
    "1",
    "--students",
    "ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1",
    "--budget",
    "64",
    "--horizon",
    "2",
    "--eval-episodes",
    "5",
    "--train-episodes",
    "2",
    "--workers",
    "1",
    "--no-progress",
]


def test_status_of_a_finished_then_grown_comparison(tmp_path):
    out = tmp_path / "cmp"
    res = CliRunner().invoke(main, [*ARGS, "--out", str(out)])
    assert res.exit_code == 0, res.output
    status = comparison_status(str(out))
    assert status["complete"]
    meta = status["trainings"]["meta"]
    assert meta["seeds"]["seed0"] == {
        "episodes": 2,
        "logged": 2,
        "resume_from": 2,
        "finished": True,
    }
    assert meta["episodes_left"] == 0 and meta["seconds_per_episode"] > 0
    assert status["runs"]["teachers"] == {
        "human": {"done": 1, "expected": 1},
        "meta": {"done": 1, "expected": 1},
    }
    # one more seed in the stored config: its training and runs are left, estimated from the
    # first seed's timings; a lost run summary is counted as left too
    config = yaml.safe_load((out / "config.yaml").read_text())
    config["seeds"] = 2
    (out / "config.yaml").write_text(yaml.safe_dump(config))
    summary = next((out / "runs" / "human" / "seed0").glob("*/summary.json"))
    wall = json.loads(summary.read_text())["wall_seconds"]
    summary.unlink()
    status = comparison_status(str(out))
    assert not status["complete"]
    meta = status["trainings"]["meta"]
    assert meta["seeds"]["seed1"] == {
        "episodes": 2,
        "logged": 0,
        "resume_from": 0,
        "finished": False,
    }
    assert meta["episodes_left"] == 2
    assert meta["seconds_left"] == pytest.approx(2 * meta["seconds_per_episode"])
    assert status["runs"]["teachers"]["human"] == {"done": 0, "expected": 2}
    assert status["runs"]["teachers"]["meta"] == {"done": 1, "expected": 2}
    meta_wall = json.loads(next((out / "runs" / "meta").glob("*/*/summary.json")).read_text())
    # the one measured run (meta's) prices each of the three missing runs of that student
    assert status["runs"]["seconds_left"] == pytest.approx(3 * meta_wall["process_seconds"])
    assert wall > 0
    res = CliRunner().invoke(main, ["status", str(out), "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert "train meta: 1/2 done; seed1 from the start" in res.output
    assert "runs: human 0/2, meta 1/2" in res.output
    assert "runs: 1 of 4 finished" in res.output
    res = CliRunner().invoke(main, ["status", str(out), "--json"])
    assert res.exit_code == 0 and json.loads(res.output)["runs"]["teachers"]["meta"]["done"] == 1


def test_a_directory_without_a_comparison_is_one_clear_error(tmp_path):
    res = CliRunner().invoke(main, ["status", str(tmp_path)])
    assert res.exit_code == 2
    assert "holds no comparison (no config.yaml)" in res.output
    assert "Traceback" not in res.output


def test_a_teacher_given_as_checkpoints_says_which_seeds_are_not_ready(tmp_path):
    from utsd.experiments.compare_config import CompareConfig

    out = tmp_path / "cmp"
    out.mkdir()
    trained = tmp_path / "elsewhere"
    config = CompareConfig(
        teachers=["human", "meta"],
        seeds=2,
        students=["ppo:n_envs=2"],
        teacher_checkpoints={"meta": str(trained / "seed{seed}")},
    )
    (out / "config.yaml").write_text(yaml.safe_dump(config.to_dict()))
    status = comparison_status(str(out))
    assert status["trainings"] == {}
    assert status["given"]["meta"]["waiting"] == ["seed0", "seed1"]
    res = CliRunner().invoke(main, ["status", str(out)])
    assert res.exit_code == 0, res.output
    assert "given meta:" in res.output and "not ready yet: seed0, seed1" in res.output


def test_trainings_are_priced_by_process_time_where_their_rows_kept_it(tmp_path):
    """A round run while the machine was busy takes longer on the clock, not in process time:
    the estimate uses the rows that kept ``process_seconds`` wherever there are some, and the
    rows' wall time where none did (records logged before process time was kept)."""
    from utsd.experiments.compare_config import CompareConfig

    def status(seed_rows: list[list[dict]]) -> dict:
        out = tmp_path / f"cmp{len(list(tmp_path.iterdir()))}"
        config = CompareConfig(
            teachers=["human", "meta"], seeds=2, students=["ppo:n_envs=2"], train={"episodes": 4}
        )
        for k, rows in enumerate(seed_rows):
            seed = out / "train" / "meta" / f"seed{k}"
            seed.mkdir(parents=True)
            (seed / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
        (out / "config.yaml").write_text(yaml.safe_dump(config.to_dict()))
        return comparison_status(str(out))["trainings"]["meta"]

    kept = [{"episode": e, "wall_seconds": 100.0, "process_seconds": 10.0} for e in range(2)]
    old = [{"episode": 0, "wall_seconds": 30.0}, {"episode": 1, "wall_seconds": 50.0}]
    meta = status([kept, old[:1]])
    assert meta["seconds_per_episode"] == pytest.approx(10.0)
    assert meta["episodes_left"] == 8  # no checkpoint: both seeds start again
    # no row names its student: every student left is priced at the teacher's mean
    assert sum(s["episodes"] for s in meta["students_left"]) == 8
    assert {s["measured"] for s in meta["students_left"]} == {None}
    assert meta["seconds_left"] == pytest.approx(8 * 10.0)
    meta = status([old])
    assert meta["seconds_per_episode"] == pytest.approx(40.0)
    assert meta["seconds_left"] == pytest.approx(8 * 40.0)


def test_trainings_left_are_priced_per_student_they_will_draw(tmp_path):
    """What each unfinished training will draw is fixed by its seed; a student measured in
    this teacher's rows is priced at that, one measured only in another teacher's at that,
    and one never measured at the teacher's mean (marked in the printout)."""
    from utsd.experiments.compare import comparison_training
    from utsd.experiments.compare_config import CompareConfig
    from utsd.experiments.train_config import planned_students

    out = tmp_path / "cmp"
    config = CompareConfig(
        teachers=["human", "single-task", "meta"],
        seeds=1,
        students=["ppo:n_envs=2"],
        train={"episodes": 64, "batch_students": 16, "workers": 1},
    )
    plan = planned_students(comparison_training(config, "meta", 0, config.validation))
    labels = list(dict.fromkeys(label for label, _ in plan))
    assert len(plan) == 4 and all(n == 16 for _, n in plan) and len(labels) >= 2
    own, other = labels[0], labels[1]
    for teacher, label, seconds in (("meta", own, 10.0), ("single-task", other, 40.0)):
        seed = out / "train" / teacher / "seed0"
        seed.mkdir(parents=True)
        row = {"episode": 0, "student": label, "wall_seconds": 99.0, "process_seconds": seconds}
        (seed / "metrics.jsonl").write_text(json.dumps(row) + "\n")
    # an older row of meta's with wall time only: another teacher's process time wins over it,
    # and the teacher's own mean (for a student never measured) is of its process-time rows
    with open(out / "train" / "meta" / "seed0" / "metrics.jsonl", "a") as fh:
        fh.write(json.dumps({"episode": 1, "student": other, "wall_seconds": 300.0}) + "\n")
    (out / "config.yaml").write_text(yaml.safe_dump(config.to_dict()))
    status = comparison_status(str(out))
    priced = {s["student"]: s for s in status["trainings"]["meta"]["students_left"]}
    assert priced[own]["measured"] == "meta" and priced[own]["seconds_per_episode"] == 10.0
    assert priced[other]["measured"] == "any teacher"
    assert priced[other]["seconds_per_episode"] == 40.0
    counts = {label: 0 for label in labels}
    for label, n in plan:
        counts[label] += n
    assert {k: v["episodes"] for k, v in priced.items()} == counts
    expected = sum(n * {own: 10.0, other: 40.0}.get(label, 10.0) for label, n in counts.items())
    assert status["trainings"]["meta"]["seconds_left"] == pytest.approx(expected)
    res = CliRunner().invoke(main, ["status", str(out)])
    assert res.exit_code == 0, res.output
    assert re.search(rf"{re.escape(own)} {counts[own]} × 10 s(,|$)", res.output, re.M)
    assert f"{other} {counts[other]} × 40 s†" in res.output
