"""TeacherCallback: SB3 algorithms taught by a utsd teacher through TeacherSB3VecEnv, on a
family of the user's own; bad use is one line."""

from __future__ import annotations

import pytest
from integration_support import reach_family, sb3_model
from stable_baselines3 import A2C, PPO
from stable_baselines3.common.env_util import make_vec_env

from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.integrations.sb3 import TeacherCallback, TeacherSB3VecEnv

REACH_PPO = "ppo:net=16,n_envs=2,n_steps=32,batch_size=32,n_epochs=1"


def test_sb3_ppo_on_the_own_family_learns_the_teachers_sequence():
    family = reach_family()
    env = TeacherSB3VecEnv(family, 2, seed=0)
    model = sb3_model(env, family, REACH_PPO)
    callback = TeacherCallback("dr", family)
    model.learn(env.max_timesteps * 10, callback=callback)
    summary = callback.summary()
    cfg = family.defaults().mdp
    assert callback.done and 1 <= summary["sequence_length"] <= cfg["horizon"]
    # learning stopped with the sequence, one step after its last validation at most
    assert model.num_timesteps <= summary["sequence_length"] * cfg["budget"] + 2
    for theta in summary["sequence"]:
        assert family.validate(theta).shape == (2,)
    assert all(0.0 <= v <= 1.0 for v in summary["validation_scores"])


def test_the_teacher_can_come_with_the_env_and_a2c_learns_too():
    family = make_family("bitflip")
    mdp = {"budget": 80, "horizon": 2, "eval_episodes": 4}
    env = TeacherSB3VecEnv(family, 2, seed=0, teacher="human", mdp=mdp)
    model = A2C("MlpPolicy", env, n_steps=8, seed=env.student_seed, device="cpu")
    callback = TeacherCallback()
    model.learn(10_000, callback=callback)
    assert callback.summary()["sequence"] == [1, 2]


def test_learning_on_resumes_a_sequence_cut_short():
    family = make_family("bitflip")
    mdp = {"budget": 64, "horizon": 3, "eval_episodes": 4}
    env = TeacherSB3VecEnv(family, 2, seed=0, teacher="dr", mdp=mdp)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, device="cpu")
    callback = TeacherCallback()
    model.learn(64, callback=callback)  # the first environment only
    assert len(callback.loop.rows) == 1 and not callback.done
    model.learn(10_000, callback=callback, reset_num_timesteps=False)
    assert callback.done and callback.summary()["sequence_length"] == 3


def one_line(err) -> str:
    text = str(err.value)
    assert text and "\n" not in text
    return text


def test_a_callback_on_a_model_whose_env_is_not_the_teachers_is_one_line():
    cartpole = make_vec_env("CartPole-v1", n_envs=1)
    model = PPO("MlpPolicy", cartpole, n_steps=32, batch_size=32, device="cpu")
    with pytest.raises(UTSDError, match="not a teacher's env.*TeacherSB3VecEnv") as err:
        model.learn(64, callback=TeacherCallback("dr", "bitflip"))
    one_line(err)


def test_a_callback_for_another_family_or_a_second_teacher_is_one_line():
    env = TeacherSB3VecEnv("bitflip", 2, teacher="dr")
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, device="cpu")
    with pytest.raises(UTSDError, match="'reach'") as err:
        model.learn(64, callback=TeacherCallback("dr", reach_family()))
    one_line(err)
    with pytest.raises(UTSDError, match="own teacher") as err:
        model.learn(64, callback=TeacherCallback("human", "bitflip"))
    one_line(err)


def test_stepping_before_the_teacher_chose_is_one_line():
    env = TeacherSB3VecEnv("bitflip", 2)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, device="cpu")
    with pytest.raises(UTSDError, match="no teacher") as err:
        model.learn(64)
    one_line(err)
