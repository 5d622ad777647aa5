"""Population envs: Bit-Flipping's one-core population steps exactly like one vectorized env
per member (the generic default), including member subsets, θ changes and auto-resets."""

from __future__ import annotations

import numpy as np

from utsd.domains import make_family
from utsd.domains.bitflip_vec import BitFlipPopulationVec
from utsd.domains.population_vec import PopulationVecEnv


def test_bitflip_population_vec_matches_one_vec_env_per_member():
    family = make_family("bitflip", n_bits=6)
    groups = [([np.array([m]) for m in (1, 3, 6)], seed) for seed in (11, 12, 13, 14)]
    fast = family.make_population_vec(groups)
    slow = PopulationVecEnv(family, groups)
    assert isinstance(fast, BitFlipPopulationVec)
    assert np.array_equal(fast.reset(), slow.reset())
    rng = np.random.default_rng(0)
    ended = truncated = 0
    for t in range(200):
        members = np.array([0, 1, 2, 3]) if t % 3 else np.array([1, 3])
        if t == 50:
            thetas = [np.array([2.0])] * 3
            assert np.array_equal(fast.set_thetas(2, thetas), slow.set_thetas(2, thetas))
        actions = rng.integers(0, 6, (len(members), 3))
        a, b = fast.step(members, actions), slow.step(members, actions)
        for name in ("obs", "rewards", "dones", "truncated", "terminal_obs"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), (t, name)
        assert a.obs.shape == (len(members), 3, 18) and a.obs.dtype == np.float32
        ended += int(a.dones.sum())
        truncated += int(a.truncated.sum())
    assert ended > 50 and 0 < truncated < ended  # both kinds of episode end were exercised


def test_population_steps_return_fresh_float32_arrays():
    """A PPO rollout keeps every step's arrays and stacks them afterwards, so a later step must
    never write into an earlier step's arrays."""
    family = make_family("bitflip", n_bits=6)
    groups = [([np.array([m]) for m in (2, 6)], seed) for seed in (3, 4)]
    for env in (family.make_population_vec(groups), PopulationVecEnv(family, groups)):
        env.reset()
        rng = np.random.default_rng(1)
        members = np.array([0, 1])
        kept = []
        for _ in range(30):
            res = env.step(members, rng.integers(0, 6, (2, 2)))
            for name in ("obs", "rewards", "dones"):
                assert getattr(res, name).dtype == np.float32, name
            kept.append(
                (
                    res,
                    {
                        n: getattr(res, n).copy()
                        for n in ("obs", "rewards", "dones", "truncated", "terminal_obs")
                    },
                )
            )
        for res, copies in kept:
            for name, value in copies.items():
                assert np.array_equal(getattr(res, name), value), (type(env).__name__, name)
