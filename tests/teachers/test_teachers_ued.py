import json

import numpy as np
import pytest
import torch
from click.testing import CliRunner
from gymnasium import spaces

from utsd.cli import main
from utsd.errors import UTSDError
from utsd.experiments.run import run_sequence
from utsd.students import make_student, parse_spec
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import TEACHERS, TeachingContext, Transition, make_teacher
from utsd.teachers.accel import edit_level
from utsd.teachers.adversary import AdversaryTeacher
from utsd.teachers.level_sampler import (
    LevelBuffer,
    LevelBufferConfig,
    rank_weights,
    replay_weights,
    staleness_weights,
)
from utsd.teachers.minimax import minimax_reward
from utsd.teachers.paired import paired_regret
from utsd.teachers.regret import (
    collect_trajectories,
    estimate_regret,
    gae,
    max_mc,
    positive_value_loss,
    trajectories_from_steps,
)
from utsd.teachers.reinforce import AdversaryPolicy, action_spec

TINY = "ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1"
TINY_MDP = TeacherMDPConfig(budget=256, horizon=3, eval_episodes=10)


# ----------------------------------------------------------------- level sampler
def test_rank_weights_match_hand_computed():
    # ranks [3, 1, 2] -> h = [1/3, 1, 1/2]
    assert rank_weights([0.1, 0.5, 0.3], 1.0) == pytest.approx([2 / 11, 6 / 11, 3 / 11])
    # β = 0.5 squares h: [1/9, 1, 1/4] / (49/36)
    assert rank_weights([0.1, 0.5, 0.3], 0.5) == pytest.approx([4 / 49, 36 / 49, 9 / 49])


def test_staleness_weights_match_hand_computed():
    assert staleness_weights([1, 3, 4], 5) == pytest.approx([4 / 7, 2 / 7, 1 / 7])
    assert staleness_weights([5, 5], 5) == pytest.approx([0.5, 0.5])


def test_replay_weights_mix_score_and_staleness():
    p = replay_weights(np.array([0.8, 0.2]), np.array([0.0, 1.0]), 0.3)
    assert p == pytest.approx([0.56, 0.44])


def test_higher_score_is_replayed_more_often():
    buf = LevelBuffer(LevelBufferConfig(capacity=3, temperature=0.3, staleness_coef=0.3))
    for m, score in ((1, 0.1), (2, 0.9), (3, 0.5)):
        buf.insert(np.array([float(m)]), score)
    rng = np.random.default_rng(0)
    counts = np.bincount([buf.sample_replay(rng) for _ in range(3000)], minlength=3)
    assert counts[1] > counts[2] > counts[0]


def test_insertion_replaces_lowest_weight_level_only_when_newcomer_scores_higher():
    buf = LevelBuffer(LevelBufferConfig(capacity=2, staleness_coef=0.0))
    assert buf.insert(np.array([1.0]), 0.5) == 0
    assert buf.insert(np.array([2.0]), 0.2) == 1
    assert buf.insert(np.array([3.0]), 0.1) == -1  # lower than the lowest-weight level's 0.2
    assert [t[0] for t in buf.thetas] == [1.0, 2.0]
    assert buf.insert(np.array([4.0]), 0.3) == 1  # replaces θ = 2 (lowest weight)
    assert [t[0] for t in buf.thetas] == [1.0, 4.0]
    assert buf.insert(np.array([1.0]), 0.05) == 0  # a known level is re-scored, not duplicated
    assert len(buf) == 2 and buf.scores[0] == pytest.approx(0.05)


def test_replay_decision_waits_for_min_fill_and_follows_p():
    rng = np.random.default_rng(0)
    buf = LevelBuffer(LevelBufferConfig(capacity=4, replay_prob=1.0, min_fill_ratio=0.5))
    buf.insert(np.array([1.0]), 0.0)
    assert not buf.should_replay(rng)
    buf.insert(np.array([2.0]), 0.0)
    assert buf.should_replay(rng)
    half = LevelBuffer(LevelBufferConfig(capacity=1, replay_prob=0.5, min_fill_ratio=1.0))
    half.insert(np.array([1.0]), 0.0)
    assert 0.45 < np.mean([half.should_replay(rng) for _ in range(2000)]) < 0.55


# ----------------------------------------------------------------- regret estimates
def _hand_trajectories():
    # episode 0: 3 steps, terminated; episode 1: 2 steps, terminated (padded)
    rewards = np.array([[-1.0, -1.0, 0.0], [-1.0, 0.0, 0.0]])
    values = np.array([[0.5, 0.2, 0.1], [-3.0, 0.5, 0.0]])
    return trajectories_from_steps(rewards, values, np.array([3, 2]), np.zeros(2))


def test_gae_and_positive_value_loss_match_hand_computed():
    tr = _hand_trajectories()
    adv = gae(tr.rewards, tr.values, tr.next_values, tr.mask, gamma=0.9, gae_lambda=0.5)
    # δ = r + γ V' − V; A_t = δ_t + γλ A_{t+1}, γλ = 0.45
    assert adv[0] == pytest.approx(
        [-1.32 + 0.45 * (-1.11 + 0.45 * -0.1), -1.11 + 0.45 * -0.1, -0.1]
    )
    assert adv[1, :2] == pytest.approx([2.45 + 0.45 * -0.5, -0.5]) and adv[1, 2] == 0.0
    assert positive_value_loss(adv, tr.mask) == pytest.approx((0.0 + 2.225 / 2) / 2)


def test_truncated_episode_is_bootstrapped_with_terminal_value():
    tr = trajectories_from_steps(
        np.array([[-1.0, -1.0]]), np.array([[0.0, 0.0]]), np.array([2]), np.array([-4.0])
    )
    assert tr.next_values[0] == pytest.approx([0.0, -4.0])
    adv = gae(tr.rewards, tr.values, tr.next_values, tr.mask, gamma=0.5, gae_lambda=1.0)
    assert adv[0] == pytest.approx([-1.0 + 0.5 * (-3.0), -3.0])


def test_max_mc_matches_hand_computed():
    tr = _hand_trajectories()
    expected = (np.mean([-1.5, -1.2, -1.1]) + np.mean([2.0, -1.5])) / 2
    assert max_mc(tr.values, tr.mask, max_return=-1.0) == pytest.approx(expected)


def test_collect_trajectories_records_whole_episodes_of_a_real_student(bitflip):
    student = make_student(bitflip, parse_spec(TINY, bitflip.student_defaults).with_seed(0))
    student.learn(np.array([2.0]), 256)
    before = student.steps_trained
    tr = collect_trajectories(student, np.array([2.0]), episodes=8, seed=3)
    assert student.steps_trained == before  # evaluation only
    assert tr.mask.sum(axis=1).tolist() == tr.lengths.tolist()
    # Bit-Flipping: −1 per step, 0 on the step that reaches the target
    assert all(r in (-(n - 1), -n) for r, n in zip(tr.returns, tr.lengths))
    value = student.value
    obs = bitflip.make_vec([np.array([2.0])] * 8, seed=3).reset()
    assert tr.values[:, 0] == pytest.approx(value(obs), abs=1e-5)
    est = estimate_regret(student, np.array([2.0]), 8, 3, "max_mc", previous_max_return=5.0)
    assert est.max_return == 5.0 and est.env_steps == tr.env_steps


# ----------------------------------------------------------------- ACCEL, PAIRED, Minimax
def test_accel_edit_stays_in_range(bitflip):
    rng = np.random.default_rng(0)
    for m in range(1, 13):
        for edits in (1, 3):
            new = edit_level(bitflip, np.array([float(m)]), edits, rng)
            assert 1 <= new[0] <= 12 and new[0] == int(new[0])
            assert abs(new[0] - m) <= edits


def test_paired_regret_sign_and_minimax_reward():
    assert paired_regret(np.array([-3.0, -1.0]), np.array([-5.0, -7.0])) == pytest.approx(5.0)
    assert paired_regret(np.array([-12.0, -12.0]), np.array([-1.0, -3.0])) < 0
    assert minimax_reward(np.array([-2.0, -4.0])) == pytest.approx(3.0)


class _TargetReward(AdversaryTeacher):
    """An adversary paid 1 for proposing m = 5, for checking that REINFORCE ascends."""

    name = "target"

    def adversary_reward(self, theta):
        return float(theta[0] == 5.0)


def _ctx(bitflip, seed=0):
    return TeachingContext(
        bitflip,
        None,
        TeacherMDPConfig(budget=5000, horizon=4),
        bitflip.default_validation_set(),
        np.random.default_rng(seed),
    )


def test_adversary_learns_towards_its_reward(bitflip):
    teacher = _TargetReward(bitflip, lr=0.01)
    obs = np.zeros(len(bitflip.default_validation_set()), dtype=np.float32)
    x = torch.as_tensor(np.append(obs, 0.0)[None], dtype=torch.float32)
    for seed in range(30):
        _train_target(teacher, bitflip, seed)
    with torch.no_grad():
        p = teacher.policy.distribution(x).probs[0, 4].item()
    assert p > 0.5  # from 1/12


def test_box_adversary_samples_inside_bounds():
    space = spaces.Box(np.array([10.0, 1.0], np.float32), np.array([18.0, 6.0], np.float32))
    policy = AdversaryPolicy(3, action_spec(space))
    rng = np.random.default_rng(0)
    for _ in range(50):
        _, action = policy.sample(np.zeros(3, dtype=np.float32), rng)
        assert space.contains(action.astype(np.float32))


# ----------------------------------------------------------------- whole sequences
def _run(bitflip, name, seed=0, teacher=None, **options):
    spec = parse_spec(TINY, bitflip.student_defaults)
    teacher = teacher or make_teacher(name, bitflip, **options)
    student = make_student(bitflip, spec.with_seed(seed + 1))
    return teacher, run_sequence(
        bitflip,
        teacher,
        student,
        TINY_MDP,
        seed,
        make_student_fn=lambda s: make_student(bitflip, spec.with_seed(s)),
    )


@pytest.mark.parametrize("name", ["plr", "accel"])
def test_level_replay_teachers_run_a_sequence_and_count_evaluations(bitflip, name, monkeypatch):
    from utsd.teachers.level_sampler import LevelBuffer

    replayed = []
    sample_replay = LevelBuffer.sample_replay

    def recording(self, rng):
        idx = sample_replay(self, rng)
        replayed.append(bitflip.theta_to_json(self.thetas[idx]))
        return idx

    monkeypatch.setattr(LevelBuffer, "sample_replay", recording)
    _, summary = _run(bitflip, name)
    lr = summary["level_replay"]
    assert summary["sequence_length"] == 3
    assert summary["student_steps"] == 3 * 256  # exactly one training env per teacher step
    assert lr["replays"] == 3 and lr["new_levels"] >= 2  # min fill 0.5 of capacity 4
    assert summary["evaluation_only_rollouts"] == lr["new_levels"] + lr["edits"] + lr["replays"]
    assert summary["evaluation_only_env_steps"] > 0
    # PLR⊥: the student trains only on replayed levels, every one scored before it was trained on
    assert summary["sequence"] == replayed
    assert (lr["edits"] == 3) == (name == "accel")


def test_plr_trains_only_on_levels_it_scored_first(bitflip):
    teacher = make_teacher("plr", bitflip)
    scored: list[int] = []
    offer = teacher._offer

    def record(theta, kind):
        scored.append(int(theta[0]))
        return offer(theta, kind)

    teacher._offer = record
    _, summary = _run(bitflip, "plr", teacher=teacher)
    assert set(summary["sequence"]) <= set(scored)


def test_paired_runs_a_sequence_and_counts_the_antagonist(bitflip):
    _, summary = _run(bitflip, "paired")
    assert summary["sequence_length"] == 3
    assert summary["antagonist_sequence_steps"] == summary["student_steps"] == 3 * 256
    assert summary["adversary_rewards"] == summary["regrets"]
    assert summary["teacher_metrics"]["adversary_updates"] == 3  # one per decision
    assert summary["evaluation_only_rollouts"] == 6  # antagonist + protagonist per step


def test_paired_needs_a_second_student(bitflip):
    spec = parse_spec(TINY, bitflip.student_defaults)
    with pytest.raises(UTSDError, match="antagonist"):
        run_sequence(
            bitflip,
            make_teacher("paired", bitflip),
            make_student(bitflip, spec.with_seed(0)),
            TINY_MDP,
            0,
        )


def test_minimax_saves_and_loads_identical_actions(bitflip, tmp_path):
    teacher, summary = _run(bitflip, "minimax")
    assert len(summary["adversary_rewards"]) == 3 and TEACHERS["minimax"].trainable
    teacher.save(str(tmp_path))
    loaded = make_teacher("minimax", bitflip)
    loaded.load(str(tmp_path))
    obs = np.linspace(0, 1, len(bitflip.default_validation_set())).astype(np.float32)
    actions = []
    for t in (teacher, loaded):
        t.begin(_ctx(bitflip, seed=7))
        actions.append([t.act(obs, {"t": k % 4}) for k in range(20)])
    assert actions[0] == actions[1]
    assert loaded.updates == teacher.updates == 3


def _train_target(teacher, bitflip, seed):
    obs = np.zeros(len(bitflip.default_validation_set()), dtype=np.float32)
    teacher.begin(_ctx(bitflip, seed=seed))
    for t in range(4):
        teacher.observe(Transition(obs, teacher.act(obs, {"t": t}), 0.0, obs, False, False, {}))
    teacher.end()


def test_adversary_learning_resumes_identically_after_load(bitflip, tmp_path):
    teacher = _TargetReward(bitflip, lr=0.01)
    for seed in range(3):
        _train_target(teacher, bitflip, seed)
    teacher.save(str(tmp_path))
    loaded = _TargetReward(bitflip)
    loaded.load(str(tmp_path))
    for t in (teacher, loaded):
        _train_target(t, bitflip, 99)
    a, b = teacher.policy.state_dict(), loaded.policy.state_dict()
    assert all(torch.allclose(a[k], b[k], atol=1e-7) for k in a)


def test_corrupt_adversary_checkpoint_is_a_clear_error(bitflip, tmp_path):
    teacher, _ = _run(bitflip, "minimax")
    teacher.save(str(tmp_path))
    with pytest.raises(UTSDError, match="not 'paired'"):
        make_teacher("paired", bitflip).load(str(tmp_path))
    (tmp_path / "tensors.safetensors").write_bytes(b"not a tensor file")
    with pytest.raises(UTSDError, match="corrupt"):
        make_teacher("minimax", bitflip).load(str(tmp_path))


def test_adversary_acts_in_a_worker_and_learns_in_the_main_process(bitflip):
    main, _ = _run(bitflip, "minimax")
    actor = make_teacher("minimax", bitflip)
    actor.load_policy_state(main.policy_state())
    _, summary = _run(bitflip, "minimax", seed=1, teacher=actor)
    assert summary["teacher_metrics"] == {}  # the actor does not learn
    record = actor.episode_record()
    assert [r for _, _, r in record] == summary["adversary_rewards"]
    before = {k: v.clone() for k, v in main.policy.state_dict().items()}
    metrics = main.learn_from([record, record])
    assert metrics["adversary_updates"] == main.updates == 3 + 2 * len(record)
    assert any(not torch.equal(before[k], v) for k, v in main.policy.state_dict().items())


def test_regret_of_a_dqn_student_uses_max_q(bitflip):
    student = make_student(
        bitflip,
        parse_spec("dqn:learning_starts=10,buffer_size=500", bitflip.student_defaults).with_seed(0),
    )
    est = estimate_regret(student, np.array([3.0]), 4, 0, "max_mc")
    tr = collect_trajectories(student, np.array([3.0]), 4, 0)
    assert est.score == pytest.approx(max_mc(tr.values, tr.mask, tr.returns.max()))


@pytest.mark.parametrize("name", ["accel", "paired"])
def test_utsd_run_with_a_ued_teacher_reports_its_costs(tmp_path, name):
    out = tmp_path / name
    res = CliRunner().invoke(
        main,
        [
            "run",
            "--teacher",
            name,
            "--out",
            str(out),
            "--budget",
            "64",
            "--horizon",
            "2",
            "--eval-episodes",
            "5",
            "--no-progress",
            "--untrained",
            "--student",
            TINY,
        ],
    )
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["teacher"] == name and summary["evaluation_only_rollouts"] > 0
    assert ("antagonist_sequence_steps" in summary) == (name == "paired")
