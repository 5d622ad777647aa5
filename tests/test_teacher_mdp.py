import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from utsd.errors import UTSDError
from utsd.students import make_student, parse_spec
from utsd.teacher_mdp import TeacherMDP, TeacherMDPConfig
from utsd.validation import encode, is_competent, teacher_reward

TINY = "ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1"


def tiny_mdp(bitflip, **cfg):
    spec = parse_spec(TINY, bitflip.student_defaults)
    config = TeacherMDPConfig(**{"budget": 64, "horizon": 3, "eval_episodes": 5, **cfg})
    return TeacherMDP(
        bitflip,
        lambda s: make_student(bitflip, spec.with_seed(s)),
        bitflip.default_validation_set(),
        config,
    )


def test_teacher_mdp_passes_env_checker(bitflip):
    check_env(tiny_mdp(bitflip), skip_render_check=True)


def test_step_trains_reencodes_and_truncates_at_horizon(bitflip):
    mdp = tiny_mdp(bitflip)
    obs, info = mdp.reset(seed=0)
    k = len(bitflip.default_validation_set())
    assert obs.shape == (k,) and info["t"] == 0 and "test_score" in info
    steps = 0
    for t in range(1, 4):
        obs, reward, term, trunc, info = mdp.step(t - 1)
        assert mdp.observation_space.contains(obs)
        assert reward == pytest.approx(float(np.mean(obs)) - 1.0 - mdp.config.step_cost)
        assert info["student_steps"] > steps
        steps = info["student_steps"]
        assert [int(x[0]) for x in info["sequence"]] == list(range(1, t + 1))
        assert not term
        assert trunc == (t == 3)


def test_terminates_when_competent(bitflip):
    # validation set {m = 1}: a couple of thousand steps make the student optimal on it
    spec = parse_spec(TINY, bitflip.student_defaults)
    mdp = TeacherMDP(
        bitflip,
        lambda s: make_student(bitflip, spec.with_seed(s)),
        [np.array([1.0])],
        TeacherMDPConfig(budget=512, horizon=12, eval_episodes=10, track_test=False),
    )
    mdp.reset(seed=0)
    for _ in range(12):
        obs, reward, term, trunc, info = mdp.step(0)
        if term:
            break
    assert term and not trunc and obs[0] >= 0.95 and reward > -0.05 - mdp.config.step_cost
    assert "test_score" not in info


def test_encoding_reward_and_competence_formulas():
    enc = encode(np.array([1.2, 0.5, -0.1]))
    assert enc.tolist() == [1.0, 0.5, 0.0]
    assert teacher_reward(np.array([1.0, 0.5])) == pytest.approx(-0.25)
    assert teacher_reward(np.ones(4)) == 0.0
    assert is_competent(np.array([0.96, 1.0]), 0.05)
    assert not is_competent(np.array([0.94, 1.0]), 0.05)


@pytest.mark.parametrize(
    "cfg, needle",
    [({"budget": -1}, "budget"), ({"horizon": 0}, "horizon"), ({"epsilon": 1.5}, "epsilon")],
)
def test_bad_config_rejected(cfg, needle):
    with pytest.raises(UTSDError, match=needle):
        TeacherMDPConfig(**{"budget": 10, "horizon": 2, **cfg})


def test_unknown_config_key_rejected():
    with pytest.raises(UTSDError, match="budgett"):
        TeacherMDPConfig.from_dict({"budget": 3, "horizon": 2, "budgett": 3})


def test_budget_and_horizon_come_from_the_domain(bitflip):
    with pytest.raises(UTSDError, match="budget and horizon not set"):
        TeacherMDPConfig.from_dict({"epsilon": 0.1})
    cfg = TeacherMDPConfig.for_family(bitflip, {"horizon": 5})
    assert (cfg.budget, cfg.horizon, cfg.epsilon) == (5000, 5, 0.05)


def test_bad_action_rejected(bitflip):
    mdp = tiny_mdp(bitflip)
    mdp.reset(seed=0)
    with pytest.raises(UTSDError):
        mdp.step(12)


def test_step_cost_charges_every_environment(bitflip):
    assert teacher_reward(np.ones(3), step_cost=0.2) == pytest.approx(-0.2)
    mdp = tiny_mdp(bitflip, step_cost=0.5)
    obs, _ = mdp.reset(seed=0)
    obs, reward, *_ = mdp.step(0)
    assert reward == pytest.approx(float(np.mean(obs)) - 1.5)
    with pytest.raises(UTSDError, match="step_cost"):
        TeacherMDPConfig(budget=10, horizon=2, step_cost=-1.0)


class SplitStudent:
    """A stub student scored 1 on the θ in ``good`` and 0 elsewhere (it never learns)."""

    def __init__(self, good):
        self.good = {int(g) for g in good}
        self.steps_trained = 0

    def learn(self, theta, steps):
        self.steps_trained += steps
        return steps

    def evaluate(self, thetas, episodes, seed):
        return np.array([1.0 if int(t[0]) in self.good else 0.0 for t in thetas])


@pytest.mark.parametrize("competent_on", ["validation", "test"])
def test_termination_reads_the_validation_scores_never_the_test_scores(bitflip, competent_on):
    validation = [np.array([1.0]), np.array([2.0])]
    test = [np.array([11.0]), np.array([12.0])]
    good = (1, 2) if competent_on == "validation" else (11, 12)
    mdp = TeacherMDP(
        bitflip,
        lambda s: SplitStudent(good),
        validation,
        TeacherMDPConfig(budget=8, horizon=4, eval_episodes=1),
        test_set=test,
    )
    mdp.reset(seed=0)
    for _ in range(4):
        obs, reward, term, trunc, info = mdp.step(0)
        if term or trunc:
            break
    t = info["t"]
    if competent_on == "validation":  # competent on validation, hopeless on the test set
        assert term and t == 1 and info["test_score"] == 0.0
    else:  # perfect on the test set, never competent on validation: runs to H
        assert not term and trunc and t == 4 and info["test_score"] == 1.0
        assert reward == pytest.approx(-1.0 - mdp.config.step_cost)


def test_track_test_final_measures_the_test_set_only_where_the_episode_ends(bitflip):
    """``track_test="final"``: no test scores before the last state, the states of a run that
    never measures the test set, and the final test score of a test-only rollout on the same
    fixed episodes."""
    never, final = tiny_mdp(bitflip, track_test=False), tiny_mdp(bitflip, track_test="final")
    never.reset(seed=0)
    _, info_f = final.reset(seed=0)
    assert "test_score" not in info_f
    for t in range(1, 4):
        obs_n, rew_n, term_n, trunc_n, _ = never.step(t - 1)
        obs_f, rew_f, term_f, trunc_f, info_f = final.step(t - 1)
        assert np.array_equal(obs_n, obs_f) and rew_n == rew_f
        assert (term_n, trunc_n) == (term_f, trunc_f)
        assert ("test_score" in info_f) == (term_f or trunc_f)
    assert trunc_f
    cfg = final.config
    alone = final.student.evaluate(final.test_set, cfg.eval_episodes, cfg.eval_seed)
    assert np.array_equal(info_f["test_scores"], alone)
    assert info_f["test_score"] == pytest.approx(float(np.mean(alone)))


@pytest.mark.parametrize("value", ["always", 1, None])
def test_track_test_takes_true_final_or_false(value):
    with pytest.raises(UTSDError, match="track_test"):
        TeacherMDPConfig(budget=10, horizon=2, track_test=value)
