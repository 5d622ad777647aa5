import json

import numpy as np
import pytest
from click.testing import CliRunner

from utsd.cli import main
from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.experiments.lockstep import collect_lockstep
from utsd.students import parse_spec
from utsd.students.population import load_population
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import make_teacher

TINY = TeacherMDPConfig(budget=128, horizon=3, eval_episodes=5)
SPEC = "ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1"


def lockstep_batch(family, name):
    """Three lockstep episodes of a fresh ``name`` teacher on tiny PPO students; the teacher
    and the episodes."""
    teacher = make_teacher(name, family)
    teacher.build(12)
    return teacher, collect_lockstep(
        family,
        name,
        {},
        teacher.policy_state(),
        parse_spec(SPEC, family.student_defaults),
        [1, 2, 3],
        [10, 11, 12],
        TINY,
        family.test_set(),
    )


def test_lockstep_episodes_match_the_teacher_mdp_protocol(bitflip):
    teacher, results = lockstep_batch(bitflip, "meta")
    assert len(results) == 3
    for summary, record in results:
        assert summary["sequence_length"] == 3 and len(summary["test_scores"]) == 3
        assert summary["return"] == sum(summary["rewards"])
        assert np.allclose(
            summary["rewards"], np.array(summary["validation_scores"]) - 1.0 - TINY.step_cost
        )
        assert record["obs"].shape == (3, 12) and record["rew"].shape[0] == 3
    # members are different students: their seeds give different sequences or scores
    assert len({json.dumps(s["validation_scores"]) for s, _ in results}) > 1
    before = teacher.policy_state()["arrays"]
    metrics = teacher.learn_from([rec for _, rec in results])
    after = teacher.policy_state()["arrays"]
    assert metrics and any(not np.array_equal(before[k], after[k]) for k in before)


def test_train_teacher_with_the_batched_backend(tmp_path):
    out = tmp_path / "t"
    args = [
        "train-teacher",
        "--teacher",
        "meta",
        "--student-backend",
        "batched",
        "--batch-students",
        "3",
        "--episodes",
        "6",
        "--budget",
        "64",
        "--horizon",
        "2",
        "--eval-episodes",
        "5",
        "--no-progress",
        "--out",
        str(out),
    ]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    rows = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["episode"] for r in rows] == list(range(6))
    # every member the batched backend trains (PPO and DQN: all of Bit-Flipping's) can be drawn
    members = {m.label for m in load_population(make_family("bitflip"), "train").members}
    assert {r["student"] for r in rows} <= members
    res = CliRunner().invoke(
        main, ["train-teacher", "--episodes", "9", "--resume", "--out", str(out), "--no-progress"]
    )
    assert res.exit_code == 0, res.output
    assert len((out / "metrics.jsonl").read_text().splitlines()) == 9


def test_companion_pool_trains_companions_together_and_once(bitflip):
    from utsd.experiments.lockstep import CompanionPool
    from utsd.students.batched import make_population

    spec = parse_spec(SPEC, bitflip.student_defaults)
    pool = CompanionPool(bitflip, spec)
    a, b, c = (pool.make(s) for s in (5, 6, 7))
    pool.build()
    theta_a, theta_b = bitflip.decode(2), bitflip.decode(4)
    start = [s.steps_trained for s in (a, b, c)]
    pool.train_together([(a, theta_a, 64), (b, theta_b, 64)])
    assert [s.steps_trained for s in (a, b, c)] == [start[0] + 64, start[1] + 64, start[2]]
    # the companion's own call for the same θ and budget finds the work done ...
    assert a.learn(theta_a, 64) == 64 and a.steps_trained == start[0] + 64
    # ... once; a different θ (or the same one again) trains
    assert b.learn(theta_a, 64) == 64 and b.steps_trained == start[1] + 128
    assert a.learn(theta_a, 64) == 64 and a.steps_trained == start[0] + 128
    # training together is training each member alone
    alone = make_population(bitflip, spec, [5]).member(0)
    alone.learn(theta_a, 64)
    alone.learn(theta_a, 64)
    assert np.isclose(alone.state_fingerprint(), pool.member(0).state_fingerprint(), rtol=1e-5)
    with pytest.raises(UTSDError, match="begin"):
        pool.make(8)


def test_lockstep_paired_trains_one_antagonist_per_episode(bitflip):
    teacher, results = lockstep_batch(bitflip, "paired")
    for summary, record in results:
        n = summary["sequence_length"]
        assert summary["antagonist_sequence_steps"] == n * TINY.budget
        assert len(summary["regrets"]) == n == len(record)
        assert summary["regrets"] == [r for _, _, r in record]
    # the antagonists are different students (own seeds): different regrets
    assert len({json.dumps(s["regrets"]) for s, _ in results}) > 1
    metrics = teacher.learn_from([rec for _, rec in results])
    assert metrics["adversary_updates"] == sum(len(rec) for _, rec in results)
