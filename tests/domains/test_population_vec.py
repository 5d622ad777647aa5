"""Population envs: Bit-Flipping's one-core population steps exactly like one vectorized env
per member (the generic default), including member subsets, θ changes and auto-resets; and the
default steps each member's DummyVecEnv exactly as the SB3 VecEnv API would."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from utsd.domains import make_family
from utsd.domains.bitflip_vec import BitFlipPopulationVec
from utsd.domains.lunar import LunarFamily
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


class _Countdown(gym.Env):
    """Terminates at a random step or is truncated at 6: both episode ends, quickly."""

    observation_space = spaces.Box(0.0, 10.0, (2,), dtype=np.float32)
    action_space = spaces.Discrete(3)

    def __init__(self, theta):
        self.p = float(np.asarray(theta).reshape(-1)[0])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([0.0, self.p], dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        term = bool(self.np_random.random() < self.p * (int(action) + 1) / 3)
        obs = np.array([self.t, self.np_random.random()], dtype=np.float32)
        return obs, float(action) - 1.0, term, not term and self.t >= 6, {}


class _CountdownFamily(LunarFamily):
    """Lunar-Lander's θ handling with the countdown env: a family of the default DummyVecEnv."""

    observation_space = _Countdown.observation_space
    action_space = _Countdown.action_space

    def make_env(self, theta):
        return _Countdown(theta[1] / 10)  # termination chance per step 0.1 or 0.3


def _reference_step(vecs, members, actions):
    """The population step through the SB3 VecEnv API (step_async, step_wait, info dicts)."""
    rows = []
    for j, i in enumerate(members):
        vecs[i].step_async(actions[j])
        obs, rewards, dones, infos = vecs[i].step_wait()
        terminal = obs.copy()
        for env in np.flatnonzero(dones):
            terminal[env] = infos[env]["terminal_observation"]
        trunc = [
            bool(info.get("TimeLimit.truncated", False)) and d for info, d in zip(infos, dones)
        ]
        rows.append((obs, rewards, dones.astype(np.float32), np.array(trunc), terminal))
    return [np.stack(x) for x in zip(*rows)]


@pytest.mark.parametrize("domain", ["countdown", "lunar", "lunar-continuous"])
def test_a_dummy_vec_population_steps_like_the_sb3_vec_env_api(domain):
    """The default population env steps each member's DummyVecEnv directly (no info dicts);
    it must give what the SB3 API gives for the same envs, seeds and actions."""
    if domain == "countdown":
        family = _CountdownFamily()
        thetas, steps = [np.array([10.0, 1.0]), np.array([10.0, 3.0])], 300
    else:
        family = make_family("lunar", continuous=domain == "lunar-continuous")
        thetas, steps = [np.array([10.0, 1.0]), np.array([18.0, 6.0])], 400
    groups = [(thetas, seed) for seed in (5, 6, 7)]
    fast, slow = PopulationVecEnv(family, groups), PopulationVecEnv(family, groups)
    assert np.array_equal(fast.reset(), slow.reset())
    rng = np.random.default_rng(0)
    ended = truncated = 0
    for t in range(steps):
        members = np.array([0, 1, 2]) if t % 4 else np.array([2, 0])
        if family.continuous:
            actions = rng.uniform(-1, 1, (len(members), 2, 2)).astype(np.float32)
        else:
            actions = rng.integers(0, family.action_space.n, (len(members), 2))
        got = fast.step(members, actions)
        want = _reference_step(slow.vecs, members, actions)
        for name, value in zip(("obs", "rewards", "dones", "truncated", "terminal_obs"), want):
            assert np.array_equal(getattr(got, name), value.astype(getattr(got, name).dtype)), (
                t,
                name,
            )
        ended += int(got.dones.sum())
        truncated += int(got.truncated.sum())
    assert ended > 3
    if domain == "countdown":
        assert 0 < truncated < ended  # both kinds of episode end were exercised
