"""Lunar-Lander: per-instance engine powers, θ validation, success from the env, the test set,
the teacher's box head, and tiny end-to-end runs in both action modes."""

from __future__ import annotations

import gc
import json
from types import SimpleNamespace

import Box2D
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.box2d import lunar_lander as stock
from gymnasium.envs.box2d.lunar_lander import heuristic

from utsd.domains import make_family
from utsd.domains.lunar import (
    TEACHER_HIGH,
    TEACHER_LOW,
    TEST_HIGH,
    TEST_LOW,
    TEST_SEED,
    lunar_score,
    make_test_set,
    write_test_set,
)
from utsd.domains.lunar_env import ThetaLunarLander, make_lunar_env, owned_fixture_shapes
from utsd.errors import UTSDError
from utsd.runtime.memory import heap_info

FAMILY = "utsd.domains.lunar:LunarFamily"


@pytest.fixture(scope="module")
def family():
    return make_family(FAMILY)


@pytest.fixture(scope="module")
def continuous_family():
    return make_family(FAMILY, continuous=True)


def _actions(continuous: bool, n: int, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    if continuous:
        return list(rng.uniform(-1, 1, size=(n, 2)).astype(np.float32))
    return [int(a) for a in rng.integers(0, 4, size=n)]


def _trajectory(env, actions, seed: int) -> list[tuple]:
    """(obs, reward, terminated) of every step; the env is reset (seed + episode) on an end."""
    out, episode = [], 0
    env.reset(seed=seed)
    for a in actions:
        obs, reward, term, trunc, _ = env.step(a)
        out.append((obs.copy(), reward, term))
        if term or trunc:
            episode += 1
            env.reset(seed=seed + episode)
    return out


def _assert_same(a: list[tuple], b: list[tuple]) -> None:
    assert len(a) == len(b)
    for (oa, ra, ta), (ob, rb, tb) in zip(a, b):
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb and ta == tb


def _globals() -> tuple[float, float]:
    return stock.MAIN_ENGINE_POWER, stock.SIDE_ENGINE_POWER


# ----------------------------------------------------------------- per-instance powers
@pytest.mark.parametrize("continuous", [False, True])
def test_stock_theta_steps_exactly_like_the_stock_env(continuous):
    actions = _actions(continuous, 400)
    ours = _trajectory(make_lunar_env(13.0, 0.6, continuous), actions, seed=7)
    theirs = _trajectory(gym.make("LunarLander-v3", continuous=continuous), actions, seed=7)
    _assert_same(ours, theirs)
    assert any(t for _, _, t in ours)  # the 400 random steps cross at least one episode end


@pytest.mark.parametrize("continuous", [False, True])
def test_envs_of_different_theta_stepped_alternately_behave_as_if_alone(continuous):
    before = _globals()
    actions = _actions(continuous, 300, seed=1)
    thetas = [(18.0, 5.0), (10.0, 1.5)]
    alone = [_trajectory(make_lunar_env(*t, continuous), actions, seed=3) for t in thetas]
    alone_stock = _trajectory(gym.make("LunarLander-v3", continuous=continuous), actions, seed=3)
    assert _globals() == before
    # The powers matter: the same actions from the same start give different trajectories.
    assert not np.array_equal(alone[0][40][0], alone[1][40][0])

    envs = [make_lunar_env(*t, continuous) for t in thetas]
    envs.append(gym.make("LunarLander-v3", continuous=continuous))
    together: list[list[tuple]] = [[], [], []]
    episodes = [0, 0, 0]
    for env in envs:
        env.reset(seed=3)
    for a in actions:
        for k, env in enumerate(envs):  # one step of each env in turn
            obs, reward, term, trunc, _ = env.step(a)
            together[k].append((obs.copy(), reward, term))
            if term or trunc:
                episodes[k] += 1
                env.reset(seed=3 + episodes[k])
    _assert_same(together[0], alone[0])
    _assert_same(together[1], alone[1])
    _assert_same(together[2], alone_stock)
    assert _globals() == before == (13.0, 0.6)


def test_module_globals_are_restored_even_when_a_step_fails():
    env = ThetaLunarLander(20.0, 7.0)
    env.reset(seed=0)
    with pytest.raises(AssertionError):
        env.step(9)  # not one of the four discrete actions: the stock step asserts
    assert _globals() == (13.0, 0.6)
    assert Box2D.b2FixtureDef.__dict__["shape"] is STOCK_SHAPE_PROPERTY


# ----------------------------------------------------------------- pybox2d's shape leak
STOCK_SHAPE_PROPERTY = Box2D.b2FixtureDef.__dict__["shape"]


def test_owned_fixture_shapes_keeps_the_shape_owned_by_its_definition():
    box = Box2D.b2PolygonShape(box=(1.0, 2.0))
    stock_def = Box2D.b2FixtureDef(shape=box)
    assert not box.thisown  # pybox2d as shipped: disowned, and nothing frees it
    with owned_fixture_shapes():
        shape = Box2D.b2PolygonShape(box=(1.0, 2.0))
        fixture_def = Box2D.b2FixtureDef(shape=shape, density=2.0)
        assert shape.thisown and fixture_def.shape.this == shape.this
        del shape
        gc.collect()
        # the definition keeps its shape alive: Box2D copies it into the fixture
        world = Box2D.b2World()
        body = world.CreateDynamicBody(fixtures=fixture_def)
        assert len(body.fixtures[0].shape.vertices) == 4
        assert body.fixtures[0].density == 2.0
    assert Box2D.b2FixtureDef.__dict__["shape"] is STOCK_SHAPE_PROPERTY
    del stock_def


def _heap_in_use() -> int:
    info = heap_info()
    if info is None:
        pytest.skip("needs glibc's mallinfo2")
    return info["in_use"]


@pytest.mark.parametrize("continuous", [False, True])
def test_resets_do_not_leak_fixture_shapes(continuous):
    env = make_lunar_env(13.0, 0.6, continuous)
    env.reset(seed=0)
    for _ in range(200):
        env.reset()
    before = _heap_in_use()
    for _ in range(3000):
        env.reset()
    per_reset = (_heap_in_use() - before) / 3000
    assert per_reset < 100, f"{per_reset:.0f} bytes per reset (pybox2d leaks about 1,600)"


def test_closing_frees_the_box2d_world_without_waiting_for_the_cyclic_collector(family):
    env = make_lunar_env(15.0, 3.0)
    env.reset(seed=0)
    env.close()
    assert env.unwrapped.world is None
    env.close()  # twice is fine
    rng = np.random.default_rng(0)
    thetas = family.default_validation_set()

    def rollout(seed: int) -> None:
        family.rollout(lambda obs: rng.integers(0, 4, size=len(obs)), thetas, 10, seed=seed)

    gc.collect()
    gc.disable()  # the env <-> contact-listener cycles would otherwise be collected at random
    try:
        rollout(0)
        before = _heap_in_use()
        for seed in range(1, 4):
            rollout(seed)
        grown = _heap_in_use() - before
    finally:
        gc.enable()
    # 180 envs left to the cyclic collector hold about 200 KB each, 36 MB in all
    assert grown < 2 * 2**20, f"{grown / 2**20:.1f} MiB kept by three rollouts of 60 envs"


# ----------------------------------------------------------------- θ
def test_theta_is_validated_with_clear_errors(family):
    for bad, needle in (
        ([13.0], "wrong shape"),
        ([[13.0, 1.0]], "wrong shape"),
        ([np.nan, 1.0], "not finite"),
        (["x", 1.0], "not numeric"),
        ([9.0, 1.0], "outside the range"),
        ([13.0, 7.0], "outside the range"),
    ):
        with pytest.raises(UTSDError, match=needle):
            family.validate(bad)
    assert family.validate([9.0, 7.5], bounds="any").tolist() == [9.0, 7.5]
    for bad in ([7.9, 1.0], [13.0, -0.1], [22.5, 1.0]):
        with pytest.raises(UTSDError, match="outside the range"):
            family.make_env(bad)
    for bad, needle in (([1.0], "two numbers"), ([np.inf, 2.0], "not finite"), ("abc", "numeric")):
        with pytest.raises(UTSDError, match=needle):
            family.decode(bad)


def test_teacher_space_decode_encode_mutate(family):
    space = family.teacher_action_space
    assert isinstance(space, gym.spaces.Box) and space.dtype == np.float32
    np.testing.assert_array_equal(space.low, TEACHER_LOW)
    np.testing.assert_array_equal(space.high, TEACHER_HIGH)
    assert family.decode(np.array([30.0, -5.0])).tolist() == [18.0, 1.0]  # clipped
    theta = family.decode(np.array([12.5, 3.25], np.float32))
    enc = family.encode(theta)
    assert enc.dtype == np.float32 and space.contains(enc)
    np.testing.assert_allclose(family.decode(enc), theta)
    rng = np.random.default_rng(0)
    steps = []
    for _ in range(200):
        new = family.mutate(np.array([18.0, 1.0]), rng)
        family.validate(new)  # stays inside the teacher range at its corner
        steps.append(np.abs(new - [18.0, 1.0]))
    assert 0.0 < np.mean(steps) < 0.5  # a small step
    for theta in [family.sample(rng) for _ in range(20)] + family.human_sequence():
        family.validate(theta)
    assert len(family.human_sequence()) == 12
    assert len(family.default_validation_set()) == 6


def test_test_set_is_the_seeded_draw_saved_in_the_config_folder(family, tmp_path):
    thetas = family.test_set()
    assert len(thetas) == 20
    expected = make_test_set(TEST_SEED)
    np.testing.assert_array_equal(np.array(thetas), np.array(expected))
    saved = json.loads((family.defaults().config_dir / "test_set.json").read_text())
    assert saved["seed"] == TEST_SEED
    np.testing.assert_array_equal(np.array(saved["thetas"]), np.array(expected))
    arr = np.array(thetas)
    assert np.all(arr >= TEST_LOW) and np.all(arr <= TEST_HIGH)
    outside = np.any((arr < TEACHER_LOW) | (arr > TEACHER_HIGH), axis=1)
    assert outside.sum() >= 5  # out of distribution on purpose
    low, high = family.accepted_bounds()
    assert np.all(low <= TEST_LOW) and np.all(high >= TEST_HIGH)
    rewritten = json.loads(write_test_set(tmp_path / "t.json").read_text())
    assert rewritten == saved


# ----------------------------------------------------------------- success and score
def _heuristic_policy(continuous: bool):
    env = SimpleNamespace(unwrapped=SimpleNamespace(continuous=continuous))
    return lambda obs: np.array([heuristic(env, o) for o in obs])


def test_a_crash_is_a_failure_and_a_landing_a_success(family):
    thetas = [np.array([14.0, 3.5]), np.array([18.0, 1.0])]
    crash = family.rollout(lambda obs: np.zeros(len(obs), dtype=int), thetas, 3, seed=0)
    assert crash.extras["crashed"].all() and not crash.successes.any()
    assert crash.lengths.max() < 200  # free fall from the start height ends in a crash
    landing = family.rollout(_heuristic_policy(False), thetas, 3, seed=0)
    assert landing.successes.all() and landing.extras["landed"].all()
    assert not landing.extras["crashed"].any()
    assert np.all(family.score(landing) > 0.95) and np.all(family.score(crash) == 0.0)
    behaviour = family.behavior(crash)
    assert behaviour.shape == (2, len(family.measure_names)) == (2, 3)
    assert np.all((behaviour >= 0) & (behaviour <= 1))
    assert behaviour[:, 1].tolist() == [0.0, 0.0]  # no main-engine firings
    assert np.all(family.behavior(landing)[:, 1] > 0.1)


def test_continuous_mode_lands_and_keeps_its_own_population(continuous_family, family):
    assert isinstance(continuous_family.action_space, gym.spaces.Box)
    landing = continuous_family.rollout(_heuristic_policy(True), [np.array([16.0, 3.0])], 2, 1)
    assert landing.successes.all()
    from utsd.students.population import load_population

    algos = {m.algo for m in load_population(continuous_family, "train").members}
    assert "sac" in algos and "dqn" not in algos
    assert {m.algo for m in load_population(family, "train").members} >= {"ppo", "dqn"}
    assert load_population(continuous_family, "heldout").members[0].algo == "td3"
    with pytest.raises(UTSDError, match="continuous"):
        make_family(FAMILY, continuous="yes")


def test_score_is_clipped_return_between_random_and_solved():
    np.testing.assert_allclose(lunar_score([-3700.0, -200.0, 0.0, 200.0, 280.0]), [0, 0, 0.5, 1, 1])
    crashed = np.array([False, False, True, False, True])
    np.testing.assert_allclose(
        lunar_score([-3700.0, -200.0, 0.0, 200.0, 280.0], crashed), [0, 0, 0, 1, 0]
    )


def test_success_is_never_read_from_termination_alone():
    env = ThetaLunarLander(13.0, 0.6)
    env.reset(seed=0)
    while True:
        _, _, term, _, info = env.step(0)
        if term:
            break
    assert info["crashed"] and not info["landed"] and info["is_success"] is False


# ----------------------------------------------------------------- teacher and runs
def test_meta_teacher_box_head_acts_inside_the_teacher_range(family):
    from utsd.teachers import make_teacher

    rng = np.random.default_rng(0)
    for training in (True, False):
        teacher = make_teacher("meta", family, eval_latent="mean", hidden=[32], seed=1)
        teacher.build(6)
        teacher.training = training
        for _ in range(10):
            action = teacher.act(rng.uniform(0, 1, 6).astype(np.float32), {})
            theta = family.decode(action)
            assert np.all(theta >= TEACHER_LOW) and np.all(theta <= TEACHER_HIGH)
            assert family.teacher_action_space.contains(np.asarray(action, np.float32))


@pytest.mark.parametrize(
    "student, options",
    [
        ("ppo", {}),
        ("ppo", {"continuous": True}),
        # SAC takes one gradient step per env step (~2 minutes here even this small): slow suite.
        pytest.param(
            "sac:net=32x32,batch_size=64,learning_starts=1536,buffer_size=4096",
            {"continuous": True},
            marks=pytest.mark.slow,
        ),
    ],
)
def test_tiny_end_to_end_run(tmp_path, student, options):
    """Two environments of 2,048 steps through ``execute_run``, in both action modes."""
    from utsd.experiments.run import RunConfig, execute_run

    cfg = RunConfig(
        domain=FAMILY,
        domain_options=options,
        teacher="human",
        student=student,
        mdp={"budget": 2048, "horizon": 2, "eval_episodes": 2},
    )
    summary = execute_run(cfg, str(tmp_path / "run"), progress=False)
    assert summary["sequence_length"] == 2
    assert summary["sequence"] == [[18.0, 3.5], [17.0, 3.5]]
    assert 0.0 <= summary["final_test_score"] <= 1.0


#: Small settings of the learning teachers, so each trains a round in seconds.
SMALL_TEACHER = {
    "meta": {"hidden": [32, 32], "encoder_hidden": [32], "updates_per_episode": 5},
    "single-task": {"hidden": [32, 32], "updates_per_episode": 5},
    "minimax": {"eval_episodes": 2},
    "paired": {"eval_episodes": 2},
}


def _teachers() -> list:
    """Every registered teacher but fixed-best (Lunar has no frozen sequence, below); the
    learning ones (a training round each, 30-50 s) in the slow suite."""
    from utsd.teachers import TEACHERS, is_trainable

    return [
        pytest.param(name, marks=pytest.mark.slow) if is_trainable(name) else name
        for name in TEACHERS.names()
        if name != "fixed-best"
    ]


@pytest.mark.parametrize("teacher", _teachers())
def test_every_teacher_runs_unchanged_on_lunar(tmp_path, teacher):
    """Each teacher on the 2-D box space: a learning one first trains one lockstep round of
    two batched students (PAIRED's antagonists among them) and its checkpoint then runs; every
    θ it chooses lies in the teacher range."""
    from utsd.experiments.run import RunConfig, execute_run
    from utsd.experiments.train import TrainConfig, train_teacher
    from utsd.teachers import is_trainable

    mdp = {"budget": 512, "horizon": 2, "eval_episodes": 1}
    options = SMALL_TEACHER.get(teacher, {})
    extra = {}
    if is_trainable(teacher):
        config = TrainConfig(
            domain=FAMILY,
            teacher=teacher,
            teacher_options=options,
            episodes=2,
            checkpoint_every=2,
            student_backend="batched",
            batch_students=2,
            workers=1,
            mdp=mdp,
        )
        result = train_teacher(config, tmp_path / "train", progress=False, tensorboard=False)
        assert result["episodes_done"] == 2
        rows = (tmp_path / "train" / "metrics.jsonl").read_text().splitlines()
        assert len(rows) == 2
        extra = {"teacher_checkpoint": str(tmp_path / "train")}
    cfg = RunConfig(
        domain=FAMILY,
        teacher=teacher,
        teacher_options=options,
        student="ppo:n_envs=1,n_steps=256,batch_size=64",
        mdp=mdp,
        **extra,
    )
    summary = execute_run(cfg, str(tmp_path / "run"), progress=False)
    assert 1 <= summary["sequence_length"] <= 2
    thetas = np.asarray(summary["sequence"], dtype=float)
    assert np.all(thetas >= TEACHER_LOW) and np.all(thetas <= TEACHER_HIGH)
    assert 0.0 <= summary["final_test_score"] <= 1.0


def test_fixed_best_without_a_frozen_sequence_says_how_to_find_one(family):
    from utsd.teachers import make_teacher

    with pytest.raises(UTSDError, match="no fixed_best sequence.*utsd fixed-search --domain"):
        make_teacher("fixed-best", family)
