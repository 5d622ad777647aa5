"""The gymnasium envs of utsd.integrations: the teacher's θ, the step count, the validation
pass every B steps, the end at H or at competence, a user's make_env, and one clear line for
bad use."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from integration_support import META, own_family_module, reach_family

from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.integrations import TeacherEnv, TeacherVecEnv

MDP = {"budget": 40, "horizon": 3, "eval_episodes": 4}
N_BITS = 12


def random_policy(n_actions: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return lambda obs: rng.integers(0, n_actions, size=len(obs))


def perfect_bitflip(obs: np.ndarray) -> np.ndarray:
    """Flip the first bit where current and target differ (obs = current ‖ target ‖ xor)."""
    return np.argmax(obs[:, 2 * N_BITS : 3 * N_BITS], axis=1)


def one_line(exc: pytest.ExceptionInfo) -> str:
    text = str(exc.value)
    assert "\n" not in text and text
    return text


def test_vec_env_counts_steps_validates_every_b_and_ends_at_h():
    envs = TeacherVecEnv("dr", "bitflip", n_envs=4, seed=3, policy=random_policy(12), mdp=MDP)
    assert isinstance(envs, gym.vector.VectorEnv) and envs.observation_space.shape[0] == 4
    obs, _ = envs.reset()
    assert obs.shape == (4, *envs.single_observation_space.shape) and envs.theta is not None
    thetas, steps = [envs.theta], 0
    while not envs.done:
        obs, reward, term, trunc, info = envs.step(np.zeros(4, dtype=int))
        steps += 4
        assert reward.shape == term.shape == trunc.shape == (4,)
        if envs.validation_due:
            assert info["validation_due"] and steps % MDP["budget"] == 0
            obs = envs.validate()
            assert obs.shape[0] == 4
            if not envs.done:
                thetas.append(envs.theta)
    summary = envs.summary()
    assert summary["sequence"] == thetas and summary["sequence_length"] == MDP["horizon"]
    assert summary["student_steps"] == steps == MDP["horizon"] * MDP["budget"]
    assert all(1 <= m <= 12 for m in thetas)
    assert len(summary["test_scores"]) == 3  # track_test: the test set in the same rollout
    with pytest.raises(UTSDError, match="over") as err:
        envs.step(np.zeros(4, dtype=int))
    one_line(err)


def test_a_competent_student_ends_the_sequence_at_the_first_validation():
    envs = TeacherVecEnv("human", "bitflip", n_envs=2, policy=perfect_bitflip, mdp=MDP)
    envs.reset()  # as in utsd run, the teacher sets one θ even for a competent student
    while not envs.validation_due:
        envs.step(np.zeros(2, dtype=int))
    envs.validate()
    assert envs.done and envs.session.terminated and envs.summary()["sequence"] == [1]


def test_the_human_sequence_and_the_single_env_truncate_at_b():
    env = TeacherEnv(
        "human",
        "bitflip",
        seed=0,
        policy=random_policy(12),
        mdp=MDP,
        teacher_options={"sequence": [2, 4, 6]},
    )
    seen, steps = [], 0
    while not env.done:
        obs, _ = env.reset()
        seen.append(env.theta)
        truncated = terminated = False
        while not (terminated or truncated):
            obs, _, terminated, truncated, info = env.step(env.action_space.sample())
            steps += 1
        if info.get("validation_due"):
            assert steps % MDP["budget"] == 0
            env.validate()
    assert env.summary()["sequence"] == [2, 4, 6] and env.session.truncated
    assert sorted(set(seen)) == [2, 4, 6]


def test_a_users_make_env_and_a_policy_of_one_observation():
    family = reach_family()
    made = []

    def make_env(theta):
        made.append(theta)
        goal, step = theta
        return own_family_module().ReachEnv(goal, step)

    envs = TeacherVecEnv(
        "dr",
        family,
        n_envs=2,
        make_env=make_env,
        policy=lambda obs: 2,  # always right: one observation, one action
        batched=False,
        mdp={"budget": 16, "horizon": 2, "eval_episodes": 2},
    )
    envs.reset()
    while not envs.done:
        envs.step(np.full(2, 2))
        if envs.validation_due:
            envs.validate()
    summary = envs.summary()
    # always right reaches every goal: competent after the first environment
    assert summary["sequence_length"] == 1 and summary["terminated"]
    assert summary["validation_scores"] == [1.0]
    assert all(isinstance(t, list) and len(t) == 2 for t in made)  # θ as JSON values
    assert [3.0, 1.5] in made  # the validation rollout ran in the user's envs too


def test_a_policy_with_the_wrong_action_shape_is_one_line():
    envs = TeacherVecEnv("dr", "bitflip", n_envs=2, policy=lambda obs: np.zeros((len(obs), 2)))
    with pytest.raises(UTSDError, match=r"shape \(\d+, 2\).*Discrete\(12\) needs shape") as err:
        envs.reset()
    one_line(err)


def test_a_policy_that_returns_actions_and_state_is_told_how_to_fix_it():
    envs = TeacherVecEnv("dr", "bitflip", n_envs=2, policy=lambda obs: (np.zeros(len(obs)), None))
    with pytest.raises(UTSDError, match=r"model.predict\(obs, deterministic=True\)\[0\]") as err:
        envs.reset()
    one_line(err)


def test_actions_outside_the_action_space_are_one_line():
    envs = TeacherVecEnv("dr", "bitflip", n_envs=2, policy=lambda obs: np.full(len(obs), 99))
    with pytest.raises(UTSDError, match="not all in") as err:
        envs.reset()
    one_line(err)


def test_a_checkpoint_of_another_domain_is_one_line():
    if not META.is_dir():
        pytest.skip("the meta-teacher checkpoint of results/ is not in this checkout")
    with pytest.raises(UTSDError, match="'bitflip'.*'reach'") as err:
        TeacherVecEnv(str(META), reach_family(), n_envs=1)
    one_line(err)
    with pytest.raises(UTSDError, match="for domain 'bitflip', the family is 'minigrid'") as err:
        TeacherEnv(str(META), make_family("minigrid"))
    one_line(err)


def test_no_policy_is_one_line():
    envs = TeacherVecEnv("dr", "bitflip", n_envs=2)
    with pytest.raises(UTSDError, match="no policy") as err:
        envs.reset()
    one_line(err)
