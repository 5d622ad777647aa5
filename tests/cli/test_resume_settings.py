"""Resuming refuses changed settings: ``utsd run --resume``, ``utsd design`` on an existing
session and ``train-teacher --resume --workers N`` name what changed in one line, and leave
the directory as it was."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from click.testing import CliRunner

from utsd.cli import main
from utsd.errors import UTSDError
from utsd.experiments.train_config import TrainConfig, check_resume_workers, round_plan

TINY = ["--budget", "64", "--horizon", "1", "--eval-episodes", "2", "--no-progress"]
TINY_TEACHER = {"hidden": "[16]", "encoder_hidden": "[16]", "updates_per_episode": "1"}
POPULATION = """
train:
  - {algo: ppo, net: [16]}
  - {algo: ppo, net: [8]}
heldout:
  - {algo: ppo}
"""


def _digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and not p.name.startswith(".utsd-lock")
    }


def _one_line_error(result) -> str:
    assert result.exit_code != 0, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    return lines[0]


def test_run_resume_refuses_changed_settings_and_keeps_a_same_one(tmp_path):
    out = tmp_path / "run"
    args = ["run", "--teacher", "human", *TINY, "--out", str(out)]
    assert CliRunner().invoke(main, args).exit_code == 0
    before = _digest(out)
    kept = CliRunner().invoke(main, [*args, "--resume"])
    assert kept.exit_code == 0 and f"kept (finished before) {out}/summary.json" in kept.output
    assert "wrote" not in kept.output
    refused = CliRunner().invoke(main, [*args, "--resume", "--seed", "3", "--teacher", "dr"])
    line = _one_line_error(refused)
    assert "changed: seed, student.seed, teacher" in line and "--overwrite" in line
    refused = CliRunner().invoke(main, [*args, "--resume", "--student", "ppo:lr=1e-4"])
    assert "changed: student.lr" in _one_line_error(refused)
    refused = CliRunner().invoke(main, [*args, "--resume", "--horizon", "2"])
    assert "changed: mdp.horizon" in _one_line_error(refused)
    assert _digest(out) == before


def test_run_resume_of_an_unfinished_run_refuses_changed_settings_too(tmp_path):
    out = tmp_path / "run"
    args = ["run", "--teacher", "human", *TINY, "--out", str(out)]
    assert CliRunner().invoke(main, args).exit_code == 0
    manifest = out / ".utsd-run.json"
    manifest.write_text(manifest.read_text().replace('"complete": true', '"complete": false'))
    before = _digest(out)
    refused = CliRunner().invoke(main, [*args, "--resume", "--seed", "4"])
    assert "changed: seed" in _one_line_error(refused)
    assert _digest(out) == before
    again = CliRunner().invoke(main, [*args, "--resume"])
    assert again.exit_code == 0 and f"wrote {out}/summary.json" in again.output


def test_run_resume_compares_a_config_written_before_newer_keys_with_their_defaults(tmp_path):
    import yaml

    out = tmp_path / "run"
    args = ["run", "--teacher", "human", *TINY, "--out", str(out)]
    assert CliRunner().invoke(main, args).exit_code == 0
    config = yaml.safe_load((out / "config.yaml").read_text())
    for key in ("untrained", "student_backend"):
        config.pop(key)
    config["mdp"].pop("stop_at_competence")
    (out / "config.yaml").write_text(yaml.safe_dump(config))
    assert CliRunner().invoke(main, [*args, "--resume"]).exit_code == 0


def test_design_refuses_settings_a_session_did_not_start_with(tmp_path):
    session = tmp_path / "s"
    start = ["design", "--session", str(session), "--horizon", "4"]
    assert CliRunner().invoke(main, start).exit_code == 0
    before = _digest(session)
    # the same settings again are fine
    same = [*start, "--seed", "0", "--validation", "default", "--epsilon", "0.05"]
    assert CliRunner().invoke(main, same).exit_code == 0
    for flags, needle in (
        (["--horizon", "5"], "horizon (4 → 5)"),
        (["--epsilon", "0.2"], "epsilon (0.05 → 0.2)"),
        (["--seed", "2"], "seed (0 → 2)"),
        (["--validation", "uniform"], "validation"),
        (["--teacher-option", "sequence=[1,2]"], "teacher option sequence"),
    ):
        refused = CliRunner().invoke(main, ["design", "--session", str(session), *flags])
        line = _one_line_error(refused)
        assert needle in line and "new --session" in line, line
    assert _digest(session) == before


def test_design_refuses_another_teacher_checkpoint(tmp_path):
    from utsd.domains import make_family
    from utsd.teachers import make_teacher

    family = make_family("bitflip")
    checkpoints = []
    for width in (16, 8):  # two checkpoints (teachers built alike start with equal weights)
        teacher = make_teacher("meta", family, hidden=[width], encoder_hidden=[16])
        teacher.build(len(family.default_validation_set()))
        path = tmp_path / f"ck{width}"
        teacher.save(str(path))
        checkpoints.append(path)
    session = tmp_path / "s"
    start = ["design", "--session", str(session), "--teacher-checkpoint", str(checkpoints[0])]
    assert CliRunner().invoke(main, start).exit_code == 0, CliRunner().invoke(main, start).output
    assert CliRunner().invoke(main, start).exit_code == 0  # the same checkpoint: continued
    again = ["design", "--session", str(session), "--teacher-checkpoint", str(checkpoints[1])]
    assert "teacher checkpoint" in _one_line_error(CliRunner().invoke(main, again))


def test_round_plans_tell_which_worker_counts_change_a_training():
    lockstep = TrainConfig(episodes=8, batch_students=4)
    assert round_plan(lockstep, "batched", 1, 0) != round_plan(lockstep, "batched", 2, 0)
    # more workers than a round has jobs: the same rounds
    one = TrainConfig(episodes=8, batch_students=1)
    assert round_plan(one, "batched", 1, 4) == round_plan(one, "batched", 3, 4)
    check_resume_workers(one, "batched", 4, 1, 3)
    sb3 = TrainConfig(episodes=8)
    # a serial round and a pool's round of one episode are run differently
    assert round_plan(sb3, "sb3", 1, 7) != round_plan(sb3, "sb3", 2, 7)
    with pytest.raises(UTSDError, match="resume with --workers 1"):
        check_resume_workers(sb3, "sb3", 2, 1, 2)
    check_resume_workers(sb3, "sb3", 2, None, 2)  # not known: a checkpoint of old


def test_train_teacher_resume_with_other_workers_is_refused(tmp_path):
    population = tmp_path / "pop.yaml"
    population.write_text(POPULATION)
    out = tmp_path / "train"
    args = ["train-teacher", "--out", str(out), "--no-progress"]
    first = [*args, "--population", str(population), "--episodes", "2", "--workers", "1"]
    first += ["--batch-students", "2"]
    first += [*TINY[:-1], "--checkpoint-every", "2"]
    first += [f"--teacher-option={k}={v}" for k, v in TINY_TEACHER.items()]
    result = CliRunner().invoke(main, first)
    assert result.exit_code == 0, result.output
    before = _digest(out)
    resumed = [*args, "--resume", "--episodes", "4", "--workers", "2"]
    line = _one_line_error(CliRunner().invoke(main, resumed))
    assert "ran with 1" in line and "resume with --workers 1" in line, line
    assert _digest(out) == before
    same = CliRunner().invoke(main, [*args, "--resume", "--episodes", "4", "--workers", "1"])
    assert same.exit_code == 0, same.output
