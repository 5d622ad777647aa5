"""The same teacher, seed and student settings give the same sequence and the same scores
through ``utsd run``'s path, the SB3 callback and the wrapper driven by a loop of one's own
(Bit-Flipping: human, dr and a trained meta-teacher's policy-only checkpoint)."""

from __future__ import annotations

import pytest
from integration_support import MDP, META, STUDENT, sb3_model

from utsd.domains import make_family
from utsd.experiments.run import RunConfig, execute_run
from utsd.integrations.sb3 import TeacherCallback, TeacherSB3VecEnv

SEED = 1
KEYS = ("sequence", "validation_scores", "test_scores", "rewards", "terminated")


def teacher_args(teacher: str):
    """(the teacher as utsd run takes it, as the integrations take it, its options)."""
    if teacher == "meta":
        if not META.is_dir():
            pytest.skip("the meta-teacher checkpoint of results/ is not in this checkout")
        return {"teacher_checkpoint": str(META)}, str(META), None
    if teacher == "human":
        return {}, "human", {"sequence": [1, 2, 3]}
    return {}, teacher, None


@pytest.mark.parametrize("teacher", ["human", "dr", "meta"])
def test_run_callback_and_wrapper_agree(tmp_path, teacher):
    run_kwargs, ref, options = teacher_args(teacher)
    config = RunConfig(
        domain="bitflip",
        teacher=teacher,
        student=STUDENT,
        seed=SEED,
        mdp=dict(MDP),
        teacher_options=options or {},
        **run_kwargs,
    )
    by_run = execute_run(config, str(tmp_path / "run"), progress=False)
    family = make_family("bitflip")

    # the callback: one model.learn, the teacher switches θ between rollouts
    env = TeacherSB3VecEnv(family, 2, seed=SEED)
    model = sb3_model(env, family)
    callback = TeacherCallback(ref, family, mdp=MDP, teacher_options=options)
    model.learn(10**6, callback=callback)
    by_callback = callback.summary()
    assert callback.done and model.num_timesteps <= MDP["horizon"] * MDP["budget"] + 2

    # the wrapper in a loop of one's own: learn B, validate, until done
    env = TeacherSB3VecEnv(family, 2, seed=SEED, teacher=ref, mdp=MDP, teacher_options=options)
    model = sb3_model(env, family)
    env.attach(model)
    env.start()
    while not env.done:
        model.learn(env.budget, reset_num_timesteps=False)
        env.validate()
    by_wrapper = env.summary()

    assert by_run["sequence_length"] >= 1
    for key in KEYS:
        assert by_callback[key] == by_run[key], key
        assert by_wrapper[key] == by_run[key], key
    assert by_callback["initial_validation_score"] == pytest.approx(
        by_run["initial_validation_score"]
    )
    if teacher == "human":
        assert by_run["sequence"] == [1, 2, 3]
