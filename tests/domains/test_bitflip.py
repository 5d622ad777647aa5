import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from conftest import perfect_policy, random_policy
from utsd.domains import BitFlipEnv, BitFlipFamily, bitflip_score
from utsd.errors import UTSDError


def test_single_env_passes_env_checker(bitflip):
    check_env(bitflip.make_env(np.array([5.0])), skip_render_check=True)


def test_flip_changes_exactly_one_bit_and_free_bits(bitflip):
    env = BitFlipEnv(12, m=4)
    obs, _ = env.reset(seed=3)
    for a in [0, 7, 11, 3]:
        new, *_ = env.step(a)
        changed = np.flatnonzero(new[:12] != obs[:12])
        assert changed.tolist() == [a]
        assert np.array_equal(new[12:24], obs[12:24])  # target never moves
        obs = new
    rng_env = BitFlipEnv(12, m=4)
    for s in range(50):
        o, _ = rng_env.reset(seed=s)
        diff = np.flatnonzero(o[:12] != o[12:24])
        assert 1 <= diff.size and diff.max() < 4  # only free bits may differ
        assert np.array_equal(o[24:], (o[:12] != o[12:24]).astype(np.float32))


def test_rewards_and_termination():
    env = BitFlipEnv(12, m=12)
    obs, info = env.reset(seed=0)
    diff = np.flatnonzero(obs[24:])
    total = 0.0
    for i, bit in enumerate(diff):
        obs, r, term, trunc, info = env.step(int(bit))
        total += r
        assert trunc is False
        assert term == (i == len(diff) - 1)
        assert r == (0.0 if term else -1.0)
    assert info["is_success"] and total == -(len(diff) - 1)


def test_truncation_after_max_steps():
    env = BitFlipEnv(12, m=1)
    obs, _ = env.reset(seed=1)
    wrong = 5  # bit 5 never differs when m = 1
    for t in range(12):
        obs, r, term, trunc, _ = env.step(wrong)
        assert r == -1.0 and not term
        assert trunc == (t == 11)


def test_vector_env_equals_single_env_step_for_step(bitflip):
    theta = np.array([7.0])
    single = bitflip.make_env(theta)
    vec = bitflip.make_vec([theta], seed=11)
    vec_obs = vec.reset()
    obs, _ = single.reset(seed=11)
    assert np.array_equal(obs, vec_obs[0])
    rng = np.random.default_rng(0)
    for _ in range(40):
        a = int(rng.integers(12))
        obs, r, term, trunc, _ = single.step(a)
        vobs, vr, vdone, vinfo = vec.step(np.array([a]))
        assert vr[0] == r and vdone[0] == (term or trunc)
        if term or trunc:
            assert np.array_equal(vinfo[0]["terminal_observation"], obs)
            assert vinfo[0]["TimeLimit.truncated"] == trunc
            obs, _ = single.reset()  # both continue from the same generator state
        assert np.array_equal(obs, vobs[0])


def test_vector_env_holds_different_m_per_env(bitflip):
    vec = bitflip.make_vec([np.array([1.0]), np.array([12.0])], seed=0)
    for _ in range(20):
        obs = vec.reset()
        assert np.flatnonzero(obs[0, 24:]).max() == 0
    vec.set_thetas([np.array([3.0]), np.array([3.0])])
    assert vec.core.m.tolist() == [3, 3]


def test_score_hits_zero_and_one(bitflip):
    assert bitflip_score([3], [True], [3], 12)[0] == 1.0
    assert bitflip_score([12], [False], [3], 12)[0] == 0.0
    assert 0 < bitflip_score([5], [True], [3], 12)[0] < 1
    perfect = bitflip.score(bitflip.rollout(perfect_policy(), bitflip.test_set(), 20, 0))
    assert np.allclose(perfect, 1.0)
    rand = bitflip.score(bitflip.rollout(random_policy(), bitflip.test_set(), 50, 0))
    assert rand.mean() < 0.1 and rand[-1] < 0.05


def test_rollout_is_deterministic_for_a_seed(bitflip):
    a = bitflip.rollout(random_policy(seed=1), bitflip.test_set(), 5, seed=7)
    b = bitflip.rollout(random_policy(seed=1), bitflip.test_set(), 5, seed=7)
    assert np.array_equal(a.returns, b.returns) and np.array_equal(a.lengths, b.lengths)


def test_teacher_space_decode_encode_sample_mutate(bitflip):
    assert bitflip.teacher_action_space.n == 12
    for a in range(12):
        theta = bitflip.decode(a)
        assert theta[0] == a + 1 and bitflip.encode(theta) == a
    rng = np.random.default_rng(0)
    draws = {int(bitflip.sample(rng)[0]) for _ in range(500)}
    assert draws == set(range(1, 13))
    for m in (1, 6, 12):
        for _ in range(20):
            new = int(bitflip.mutate(np.array([m]), rng)[0])
            assert abs(new - m) == 1 and 1 <= new <= 12
    assert [int(t[0]) for t in bitflip.test_set()] == list(range(1, 13))
    assert [int(t[0]) for t in bitflip.human_sequence()] == list(range(1, 13))


@pytest.mark.parametrize("bad", [0, 13, 2.5, [1, 2], "x", float("nan")])
def test_bad_theta_is_rejected_with_a_clear_error(bitflip, bad):
    with pytest.raises(UTSDError, match="θ"):
        bitflip.validate(bad)


@pytest.mark.parametrize("bad", [-1, 12, 1.5, [0, 1]])
def test_bad_teacher_action_is_rejected(bitflip, bad):
    with pytest.raises(UTSDError, match="teacher action"):
        bitflip.decode(bad)


@pytest.mark.parametrize("bad", ["False", "false", 0, None])
def test_xor_features_must_be_a_bool(bad):
    # bool("False") is True: a string from a command line must not switch the block on silently
    with pytest.raises(UTSDError, match="xor_features"):
        BitFlipFamily(xor_features=bad)


def test_without_xor_features_the_observation_is_current_and_target():
    family = BitFlipFamily(xor_features=False)
    assert family.make_env((3,)).observation_space.shape == (24,)
