"""Weights & Biases logs (the optional wandb extra): offline by default, the scalars that
TensorBoard gets, the sequence as a table, drawn environments where the family draws them;
``--wandb`` without the extra is one line. Skipped where wandb is not installed (except the
missing-extra check)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from utsd.errors import UTSDError
from utsd.runtime import wandb_log


class FakeRun:
    """What a W&B run was given (the real wandb.init is replaced)."""

    def __init__(self, **kwargs):
        self.init, self.logged, self.summary, self.finished = kwargs, [], {}, False

    def log(self, values):
        self.logged.append(values)

    def finish(self):
        self.finished = True

    def scalars(self, tag):
        return [row[tag] for row in self.logged if tag in row]


@pytest.fixture
def fake_wandb(monkeypatch):
    wandb = pytest.importorskip("wandb")
    runs = []

    def init(**kwargs):
        runs.append(FakeRun(**kwargs))
        return runs[-1]

    monkeypatch.setattr(wandb, "init", init)
    return runs


def test_without_the_extra_the_flag_is_one_line(monkeypatch):
    monkeypatch.setattr(wandb_log, "wandb_available", lambda: False)
    with pytest.raises(UTSDError, match=r'needs the wandb extra: pip install -e "\.\[wandb\]"'):
        wandb_log.check_wandb("my-project")
    assert wandb_log.check_wandb(None) is None
    from utsd.cli import main

    result = CliRunner().invoke(main, ["run", "--wandb", "p", "--out", "x"])
    assert result.exit_code == 2 and "needs the wandb extra" in result.output


def test_offline_unless_the_user_chose(monkeypatch):
    monkeypatch.delenv("WANDB_MODE", raising=False)
    assert wandb_log.wandb_mode() == "offline"
    monkeypatch.setenv("WANDB_MODE", "online")
    assert wandb_log.wandb_mode() == "online"


SUMMARY = {
    "domain": "bitflip",
    "teacher": "dr",
    "sequence": [3, 7],
    "sequence_length": 2,
    "validation_scores": [0.25, 0.5],
    "test_scores": [0.2, 0.4],
    "rewards": [-0.9, -0.6],
    "terminated": False,
    "return": -1.5,
    "final_test_score": 0.4,
}


def test_a_run_logs_tensorboards_scalars_and_its_sequence_as_a_table(
    tmp_path, fake_wandb, monkeypatch
):
    monkeypatch.delenv("WANDB_MODE", raising=False)
    (tmp_path / "summary.json").write_text(json.dumps(SUMMARY))
    (tmp_path / "config.yaml").write_text("domain: bitflip\n")
    wandb_log.log_dir(tmp_path, "proj")
    (run,) = fake_wandb
    assert run.init["mode"] == "offline" and run.init["project"] == "proj"
    assert run.init["dir"] == str(tmp_path) and run.finished
    assert run.scalars("curve/validation_score") == [0.25, 0.5]
    assert run.scalars("curve/test_score") == [0.2, 0.4]
    (table,) = run.scalars("sequence")
    assert table.columns[:3] == ["step", "theta", "validation_score"]
    assert [row[1] for row in table.data] == ["3", "7"]
    assert "environments" not in [k for row in run.logged for k in row]  # bitflip draws none


def test_a_training_logs_episodes_teacher_metrics_and_curves(tmp_path, fake_wandb):
    rows = [
        {
            "episode": e,
            "member": 0,
            "student": "ppo",
            "return": -1.0 - e,
            "sequence_length": 2,
            "terminated": False,
            "sequence": [1, 2],
            "final_validation_score": 0.5,
            "final_test_score": 0.4,
            "teacher_steps": 2 * (e + 1),
            "wall_seconds": 1.0,
            "critic_loss": 0.1 * e,
        }
        for e in range(2)
    ]
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    steps = [{"validation_after": [0.2, 0.4], "test_after": [0.5]} for _ in range(4)]
    (tmp_path / "transitions.jsonl").write_text("".join(json.dumps(s) + "\n" for s in steps))
    wandb_log.log_dir(tmp_path, "proj")
    (run,) = fake_wandb
    assert run.init["job_type"] == "train-teacher"
    assert run.scalars("episode/return") == [-1.0, -2.0]
    assert run.scalars("teacher/critic_loss") == [0.0, 0.1]
    assert run.scalars("curve/validation_score") == pytest.approx([0.3] * 4)
    assert "teacher/member" not in {k for row in run.logged for k in row}
    (table,) = run.scalars("sequences")
    assert len(table.data) == 2


def test_drawn_environments_where_the_family_draws_them(tmp_path):
    pytest.importorskip("wandb")
    from utsd.domains import make_family

    maze = make_family("minigrid")
    assert maze.can_draw
    rng = np.random.default_rng(0)
    thetas = [maze.theta_to_json(maze.sample(rng)) for _ in range(2)]
    images = wandb_log.theta_images(maze, thetas)
    assert len(images) == 2
    assert wandb_log.theta_images(make_family("bitflip"), [1, 2]) == []


def test_utsd_run_with_wandb_writes_an_offline_run(tmp_path, monkeypatch):
    pytest.importorskip("wandb")
    monkeypatch.delenv("WANDB_MODE", raising=False)
    from utsd.cli import main

    out = tmp_path / "run"
    args = ["run", "--domain", "bitflip", "--teacher", "human", "--budget", "32"]
    args += ["--horizon", "1", "--eval-episodes", "2", "--no-progress", "--no-tensorboard"]
    args += ["--student", "ppo:net=8,n_envs=2,n_steps=16,batch_size=32,n_epochs=1"]
    result = CliRunner().invoke(main, [*args, "--out", str(out), "--wandb", "utsd-tests"])
    assert result.exit_code == 0, result.output
    assert "wandb (offline)" in result.output
    assert list((out / "wandb").glob("offline-run-*"))


def test_a_sequence_of_ones_own_loop(tmp_path, fake_wandb):
    from utsd.integrations import TeacherVecEnv

    mdp = {"budget": 8, "horizon": 2, "eval_episodes": 2}
    envs = TeacherVecEnv("human", "bitflip", n_envs=2, mdp=mdp, policy=lambda o: [0] * len(o))
    envs.reset()
    while not envs.done:
        envs.step([0, 0])
        if envs.validation_due:
            envs.validate()
    wandb_log.log_summary(envs.summary(), "proj", tmp_path, family=envs.family)
    (run,) = fake_wandb
    assert run.init["job_type"] == "sequence" and run.finished
    assert run.scalars("curve/validation_score") == envs.summary()["validation_scores"]
    assert run.summary["sequence_length"] == 2
