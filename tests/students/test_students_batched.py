"""The population-batched PPO backend: shapes, member independence, determinism, persistence,
the pure functions against their formulas, and learning equivalence with SB3 PPO (slow)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy import stats

from conftest import sb3_and_batched_final_scores
from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.experiments.run import run_sequence
from utsd.runtime import setup_process
from utsd.students import make_student, parse_spec
from utsd.students.batched import (
    PPOPopulation,
    batched_adam_step,
    clip_coefficients,
    gae_advantages,
    make_population,
)
from utsd.students.batched_ops import foreach_adam_step
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import make_teacher
from utsd.vec_teacher_mdp import VecTeacherMDP

setup_process()

# One rollout = n_steps · n_envs = 32 · 4 = 128 steps; 4 minibatches × 2 epochs per rollout.
SMALL = "ppo:net=16x16,n_envs=4,n_steps=32,batch_size=32,n_epochs=2,lr=1e-3"


@pytest.fixture(scope="module")
def family():
    return make_family("bitflip", n_bits=6)


def small_spec(family, text=SMALL):
    return parse_spec(text, family.student_defaults)


def member_params(pop, i):
    return [p[i].detach().clone() for p in pop.params]


def m(v):
    return np.array([float(v)])


def test_shapes_and_steps(family):
    pop = PPOPopulation(family, small_spec(family), [1, 2, 3])
    taken = pop.learn([m(2), m(3), m(4)], 200)
    assert taken.tolist() == [256, 256, 256]  # ⌈200 / 128⌉ rollouts, as SB3's learn
    scores = pop.evaluate(family.test_set(), 5, seed=0)
    assert scores.shape == (3, 6) and np.all((scores >= 0) & (scores <= 1))
    obs = np.random.default_rng(0).integers(0, 2, (7, 18)).astype(np.float32)
    actions = pop.policy(1)(obs)
    assert actions.shape == (7,) and set(actions.tolist()) <= set(range(6))
    assert pop.value_fn(2)(obs).shape == (7,)


def test_training_one_member_leaves_the_others_alone(family):
    pop = PPOPopulation(family, small_spec(family), [1, 2])
    before = member_params(pop, 1)
    adam_before = [x[1].clone() for x in pop.exp_avg_sq]
    pop.learn([m(3), None], 128)
    assert pop.steps.tolist() == [128, 0]
    assert all(torch.equal(a, b) for a, b in zip(before, member_params(pop, 1)))
    assert all(torch.equal(a, x[1]) for a, x in zip(adam_before, pop.exp_avg_sq))
    assert not all(torch.equal(a, b) for a, b in zip(before, member_params(pop, 0)))


def test_members_do_not_depend_on_each_others_data(family):
    """Member 1 trains on m = 5 next to a member 0 on m = 2 or m = 6: same result."""
    a = PPOPopulation(family, small_spec(family), [7, 8])
    b = PPOPopulation(family, small_spec(family), [7, 8])
    a.learn([m(2), m(5)], 256)
    b.learn([m(6), m(5)], 256)
    assert all(
        torch.allclose(x, y, atol=1e-6) for x, y in zip(member_params(a, 1), member_params(b, 1))
    )
    assert not all(
        torch.allclose(x, y, atol=1e-6) for x, y in zip(member_params(a, 0), member_params(b, 0))
    )


def test_a_member_matches_the_same_seed_trained_alone(family):
    pop = PPOPopulation(family, small_spec(family), [4, 5, 6])
    alone = PPOPopulation(family, small_spec(family), [5])
    pop.learn([m(3)] * 3, 256)
    alone.learn([m(3)], 256)
    assert all(
        torch.allclose(x, y, atol=1e-6)
        for x, y in zip(member_params(pop, 1), member_params(alone, 0))
    )


def test_seeds_make_training_deterministic_and_distinct(family):
    runs = []
    for _ in range(2):
        pop = PPOPopulation(family, small_spec(family), [3, 9])
        pop.learn([m(4), m(4)], 128)
        runs.append(pop)
    assert all(torch.equal(x, y) for x, y in zip(runs[0].params, runs[1].params))
    assert not all(
        torch.equal(x, y) for x, y in zip(member_params(runs[0], 0), member_params(runs[0], 1))
    )


def test_save_load_round_trip(family, tmp_path):
    pop = PPOPopulation(family, small_spec(family), [1, 2])
    pop.learn([m(2), m(3)], 128)
    pop.member(0).save(str(tmp_path / "s"))
    other = PPOPopulation(family, small_spec(family), [1, 2])
    other.member(1).population.load_member(1, str(tmp_path / "s"))
    assert all(torch.equal(x, y) for x, y in zip(member_params(pop, 0), member_params(other, 1)))
    assert other.steps[1] == 128
    with pytest.raises(UTSDError, match="cannot load"):
        other.load_member(0, str(tmp_path / "missing"))


def test_rejects_what_it_cannot_do(family):
    with pytest.raises(UTSDError, match="ppo and dqn only"):
        make_population(family, parse_spec("a2c", family.student_defaults), [0])
    with pytest.raises(UTSDError, match="does not support target_kl"):
        PPOPopulation(family, small_spec(family, SMALL + ",target_kl=0.02"), [0])
    pop = PPOPopulation(family, small_spec(family), [0])
    with pytest.raises(UTSDError, match="expected 1"):
        pop.learn([m(1), m(2)], 10)
    with pytest.raises(UTSDError, match="outside"):
        pop.learn([m(9)], 10)


def test_gae_matches_the_recursion():
    rewards = torch.tensor([[1.0], [0.0], [2.0]])
    values = torch.tensor([[0.5], [0.2], [0.1]])
    starts = torch.tensor([[1.0], [0.0], [1.0]])  # an episode ends after step 1
    adv, ret = gae_advantages(
        rewards, values, starts, torch.tensor([0.3]), torch.tensor([0.0]), gamma=0.9, gae_lambda=0.8
    )
    a2 = 2.0 + 0.9 * 0.3 - 0.1
    a1 = 0.0 - 0.2  # next state starts a new episode: no bootstrap
    a0 = (1.0 + 0.9 * 0.2 - 0.5) + 0.9 * 0.8 * a1
    assert torch.allclose(adv[:, 0], torch.tensor([a0, a1, a2]))
    assert torch.allclose(ret, adv + values)


@pytest.mark.parametrize("adam", [batched_adam_step, foreach_adam_step])
def test_batched_adam_and_clipping_match_torch_per_member(adam):
    gen = torch.Generator().manual_seed(0)
    params = [torch.randn(3, 2, 4, 5, generator=gen), torch.randn(3, 2, 1, 5, generator=gen)]
    refs = [[p[i].clone().requires_grad_(True) for p in params] for i in range(3)]
    opts = [torch.optim.Adam(r, lr=1e-2, eps=1e-5) for r in refs]
    m = [torch.zeros_like(p) for p in params]
    v = [torch.zeros_like(p) for p in params]
    step = torch.zeros(3)
    for _ in range(3):
        grads = [torch.randn(p.shape, generator=gen) * 3 for p in params]
        coef = clip_coefficients(grads, 0.5)
        clipped = [g * coef.view(-1, 1, 1, 1) for g in grads]
        step += 1
        adam(params, clipped, m, v, step, lr=1e-2)
        for i in range(3):
            for r, g in zip(refs[i], grads):
                r.grad = g[i].clone()
            torch.nn.utils.clip_grad_norm_(refs[i], 0.5)
            opts[i].step()
    for i in range(3):
        assert all(torch.allclose(p[i], r, atol=1e-6) for p, r in zip(params, refs[i]))


def test_fused_and_foreach_adam_agree_with_per_member_step_counts():
    gen = torch.Generator().manual_seed(1)
    shapes = [(4, 2, 3, 5), (4, 2, 1, 5)]
    a = [[torch.randn(s, generator=gen) for s in shapes] for _ in range(3)]  # params, m, v
    a[2] = [x.abs() for x in a[2]]
    b = [[x.clone() for x in xs] for xs in a]
    grads = [torch.randn(s, generator=gen) for s in shapes]
    step = torch.tensor([1.0, 2.0, 5.0, 40.0])
    batched_adam_step(*[a[0], grads, a[1], a[2]], step, lr=3e-3)
    foreach_adam_step(*[b[0], grads, b[1], b[2]], step, lr=3e-3)
    for xs, ys in zip(a, b):
        assert all(torch.allclose(x, y, atol=1e-6) for x, y in zip(xs, ys))
    assert not torch.allclose(a[0][0], torch.zeros(shapes[0]))


def test_batched_student_runs_a_teacher_sequence(family):
    spec = small_spec(family).with_seed(3)
    student = make_student(family, spec, backend="batched")
    cfg = TeacherMDPConfig(budget=128, horizon=2, eval_episodes=5)
    summary = run_sequence(family, make_teacher("human", family), student, cfg, seed=0)
    assert summary["sequence"] == [1, 2] and summary["student_steps"] == 256
    with pytest.raises(UTSDError, match="unknown student backend"):
        make_student(family, spec, backend="jax")


def test_vec_teacher_mdp_steps_members_in_lockstep(family):
    pop = PPOPopulation(family, small_spec(family), [1, 2, 3])
    cfg = TeacherMDPConfig(budget=128, horizon=2, eval_episodes=5)
    vec = VecTeacherMDP(family, pop, family.test_set(), cfg)
    obs, infos = vec.reset()
    assert obs.shape == (3, 6) and len(infos) == 3
    obs, rew, term, trunc, infos = vec.step([0, 1, 2])
    assert pop.steps.tolist() == [128] * 3
    assert np.allclose(rew, obs.mean(axis=1) - 1.0 - cfg.step_cost)
    assert [info["theta"][0] for info in infos] == [1.0, 2.0, 3.0]
    obs, rew, term, trunc, infos = vec.step([0, 1, 2])
    assert np.all(term | trunc) and vec.done.all()
    vec.step([0, 0, 0])  # finished MDPs are not trained further
    assert pop.steps.tolist() == [256] * 3


def test_vec_teacher_mdp_tracks_the_test_set_as_configured(family):
    """``track_test="final"`` in lockstep: test scores only in each member's last state, the
    states of a lockstep run that never measures the test set, and every state measured with
    ``True``."""
    runs = {}
    for track in (True, False, "final"):
        pop = PPOPopulation(family, small_spec(family), [1, 2])
        cfg = TeacherMDPConfig(budget=128, horizon=2, eval_episodes=5, track_test=track)
        vec = VecTeacherMDP(family, pop, family.default_validation_set(), cfg)
        obs, infos = vec.reset()
        steps = [(obs, [("test_score" in i) for i in infos])]
        for _ in range(2):
            obs, rew, term, trunc, infos = vec.step([0, 1])
            steps.append((obs, [("test_score" in i) for i in infos]))
        runs[track] = steps
    for (obs_n, tested_n), (obs_f, _) in zip(runs[False], runs["final"]):
        assert np.array_equal(obs_n, obs_f) and not any(tested_n)
    assert all(all(tested) for _, tested in runs[True])
    assert [tested for _, tested in runs["final"]] == [[False] * 2, [False] * 2, [True] * 2]


@pytest.mark.slow
def test_learning_matches_sb3_ppo_in_distribution():
    """Final test scores of 10 seeds after m = 1..4 (5k steps each, calibrated PPO defaults):
    the batched backend and SB3 PPO are indistinguishable (Mann-Whitney U) and close in mean."""
    sb3_scores, ours = sb3_and_batched_final_scores("ppo")
    p = stats.mannwhitneyu(sb3_scores, ours).pvalue
    assert p > 0.01, (sb3_scores, ours)
    assert abs(np.mean(sb3_scores) - np.mean(ours)) < 0.1


def test_run_config_checks_the_student_backend():
    from utsd.experiments.run import RunConfig

    RunConfig(student_backend="batched").resolve()
    with pytest.raises(UTSDError, match="unknown student backend"):
        RunConfig(student_backend="jax").resolve()
    with pytest.raises(UTSDError, match="ppo and dqn only"):
        RunConfig(student="a2c", student_backend="batched").resolve()


def test_one_ppo_update_matches_sb3_exactly(family):
    """SB3's PPO.train and ours, from the same weights on SB3's rollout buffer (full-batch
    minibatches, so shuffling cannot matter), end at the same weights: the losses, advantage
    normalization, gradient clipping and Adam agree."""
    from stable_baselines3 import PPO

    spec = small_spec(
        family, "ppo:net=16x16,n_envs=4,n_steps=32,batch_size=128,n_epochs=3,lr=3e-3,ent_coef=0.01"
    )
    model = PPO(
        "MlpPolicy",
        family.make_vec([m(3)] * 4, seed=0),
        n_steps=32,
        batch_size=128,
        n_epochs=3,
        learning_rate=3e-3,
        ent_coef=0.01,
        seed=0,
        policy_kwargs={"net_arch": [16, 16]},
    )
    pop = PPOPopulation(family, spec, [0])
    pol = model.policy
    towers = (pol.mlp_extractor.policy_net, pol.mlp_extractor.value_net)

    def sb3_layers():
        hidden = [[t[0], t[2]] for t in towers]
        return [(hidden[0][j], hidden[1][j]) for j in range(2)] + [(pol.action_net, pol.value_net)]

    with torch.no_grad():
        for j, (lin_pi, lin_vf) in enumerate(sb3_layers()):
            w, b = pop.params[2 * j], pop.params[2 * j + 1]
            w.zero_(), b.zero_()
            for k, lin in enumerate((lin_pi, lin_vf)):
                w[0, k, :, : lin.out_features] = lin.weight.T
                b[0, k, 0, : lin.out_features] = lin.bias
    model.learn(128)
    rb = model.rollout_buffer  # flattened by SB3's get(): (n_steps · n_envs, ...)
    buf = {
        "obs": torch.as_tensor(rb.observations)[None],
        "actions": torch.as_tensor(rb.actions).long().reshape(1, -1),
        "log_probs": torch.as_tensor(rb.log_probs).reshape(1, -1),
        "advantages": torch.as_tensor(rb.advantages).reshape(1, -1),
        "returns": torch.as_tensor(rb.returns).reshape(1, -1),
    }
    pop._update(np.array([0]), buf)
    for j, (lin_pi, lin_vf) in enumerate(sb3_layers()):
        for k, lin in enumerate((lin_pi, lin_vf)):
            ours_w = pop.params[2 * j][0, k, :, : lin.out_features].detach()
            assert torch.allclose(ours_w, lin.weight.detach().T, atol=1e-5), (j, k)
            ours_b = pop.params[2 * j + 1][0, k, 0, : lin.out_features].detach()
            assert torch.allclose(ours_b, lin.bias.detach(), atol=1e-5), (j, k)


@pytest.mark.parametrize("ent_coef", [0.0, 0.05])
def test_hand_derived_gradients_equal_autograd_on_the_ppo_loss(family, ent_coef):
    """ppo_gradients against autograd on the loss written with the pure functions, for
    several members, ratios on both sides of the clip range and advantages of both signs."""
    from utsd.students.ppo_ops import (
        clipped_surrogate_loss,
        init_member_params,
        ppo_gradients,
        towers_forward,
    )

    k, b, d, a = 3, 20, 7, 5
    gen = torch.Generator().manual_seed(0)
    weights = [
        torch.stack(ws) for ws in zip(*[init_member_params(d, [8, 6], a, gen) for _ in range(k)])
    ]
    weights = [w + 0.3 * torch.randn(w.shape, generator=gen) for w in weights]
    x = torch.randn(k, b, d, generator=gen)
    actions = torch.randint(0, a, (k, b), generator=gen)
    adv = torch.randn(k, b, generator=gen)
    returns = torch.randn(k, b, generator=gen)
    with torch.no_grad():
        logits, _ = towers_forward(x, weights)
        now = torch.log_softmax(logits, -1).gather(-1, actions.unsqueeze(-1)).squeeze(-1)
    # old log-probs that put ratios well inside and well outside [0.8, 1.2]
    old = now + torch.linspace(-0.6, 0.6, b).expand(k, b)
    leaves = [w.clone().requires_grad_(True) for w in weights]
    logits, values = towers_forward(x, leaves)
    log_probs = torch.log_softmax(logits, -1)
    ratio = torch.exp(log_probs.gather(-1, actions.unsqueeze(-1)).squeeze(-1) - old)
    entropy = -(log_probs.exp() * log_probs).sum(-1)
    loss = (
        clipped_surrogate_loss(adv, ratio, 0.2)
        - ent_coef * entropy.mean(-1)
        + 0.5 * (returns - values).pow(2).mean(-1)
    )
    loss.sum().backward()
    assert ((ratio < 0.8) | (ratio > 1.2)).any() and ((ratio > 0.8) & (ratio < 1.2)).any()
    ours = ppo_gradients(x, actions, old, adv, returns, weights, 0.2, ent_coef, 0.5)
    for j, (mine, leaf) in enumerate(zip(ours, leaves)):
        assert mine.shape == leaf.shape
        assert torch.allclose(mine, leaf.grad, atol=1e-6, rtol=1e-5), j


def test_flat_weight_buffer_keeps_views_and_subsets_in_step(family):
    """PPO keeps its weights and Adam moments in one buffer each; training a subset of members
    updates the views the rest of the code reads and leaves the other members bit for bit."""
    pop = PPOPopulation(family, small_spec(family), [1, 2, 3])
    assert all(p.data_ptr() >= pop._flat.data_ptr() for p in pop.params)
    before = member_params(pop, 1)
    pop.learn([m(2), None, m(3)], 128)
    assert all(torch.equal(a, b) for a, b in zip(before, member_params(pop, 1)))
    assert float(pop._flat_m[0].abs().sum()) > 0 and float(pop._flat_m[1].abs().sum()) == 0
    assert pop.adam_steps.tolist() == [8.0, 0.0, 8.0]


def test_values_after_rollout_bootstraps_each_truncation_with_its_own_terminal_value():
    from utsd.students.ppo_ops import init_member_params, towers_forward, values_after_rollout

    gen = torch.Generator().manual_seed(3)
    k, e, d, steps = 3, 4, 5, 6
    weights = [
        torch.stack(ws) for ws in zip(*[init_member_params(d, [8], 3, gen) for _ in range(k)])
    ]
    last = torch.randn(k, e, d, generator=gen)
    rng = np.random.default_rng(0)
    truncations = []
    for t in (1, 4, 5):
        mask = rng.random((k, e)) < 0.4
        mask[0, 0] = t == 4  # member 0 truncates once; the others a varying number of times
        truncations.append((t, mask, rng.standard_normal((k, e, d)).astype(np.float32)))
    rewards = torch.randn(steps, k, e, generator=gen)
    expected = rewards.clone()
    with torch.no_grad():
        for t, mask, term in truncations:
            v = towers_forward(torch.as_tensor(term), weights)[1]
            expected[t][torch.as_tensor(mask)] += 0.9 * v[torch.as_tensor(mask)]
        last_v = values_after_rollout(last, truncations, weights, rewards, 0.9)
        assert torch.allclose(last_v, towers_forward(last, weights)[1], atol=1e-6)
        assert torch.allclose(rewards, expected, atol=1e-6)
        # no truncation: values only, rewards untouched
        before = rewards.clone()
        assert torch.allclose(values_after_rollout(last, [], weights, rewards, 0.9), last_v)
        assert torch.equal(rewards, before)
