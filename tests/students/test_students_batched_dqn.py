"""The population-batched DQN backend: shapes, member independence, determinism, persistence,
the pure functions against their formulas, one update against SB3's DQN exactly, and learning
equivalence with SB3 DQN (slow)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from scipy import stats

from conftest import sb3_and_batched_final_scores
from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.experiments.run import run_sequence
from utsd.runtime import setup_process
from utsd.students import make_student, parse_spec
from utsd.students.batched import DQNPopulation, make_population
from utsd.students.dqn_ops import PopulationReplay, dqn_targets, huber_loss, linear_epsilon
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import make_teacher

setup_process()

SMALL = "dqn:net=16x16,learning_starts=20,target_update_interval=50,explore_steps=200,lr=1e-3"


@pytest.fixture(scope="module")
def family():
    return make_family("bitflip", n_bits=6)


def small_spec(family, text=SMALL):
    return parse_spec(text, family.student_defaults)


def member_state(pop, i):
    return [p[i].detach().clone() for p in pop.params] + [t[i].clone() for t in pop.target]


def m(v):
    return np.array([float(v)])


def test_shapes_steps_and_dispatch(family):
    pop = make_population(family, small_spec(family), [1, 2, 3])
    assert isinstance(pop, DQNPopulation)
    taken = pop.learn([m(2), m(3), m(4)], 150)
    assert taken.tolist() == [150, 150, 150]  # one env: exactly the steps asked for
    assert pop.replay.count.tolist() == [150, 150, 150]
    assert pop.epsilon.tolist() == pytest.approx([1.0 - 150 / 200 * 0.95] * 3)
    assert pop.adam_steps.tolist() == [130.0] * 3  # one update per step after learning_starts
    scores = pop.evaluate(family.test_set(), 5, seed=0)
    assert scores.shape == (3, 6) and np.all((scores >= 0) & (scores <= 1))
    obs = np.random.default_rng(0).integers(0, 2, (7, 18)).astype(np.float32)
    actions = pop.policy(1)(obs)
    assert actions.shape == (7,) and set(actions.tolist()) <= set(range(6))
    assert pop.value_fn(2)(obs).shape == (7,)


def test_training_one_member_leaves_the_others_alone(family):
    pop = make_population(family, small_spec(family), [1, 2])
    before = member_state(pop, 1)
    pop.learn([m(2), None], 120)
    assert pop.steps.tolist() == [120, 0] and pop.replay.count.tolist() == [120, 0]
    for a, b in zip(before, member_state(pop, 1)):
        assert torch.equal(a, b)
    assert not torch.equal(before[0], member_state(pop, 0)[0])


def test_same_seeds_same_students_and_a_member_learns_as_if_alone(family):
    a = make_population(family, small_spec(family), [4, 5, 6])
    b = make_population(family, small_spec(family), [4, 5, 6])
    alone = make_population(family, small_spec(family), [5])
    for pop in (a, b):
        pop.learn([m(3)] * 3, 200)
    alone.learn([m(3)], 200)
    for x, y in zip(member_state(a, 1), member_state(b, 1)):
        assert torch.equal(x, y)
    for x, y in zip(member_state(a, 1), member_state(alone, 0)):
        assert torch.allclose(x, y, atol=1e-5)


def test_target_network_follows_the_interval(family):
    pop = make_population(family, small_spec(family), [0])
    initial = [p.detach().clone() for p in pop.params]
    pop.learn([m(2)], 49)
    assert all(torch.equal(t, p0) for t, p0 in zip(pop.target, initial))
    online = [p.detach().clone() for p in pop.params]
    # The 50th env step copies the online network, then takes its own gradient step (SB3's
    # order: the target update is in _on_step, training after the step).
    pop.learn([m(2)], 1)
    assert all(torch.equal(t, p) for t, p in zip(pop.target, online))
    assert not torch.equal(pop.target[0], pop.params[0].detach())


def test_exploration_follows_the_whole_life_schedule(family):
    pop = make_population(family, small_spec(family), [0])
    pop.learn([m(1)], 100)
    assert pop.epsilon[0] == pytest.approx(1.0 - 0.5 * 0.95)
    pop.learn([m(2)], 100)  # a new task does not restart the schedule
    assert pop.epsilon[0] == pytest.approx(0.05)


def test_save_load_round_trip(family, tmp_path):
    pop = make_population(family, small_spec(family), [1, 2])
    pop.learn([m(2), m(3)], 120)
    pop.save_member(1, str(tmp_path / "s"))
    other = make_population(family, small_spec(family), [1, 2])
    other.load_member(0, str(tmp_path / "s"))
    for x, y in zip(member_state(pop, 1), member_state(other, 0)):
        assert torch.equal(x, y)
    assert other.steps[0] == 120 and other.epsilon[0] == pop.epsilon[1]
    with pytest.raises(UTSDError, match="cannot load"):
        other.load_member(0, str(tmp_path / "missing"))


def test_rejects_what_it_cannot_do(family):
    with pytest.raises(UTSDError, match="does not support optimize_memory_usage"):
        make_population(family, small_spec(family, SMALL + ",optimize_memory_usage=True"), [0])
    with pytest.raises(UTSDError, match="train_freq=0"):
        make_population(family, small_spec(family, SMALL + ",train_freq=0"), [0])
    with pytest.raises(UTSDError, match="trains dqn students"):
        DQNPopulation(family, parse_spec("ppo", family.student_defaults), [0])


def test_pure_functions_match_their_formulas():
    torch.manual_seed(0)
    pred, target = torch.randn(3, 50) * 2, torch.randn(3, 50) * 2
    ours = huber_loss(pred, target)
    ref = torch.stack([F.smooth_l1_loss(p, t) for p, t in zip(pred, target)])
    assert torch.allclose(ours, ref)
    r, d, q = (
        torch.tensor([1.0, 0.0]),
        torch.tensor([0.0, 1.0]),
        torch.tensor([[1.0, 3.0], [5.0, 2.0]]),
    )
    assert torch.allclose(dqn_targets(r, d, q, 0.9), torch.tensor([1.0 + 0.9 * 3.0, 0.0]))
    from stable_baselines3.common.utils import LinearSchedule

    sched = LinearSchedule(1.0, 0.05, 0.1)
    for prog in (0.0, 0.03, 0.1, 0.5, 1.0):
        assert linear_epsilon(prog, 1.0, 0.05, 0.1) == pytest.approx(sched(1.0 - prog))


def test_replay_grows_then_wraps():
    rep = PopulationReplay(2, 3, capacity=5)
    for t in range(4):
        obs = torch.full((2, 2, 3), float(t))
        rep.add(
            np.array([0, 1]),
            obs,
            obs,
            torch.full((2, 2), t, dtype=torch.long),
            torch.full((2, 2), float(t)),
            torch.zeros(2, 2),
        )
    assert rep.count.tolist() == [5, 5] and rep.rows == 5
    # 8 transitions into 5 slots: the oldest three (t = 0, 0, 1) were overwritten
    everything = rep.sample(np.array([0, 1]), (torch.arange(5.0) / 5).expand(2, 5))
    assert sorted(everything[2][0].tolist()) == [1.0, 2.0, 2.0, 3.0, 3.0]
    obs, actions, rewards, next_obs, dones = rep.sample(np.array([0, 1]), torch.rand(2, 7))
    assert obs.shape == next_obs.shape == (2, 7, 3) and actions.dtype == torch.long
    assert torch.equal(obs[..., 0], rewards) and torch.equal(actions, rewards.long())
    assert rewards.shape == dones.shape == (2, 7)


def test_replay_samples_only_written_rows():
    """Rows are not zeroed when allocated (torch.empty): a sample must read only the rows a
    member has written, also after the buffer grew and with members of unequal counts."""
    rep = PopulationReplay(3, 2, capacity=4096)
    written = {0: 0, 1: 0, 2: 0}
    rng = np.random.default_rng(0)
    for t in range(12):
        members = np.array([m for m in range(3) if rng.random() < 0.4 + 0.3 * m])
        if not len(members):
            continue
        e = 150
        marker = torch.full((len(members), e, 2), float(t + 1))
        rep.add(
            members, marker, marker, torch.zeros(len(members), e), marker[..., 0], marker[..., 0]
        )
        for m in members:
            written[int(m)] += e
    assert rep.rows > 1024  # it grew
    assert rep.count.tolist() == [written[m] for m in range(3)]
    for m in range(3):  # poison every row a member has not written
        rep.data[m, written[m] :] = float("nan")
    members = np.array([m for m in range(3) if written[m]])
    u = np.concatenate([rng.random((len(members), 5000)), np.full((len(members), 1), 1 - 1e-12)], 1)
    obs, _, rewards, _, _ = rep.sample(members, u)
    assert not torch.isnan(obs).any() and not torch.isnan(rewards).any()
    assert (rewards >= 1).all()


def test_one_dqn_update_matches_sb3_exactly(family):
    """SB3's DQN.train and ours, from the same weights on the same replay batch, end at the
    same weights: the TD target, Huber loss, gradient clipping and Adam agree."""
    from stable_baselines3 import DQN
    from stable_baselines3.common.type_aliases import ReplayBufferSamples

    spec = small_spec(family, "dqn:net=16x16,lr=3e-3,max_grad_norm=0.5")
    model = DQN(
        "MlpPolicy",
        family.make_vec([m(3)], seed=0),
        learning_rate=3e-3,
        max_grad_norm=0.5,
        seed=0,
        policy_kwargs={"net_arch": [16, 16]},
    )
    pop = DQNPopulation(family, spec, [0])
    q_layers = [mod for mod in model.q_net.q_net if isinstance(mod, torch.nn.Linear)]
    target_layers = [mod for mod in model.q_net_target.q_net if isinstance(mod, torch.nn.Linear)]
    with torch.no_grad():
        for j, lin in enumerate(q_layers):
            pop.params[2 * j][0] = lin.weight.T
            pop.params[2 * j + 1][0, 0] = lin.bias
        for j, lin in enumerate(target_layers):
            lin.weight.add_(0.1)  # a target different from the online net
            pop.target[2 * j][0] = lin.weight.T
            pop.target[2 * j + 1][0, 0] = lin.bias
    gen = torch.Generator().manual_seed(1)
    n = 32
    obs = torch.randint(0, 2, (n, 18), generator=gen).float()
    next_obs = torch.randint(0, 2, (n, 18), generator=gen).float()
    actions = torch.randint(0, 6, (n,), generator=gen)
    rewards = torch.randn(n, generator=gen) * 3
    dones = (torch.rand(n, generator=gen) < 0.3).float()
    samples = ReplayBufferSamples(
        obs, actions.view(-1, 1), next_obs, dones.view(-1, 1), rewards.view(-1, 1), None
    )
    model.replay_buffer.sample = lambda *args, **kwargs: samples
    from stable_baselines3.common.logger import configure

    model.set_logger(configure(None, []))
    for _ in range(3):
        model.train(gradient_steps=1, batch_size=n)
        pop._gradient_step(
            np.array([0]), (obs[None], actions[None], rewards[None], next_obs[None], dones[None])
        )
    for j, lin in enumerate(q_layers):
        assert torch.allclose(pop.params[2 * j][0].detach(), lin.weight.detach().T, atol=1e-5)
        assert torch.allclose(pop.params[2 * j + 1][0, 0].detach(), lin.bias.detach(), atol=1e-5)


def test_batched_dqn_student_runs_a_teacher_sequence(family):
    spec = small_spec(family).with_seed(3)
    student = make_student(family, spec, backend="batched")
    cfg = TeacherMDPConfig(budget=100, horizon=2, eval_episodes=5)
    summary = run_sequence(family, make_teacher("human", family), student, cfg, seed=0)
    assert summary["sequence"] == [1, 2] and summary["student_steps"] == 200


@pytest.mark.slow
def test_learning_matches_sb3_dqn_in_distribution():
    """Final test scores of 10 seeds after m = 1..4 (5k steps each, calibrated DQN defaults):
    the batched backend and SB3 DQN are indistinguishable (Mann-Whitney U) and close in mean."""
    sb3_scores, ours = sb3_and_batched_final_scores("dqn")
    p = stats.mannwhitneyu(sb3_scores, ours).pvalue
    assert p > 0.01, (sb3_scores, ours)
    assert abs(np.mean(sb3_scores) - np.mean(ours)) < 0.1


def test_hand_derived_gradients_equal_autograd_on_the_huber_loss():
    """dqn_gradients against autograd on huber_loss, with TD errors on both sides of ±1 and
    units on both sides of the ReLU."""
    from utsd.students.dqn_ops import dqn_gradients, init_q_params, q_forward

    k, b, d, a = 3, 24, 6, 4
    gen = torch.Generator().manual_seed(0)
    weights = [torch.stack(ws) for ws in zip(*[init_q_params(d, [8, 5], a, gen) for _ in range(k)])]
    x = torch.randn(k, b, d, generator=gen)
    actions = torch.randint(0, a, (k, b), generator=gen)
    with torch.no_grad():
        q_now = q_forward(x, weights).gather(-1, actions.unsqueeze(-1)).squeeze(-1)
    targets = q_now + torch.linspace(-3.0, 3.0, b).expand(k, b)  # |error| < 1 and > 1
    leaves = [w.clone().requires_grad_(True) for w in weights]
    q = q_forward(x, leaves).gather(-1, actions.unsqueeze(-1)).squeeze(-1)
    huber_loss(q, targets).sum().backward()
    ours = dqn_gradients(x, actions, targets, weights)
    for j, (mine, leaf) in enumerate(zip(ours, leaves)):
        assert mine.shape == leaf.shape
        assert torch.allclose(mine, leaf.grad, atol=1e-6, rtol=1e-5), j


def test_step_buffers_keep_the_numbers_and_are_made_once(family):
    """A gradient step that writes into reused buffers (the default) trains the same students,
    bit for bit, as one that allocates fresh tensors, and never replaces its buffers (that
    churn fragmented glibc's heap without bound on Lunar-Lander's DQN 256x256)."""
    spec = small_spec(family, SMALL + ",max_grad_norm=0.05")  # clipping on: its scratch is used
    fresh = make_population(family, spec, [7, 8, 9])
    fresh.reuse_buffers = False
    reused = make_population(family, spec, [7, 8, 9])
    for pop in (fresh, reused):
        pop.learn([m(2), m(4), m(5)], 120)
    buffers = reused._step_buffers()
    made = (*buffers.acts, *buffers.grads, buffers.flat, buffers.clip, buffers.rows)
    pointers = [t.data_ptr() for t in made]
    for pop in (fresh, reused):
        pop.learn([m(3), None, m(1)], 60)  # a subset learns: the unbuffered path
        pop.learn([m(5)] * 3, 150)
    assert fresh._buffers is None and fresh._sample_rows() is None
    for i in range(3):
        for x, y in zip(member_state(fresh, i), member_state(reused, i)):
            assert torch.equal(x, y)
    again = reused._step_buffers()
    assert again is buffers
    again_made = (*again.acts, *again.grads, again.flat, again.clip, again.rows)
    assert pointers == [t.data_ptr() for t in again_made]


def test_buffered_mlp_passes_equal_the_fresh_ones():
    from utsd.students.batched_ops import (
        StepBuffers,
        clip_coefficients,
        stacked_mlp_activations,
        stacked_mlp_gradients,
    )
    from utsd.students.dqn_ops import relu_backward

    gen = torch.Generator().manual_seed(3)
    sizes, k, b = [5, 7, 6, 3], 4, 9
    weights = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
        weights += [
            torch.randn(k, fan_in, fan_out, generator=gen),
            torch.randn(k, 1, fan_out, generator=gen),
        ]
    x = torch.randn(k, b, sizes[0], generator=gen)
    grad_out = torch.randn(k, b, sizes[-1], generator=gen)
    total = sum(w[0].numel() for w in weights)
    buf = StepBuffers.for_mlp(sizes, k, b, (k, 1, total))
    plain = stacked_mlp_gradients(
        stacked_mlp_activations(x, weights, torch.relu_), weights, grad_out.clone(), relu_backward
    )
    acts = stacked_mlp_activations(x, weights, torch.relu_, buf.acts)
    assert all(a.data_ptr() == o.data_ptr() for a, o in zip(acts[1:], buf.acts))
    into = stacked_mlp_gradients(acts, weights, grad_out.clone(), relu_backward, buf)
    for p, q, o in zip(plain, into, buf.grads):
        assert torch.equal(p, q) and q.data_ptr() == o.data_ptr()
    flat = torch.cat([g.reshape(k, 1, -1) for g in plain], dim=-1)
    assert torch.equal(clip_coefficients([flat], 0.5), clip_coefficients([flat], 0.5, buf.clip))
    assert not torch.equal(clip_coefficients([flat], 0.5), torch.ones(k))  # some are clipped
