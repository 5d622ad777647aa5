"""The generic train-teacher loop, resume, the CLI commands and transfer, with tiny real runs."""

from __future__ import annotations

import copy as copy_module
import json
import shutil

import numpy as np
import pytest
import torch
import yaml
from click.testing import CliRunner

from utsd.cli import main
from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.experiments.train import TrainConfig, compact_training, train_teacher
from utsd.experiments.train_config import planned_students, round_jobs
from utsd.runtime import read_json, setup_process
from utsd.runtime.checkpoint import resolve_checkpoint
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import make_teacher

setup_process()

#: Row keys that differ between a resumed training and a whole one: the times it took.
TIMES = ("wall_seconds", "process_seconds")
TINY = {"hidden": [32, 32], "encoder_hidden": [32], "updates_per_episode": 5}
TINY_MDP = {"budget": 128, "horizon": 2, "eval_episodes": 5}
POPULATION = """
train:
  - {algo: ppo, net: [16, 16]}
  - {algo: ppo, net: [32, 32], pretrain: 256}
heldout:
  - {algo: a2c, net: [16, 16]}
"""


@pytest.fixture(scope="module")
def population(tmp_path_factory):
    path = tmp_path_factory.mktemp("pop") / "tiny.yaml"
    path.write_text(POPULATION)
    return str(path)


@pytest.fixture(scope="module")
def trained(tmp_path_factory, population):
    out = tmp_path_factory.mktemp("train") / "meta"
    config = TrainConfig(
        episodes=2,
        workers=1,
        checkpoint_every=1,
        seed=5,
        population=population,
        teacher_options=TINY,
        mdp=TINY_MDP,
    )
    result = train_teacher(config, out, progress=False)
    return out, config, result


def _rows(out):
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


def test_tiny_train_changes_weights_and_logs_every_episode(trained):
    out, _, result = trained
    rows = _rows(out)
    assert [r["episode"] for r in rows] == [0, 1]
    for r in rows:
        assert 1 <= r["sequence_length"] <= TINY_MDP["horizon"]
        # every step costs its gap (≤ 1) plus the default step cost (float32 scores)
        cost = 1.0 + TeacherMDPConfig.for_family(make_family("bitflip")).step_cost
        assert -cost * r["sequence_length"] - 1e-5 <= r["return"] <= 0
        assert np.isfinite(r["critic_loss"]) and np.isfinite(r["kl"])
    assert result["teacher_steps"] == sum(r["sequence_length"] for r in rows)
    family = make_family("bitflip")
    fresh = make_teacher("meta", family, **TINY)
    fresh.build(len(family.default_validation_set()))
    loaded = make_teacher("meta", family)
    loaded.load(str(resolve_checkpoint(out)))
    before = fresh.sac.head.actor[0].weight.detach().numpy()
    after = loaded.sac.head.actor[0].weight.detach().numpy()
    assert before.shape == after.shape and not np.allclose(before, after)
    assert not np.allclose(
        fresh.encoder.net[0].weight.detach().numpy(), loaded.encoder.net[0].weight.detach().numpy()
    )
    assert loaded.updates == 2 * TINY["updates_per_episode"]
    assert len(loaded.buffers) >= 1


def test_resume_continues_the_counters_and_drops_rows_after_the_checkpoint(trained, tmp_path):
    out, config, result = trained
    copy = tmp_path / "meta"
    shutil.copytree(out, copy)
    # An interruption after the checkpoint: a row of an episode that was never checkpointed and a
    # half-written line.
    with open(copy / "metrics.jsonl", "a") as fh:
        fh.write(json.dumps({"episode": 2, "return": 99.0}) + '\n{"episode": 3, "ret')
    config.episodes = 3
    resumed = train_teacher(config, copy, resume=True, progress=False)
    rows = _rows(copy)
    assert [r["episode"] for r in rows] == [0, 1, 2]
    assert rows[2]["return"] != 99.0
    assert resumed["episodes_done"] == 3
    assert resumed["teacher_steps"] == result["teacher_steps"] + rows[2]["sequence_length"]
    assert rows[2]["teacher_steps"] == resumed["teacher_steps"]
    state = read_json(resolve_checkpoint(copy) / "trainer.json")
    assert state["episodes_done"] == 3
    teacher = make_teacher("meta", make_family("bitflip"))
    teacher.load(str(resolve_checkpoint(copy)))
    assert teacher.updates == 3 * TINY["updates_per_episode"]


def test_resume_before_the_first_checkpoint_starts_from_episode_zero(trained, tmp_path):
    """A run killed after writing its config but before its first checkpoint resumes as a
    fresh run (a comparison resumed at that moment must not fail), with the same result."""
    out, config, result = trained
    copy = tmp_path / "meta"
    copy.mkdir()
    shutil.copy(out / "config.yaml", copy / "config.yaml")
    (copy / "metrics.jsonl").write_text(json.dumps({"episode": 0, "return": 99.0}) + '\n{"ep')
    config = copy_module.deepcopy(config)
    config.episodes = 2  # the fixture's config object is shared (another test raises it)
    resumed = train_teacher(config, copy, resume=True, progress=False)
    assert [r["episode"] for r in _rows(copy)] == [0, 1]
    assert resumed["episodes_done"] == 2
    assert [r["return"] for r in _rows(copy)] == [r["return"] for r in _rows(out)]
    assert resumed["teacher_steps"] == result["teacher_steps"]


def test_train_refuses_a_used_directory_and_untrainable_teachers(trained, tmp_path, population):
    out, config, _ = trained
    with pytest.raises(UTSDError, match="earlier training"):
        train_teacher(config, out, progress=False)
    with pytest.raises(UTSDError, match="does not learn"):
        train_teacher(
            TrainConfig(teacher="dr", population=population), tmp_path / "dr", progress=False
        )
    with pytest.raises(UTSDError, match="no teacher checkpoint"):
        train_teacher(config, tmp_path / "empty", resume=True, progress=False)


def test_auto_backend_is_batched_where_the_family_steps_a_population_natively(population):
    from utsd.domains.base import EnvFamily
    from utsd.experiments.train import resolve_train_backend
    from utsd.students.population import load_population

    family = make_family("bitflip")
    pop = load_population(family, "train", population)
    meta, dr = make_teacher("meta", family), make_teacher("dr", family)
    assert resolve_train_backend(family, pop, "auto", meta) == "batched"
    assert resolve_train_backend(family, pop, "sb3", meta) == "sb3"
    assert resolve_train_backend(family, pop, "auto", dr) == "sb3"  # no lockstep actors
    a2c_only = load_population(family, "heldout", population)
    assert resolve_train_backend(family, a2c_only, "auto", meta) == "sb3"

    class Plain(type(family)):  # a family without a native population env
        make_population_vec = EnvFamily.make_population_vec

    assert resolve_train_backend(Plain(), pop, "auto", meta) == "sb3"
    with pytest.raises(UTSDError, match="unknown student backend"):
        TrainConfig(student_backend="jax")


def test_batched_training_teaches_dqn_students_in_lockstep(tmp_path):
    pop = tmp_path / "dqn.yaml"
    pop.write_text(
        "train:\n  - {algo: dqn, net: [16, 16], learning_starts: 32}\nheldout:\n  - {algo: a2c}\n"
    )
    config = TrainConfig(
        episodes=3,
        checkpoint_every=3,
        seed=2,
        population=str(pop),
        teacher_options=TINY,
        mdp=TINY_MDP,
        batch_students=3,
    )
    result = train_teacher(config, tmp_path / "dqn", progress=False)
    rows = _rows(tmp_path / "dqn")
    assert result["episodes_done"] == 3 and len(rows) == 3
    assert all(r["student"].startswith("dqn") for r in rows)


def test_single_task_teacher_trains_through_the_same_loop(tmp_path, population):
    config = TrainConfig(
        teacher="single-task",
        episodes=1,
        workers=1,
        population=population,
        teacher_options={"hidden": [16], "updates_per_episode": 3},
        mdp=TINY_MDP,
        student_backend="sb3",
    )  # the serial SB3 path (the default is batched)
    result = train_teacher(config, tmp_path / "st", progress=False)
    assert result["episodes_done"] == 1
    teacher = make_teacher("single-task", make_family("bitflip"))
    teacher.load(str(resolve_checkpoint(tmp_path / "st")))
    assert teacher.updates == 3 and len(teacher.buffer) == result["teacher_steps"]
    compact_training(tmp_path / "st")
    small = make_teacher("single-task", make_family("bitflip"))
    small.load(str(resolve_checkpoint(tmp_path / "st")))
    assert small.policy_only and small.updates == 3
    for name, param in small.sac.head.actor.state_dict().items():
        assert torch.equal(param, teacher.sac.head.actor.state_dict()[name])


def test_cli_run_with_checkpoint_and_transfer(trained, tmp_path, population):
    out, _, _ = trained
    runner = CliRunner()
    res = runner.invoke(
        main,
        [
            "run",
            "--teacher",
            "meta",
            "--teacher-checkpoint",
            str(out),
            "--budget",
            "128",
            "--horizon",
            "2",
            "--eval-episodes",
            "5",
            "--out",
            str(tmp_path / "run"),
            "--no-progress",
        ],
    )
    assert res.exit_code == 0, res.output
    summary = read_json(tmp_path / "run" / "summary.json")
    assert 1 <= summary["sequence_length"] <= 2
    res = runner.invoke(
        main,
        [
            "run",
            "--teacher",
            "human",
            "--teacher-checkpoint",
            str(out),
            "--out",
            str(tmp_path / "bad"),
        ],
    )
    assert res.exit_code == 2 and "takes no checkpoint" in res.output
    res = runner.invoke(
        main,
        [
            "transfer",
            "--teacher-checkpoint",
            str(out),
            "--population",
            population,
            "--seeds",
            "2",
            "--workers",
            "1",
            "--budget",
            "128",
            "--horizon",
            "2",
            "--eval-episodes",
            "5",
            "--out",
            str(tmp_path / "tr"),
            "--no-progress",
        ],
    )
    assert res.exit_code == 0, res.output
    results = read_json(tmp_path / "tr" / "results.json")
    assert results["teacher"] == "meta" and len(results["runs"]) == 2
    for run in results["runs"]:
        assert len(run["curve"]) == 3  # steps 0..H
        assert run["student"].startswith("a2c")
    lines = (tmp_path / "tr" / "curves.csv").read_text().splitlines()
    assert lines[0].startswith("student,seed_index,step") and len(lines) == 1 + 2 * 3


def test_compact_keeps_one_policy_only_checkpoint_that_acts_exactly_like_the_full_one(
    trained, tmp_path
):
    out, config, _ = trained
    full, small = tmp_path / "full", tmp_path / "small"
    shutil.copytree(out, full)
    shutil.copytree(out, small)
    before = sum(f.stat().st_size for f in (small / "checkpoints").rglob("*") if f.is_file())
    runner = CliRunner()
    res = runner.invoke(main, ["compact", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert res.output.count("MB ->") == 2  # both copies, found under the parent directory
    ckpts = [p for p in (small / "checkpoints").iterdir() if p.is_dir()]
    assert [p.name for p in ckpts] == ["ep000002-policy"]
    assert resolve_checkpoint(small) == ckpts[0]
    after = sum(f.stat().st_size for f in ckpts[0].rglob("*") if f.is_file())
    assert after < before / 4
    res = runner.invoke(main, ["compact", str(small)])
    assert res.exit_code == 0 and "nothing to compact" in res.output

    # The compact teacher designs the same sequence as the full checkpoint it came from.
    shutil.rmtree(full)
    shutil.copytree(out, full)
    summaries = []
    for src in (full, small):
        res = runner.invoke(
            main,
            [
                "run",
                "--teacher",
                "meta",
                "--teacher-checkpoint",
                str(src),
                "--budget",
                "128",
                "--horizon",
                "2",
                "--eval-episodes",
                "5",
                "--seed",
                "3",
                "--out",
                str(tmp_path / f"run-{src.name}"),
                "--no-progress",
            ],
        )
        assert res.exit_code == 0, res.output
        summaries.append(read_json(tmp_path / f"run-{src.name}" / "summary.json"))
    for key in ("sequence", "validation_scores", "final_test_score"):
        assert summaries[0][key] == summaries[1][key]

    # It acts but cannot learn, and a training cannot continue from it.
    teacher = make_teacher("meta", make_family("bitflip"), **TINY)
    teacher.load(str(resolve_checkpoint(small)))
    assert teacher.policy_only
    with pytest.raises(UTSDError, match="policy-only"):
        teacher.learn_from([])
    with pytest.raises(UTSDError, match="policy-only"):
        teacher.save(str(tmp_path / "again"))
    longer = copy_module.deepcopy(config)
    longer.episodes = 3
    with pytest.raises(UTSDError, match="policy-only checkpoint"):
        train_teacher(longer, small, resume=True, progress=False)


def test_compact_refuses_an_unfinished_training(trained, tmp_path):
    out, _, _ = trained
    shutil.copytree(out, tmp_path / "t")
    cfg = yaml.safe_load((tmp_path / "t" / "config.yaml").read_text())
    cfg["episodes"] = 4
    (tmp_path / "t" / "config.yaml").write_text(yaml.safe_dump(cfg))
    with pytest.raises(UTSDError, match="episode 2 of 4"):
        compact_training(tmp_path / "t")
    assert (tmp_path / "t" / "checkpoints" / "ep000002" / "tensors.safetensors").is_file()
    res = CliRunner().invoke(main, ["compact", str(tmp_path / "t")])
    assert res.exit_code != 0 and "episode 2 of 4" in res.output


@pytest.mark.slow
def test_two_workers_collect_a_batch_and_the_teacher_learns_from_it(tmp_path, population):
    config = TrainConfig(
        episodes=2,
        workers=2,
        checkpoint_every=2,
        seed=1,
        population=population,
        teacher_options=TINY,
        mdp=TINY_MDP,
        student_backend="sb3",
    )
    result = train_teacher(config, tmp_path / "par", progress=False)
    rows = _rows(tmp_path / "par")
    assert sorted(r["episode"] for r in rows) == [0, 1]
    assert result["episodes_done"] == 2
    teacher = make_teacher("meta", make_family("bitflip"))
    teacher.load(str(resolve_checkpoint(tmp_path / "par")))
    assert teacher.updates == 2 * TINY["updates_per_episode"]


@pytest.mark.slow
def _expand(plan: list[tuple[str, int]]) -> list[str]:
    return [label for label, n in plan for _ in range(n)]


def test_round_jobs_split_a_lockstep_round_per_worker_and_stop_at_the_end():
    assert round_jobs(0, 48, 16, 1, lockstep=True) == [list(range(16))]
    assert round_jobs(32, 40, 16, 3, lockstep=True) == [[32, 33, 34], [35, 36, 37], [38, 39]]
    assert round_jobs(5, 7, 16, 4, lockstep=False) == [[5], [6]]


def test_two_workers_collect_one_lockstep_batch_each(tmp_path, population):
    # a round of four episodes split into two lockstep batches of two, one per worker
    config = TrainConfig(
        episodes=4,
        workers=2,
        checkpoint_every=4,
        seed=3,
        population=population,
        teacher_options=TINY,
        mdp=TINY_MDP,
        batch_students=4,
    )
    result = train_teacher(config, tmp_path / "lock2", progress=False)
    rows = _rows(tmp_path / "lock2")
    assert [r["episode"] for r in rows] == [0, 1, 2, 3] and result["episodes_done"] == 4
    # one spec per batch of two
    assert rows[0]["student"] == rows[1]["student"] and rows[2]["student"] == rows[3]["student"]
    # the plan of a training (what utsd status prices) is what it drew, from any episode on
    assert _expand(planned_students(config)) == [r["student"] for r in rows]
    teacher = make_teacher("meta", make_family("bitflip"))
    teacher.load(str(resolve_checkpoint(tmp_path / "lock2")))
    assert teacher.updates == 4 * TINY["updates_per_episode"]


@pytest.mark.parametrize(
    "teacher, backend",
    [("meta", "sb3"), ("single-task", "sb3"), ("paired", "sb3"), ("meta", "batched")],
)
def test_resume_is_bit_identical_to_an_uninterrupted_training(
    tmp_path, population, teacher, backend
):
    """Stopped after a checkpoint and resumed, a training ends where the uninterrupted one
    ends: the same metric rows (losses included) and the same weights, bit for bit."""
    from utsd.runtime.checkpoint import load_checkpoint

    options = TINY if teacher in ("meta", "single-task") else {}
    if teacher == "single-task":
        options = {k: v for k, v in TINY.items() if k != "encoder_hidden"}

    def config(episodes: int) -> TrainConfig:
        return TrainConfig(
            episodes=episodes,
            workers=1,
            checkpoint_every=2,
            seed=5,
            teacher=teacher,
            teacher_options=options,
            population=population,
            mdp=TINY_MDP,
            student_backend=backend,
            batch_students=2,
        )

    whole, part = tmp_path / "whole", tmp_path / "part"
    train_teacher(config(4), whole, progress=False)
    train_teacher(config(2), part, progress=False)  # "killed" after the checkpoint at 2
    train_teacher(config(4), part, resume=True, progress=False)

    def rows(out):
        return [
            {k: v for k, v in json.loads(line).items() if k not in TIMES}
            for line in (out / "metrics.jsonl").read_text().splitlines()
        ]

    assert rows(part) == rows(whole) and len(rows(whole)) == 4
    # what utsd status prices for the resumed half is what it then drew
    assert _expand(planned_students(config(4), 2)) == [r["student"] for r in rows(part)[2:]]
    a, _ = load_checkpoint(resolve_checkpoint(whole))
    b, _ = load_checkpoint(resolve_checkpoint(part))
    assert sorted(a) == sorted(b)
    for name in a:
        assert np.array_equal(a[name], b[name]), name


def test_an_unfinished_training_is_refused_as_teacher_checkpoint(trained, tmp_path):
    """A train-teacher directory whose latest checkpoint is not its last episode (an
    interrupted training) is not silently used as a trained teacher — by compare, run, transfer
    or the ask/tell API; one of its checkpoint folders named directly is."""
    from utsd.experiments.compare import checkpoint_for

    out, _, _ = trained
    assert checkpoint_for(str(out), 0) == str(resolve_checkpoint(out))
    stopped = tmp_path / "stopped"
    shutil.copytree(out, stopped)
    # as a training asked for 5 episodes looks when it was interrupted after its 2nd
    config = yaml.safe_load((stopped / "config.yaml").read_text())
    (stopped / "config.yaml").write_text(yaml.safe_dump({**config, "episodes": 5}))
    with pytest.raises(UTSDError, match="stopped at episode 2 of 5"):
        checkpoint_for(str(stopped), 0)
    folder = resolve_checkpoint(stopped)
    assert checkpoint_for(str(folder), 0) == str(folder)
    # utsd run and transfer refuse it the same way, in one line
    for cmd in (["run"], ["transfer", "--seeds", "1"]):
        args = cmd + ["--teacher", "meta", "--teacher-checkpoint", str(stopped), "--budget", "64"]
        res = CliRunner().invoke(main, args + ["--out", str(tmp_path / cmd[0]), "--no-progress"])
        assert res.exit_code != 0 and "stopped at episode 2 of 5" in res.output, res.output
        assert "Traceback" not in res.output and not (tmp_path / cmd[0]).exists()
    # and so does the ask/tell API
    import utsd

    with pytest.raises(UTSDError, match="stopped at episode 2 of 5"):
        utsd.load_teacher(str(stopped))
    assert utsd.load_teacher(str(out)) is not None


def test_train_teacher_cli_tracks_the_test_set_only_at_the_end_when_asked(tmp_path, population):
    """``--track-test final``: every episode still logs its final test score (measured in its
    last state only), and the setting is saved with the training's MDP."""
    out = tmp_path / "final"
    args = ["train-teacher", "--population", population, "--episodes", "2", "--workers", "1"]
    args += ["--budget", "128", "--horizon", "2", "--eval-episodes", "5", "--seed", "1"]
    args += ["--batch-students", "2", "--track-test", "final", "--out", str(out)]
    args += ["--no-progress"] + [f"--teacher-option={k}={v}" for k, v in TINY.items()]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    rows = _rows(out)
    assert len(rows) == 2 and all(0.0 <= r["final_test_score"] <= 1.0 for r in rows)
    assert yaml.safe_load((out / "config.yaml").read_text())["mdp"]["track_test"] == "final"
