"""TensorBoard logs of trainings and runs: what they hold, resume without duplicates, the extra."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from utsd.cli import main
from utsd.errors import UTSDError
from utsd.experiments.train import TrainConfig, train_teacher
from utsd.runtime import tensorboard as tb
from utsd.runtime import write_json_atomic
from utsd.runtime.checkpoint import CHECKPOINTS, LATEST

TINY = {"hidden": [16], "encoder_hidden": [16], "updates_per_episode": 3}
MDP = {"budget": 128, "horizon": 2, "eval_episodes": 4}


def scalars(log_dir) -> dict[str, list[tuple[int, float]]]:
    acc = EventAccumulator(str(log_dir))
    acc.Reload()
    return {t: [(e.step, e.value) for e in acc.Scalars(t)] for t in acc.Tags()["scalars"]}


def rows(out) -> list[dict]:
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def training(tmp_path_factory):
    out = tmp_path_factory.mktemp("tb") / "meta"
    config = TrainConfig(
        episodes=3,
        workers=1,
        checkpoint_every=2,
        seed=3,
        student_backend="batched",
        batch_students=1,
        teacher_options=TINY,
        mdp=MDP,
    )
    train_teacher(config, out, progress=False, tensorboard=True)
    return out, config


def test_training_logs_every_episode_its_teacher_metrics_and_a_curve_per_teacher_step(training):
    out, _ = training
    episodes = scalars(out / tb.TB_DIR)
    logged = rows(out)
    assert [v for _, v in episodes["episode/return"]] == pytest.approx(
        [r["return"] for r in logged]
    )
    assert [s for s, _ in episodes["episode/sequence_length"]] == [0, 1, 2]
    for name in ("kl", "critic_loss", "actor_loss", "entropy"):
        assert len(episodes[f"teacher/{name}"]) == 3, name
    curves = scalars(out / tb.TB_DIR / "curves")
    total_steps = logged[-1]["teacher_steps"]
    assert [s for s, _ in curves["curve/validation_score"]] == list(range(1, total_steps + 1))
    last = curves["curve/validation_score"][-1][1]
    assert last == pytest.approx(logged[-1]["final_validation_score"])


def test_resume_purges_points_after_the_checkpoint(training, tmp_path):
    """Episode 2 was logged after the checkpoint at episode 2: resumed from there, it is logged
    once, not twice (TensorBoard's purge_step, as metrics.jsonl drops its row)."""
    import shutil

    out, config = training
    copy = tmp_path / "meta"
    shutil.copytree(out, copy)
    write_json_atomic(copy / CHECKPOINTS / LATEST, {"checkpoint": "ep000002"})
    train_teacher(config, copy, resume=True, progress=False, tensorboard=True)
    episodes = scalars(copy / tb.TB_DIR)
    assert [s for s, _ in episodes["episode/return"]] == [0, 1, 2]
    assert [v for _, v in episodes["episode/return"]] == pytest.approx(
        [r["return"] for r in rows(copy)]
    )
    steps = [s for s, _ in scalars(copy / tb.TB_DIR / "curves")["curve/test_score"]]
    assert steps == sorted(set(steps)) == list(range(1, rows(copy)[-1]["teacher_steps"] + 1))


def test_without_the_extra_auto_is_off_and_asking_is_one_clear_error(monkeypatch):
    monkeypatch.setattr(tb, "tensorboard_available", lambda: False)
    assert tb.resolve_tensorboard(None) is False
    assert tb.resolve_tensorboard(False) is False
    with pytest.raises(UTSDError, match=r"tensorboard extra: pip install"):
        tb.resolve_tensorboard(True)
    monkeypatch.setattr(tb, "tensorboard_available", lambda: True)
    assert tb.resolve_tensorboard(None) is True


def test_run_writes_its_curve_and_no_tensorboard_writes_none(tmp_path):
    common = ["run", "--teacher", "human", "--student", "ppo:net=16x16", "--budget", "64"]
    common += ["--horizon", "3", "--eval-episodes", "3", "--no-progress"]
    result = CliRunner().invoke(main, [*common, "--tensorboard", "--out", str(tmp_path / "a")])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    curve = scalars(tmp_path / "a" / tb.TB_DIR)["curve/test_score"]
    assert [s for s, _ in curve] == list(range(1, summary["sequence_length"] + 1))
    assert [v for _, v in curve] == pytest.approx(summary["test_scores"])
    result = CliRunner().invoke(main, [*common, "--no-tensorboard", "--out", str(tmp_path / "b")])
    assert result.exit_code == 0, result.output
    assert not (tmp_path / "b" / tb.TB_DIR).exists()
