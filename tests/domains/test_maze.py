"""The Minigrid maze domain: maze formulas, the set files, the numpy maze against the real
``minigrid`` package, the batched envs, ACCEL's edit and tiny end-to-end runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from utsd.domains import make_family
from utsd.domains.maze import MazeFamily
from utsd.domains.maze_grid import (
    MAX_STEPS,
    OBS_DIM,
    edit_maze,
    encode_view,
    goal_reward,
    is_solvable,
    longest_shortest_path,
    maze_score,
    optimal_actions,
    parse_layout,
    project_onto_set,
    shortest_path_length,
    visibility_mask,
)
from utsd.domains.maze_set import FORMAT, MazeSet
from utsd.domains.maze_vec import MazeCore, MazePopulationVec
from utsd.domains.population_vec import PopulationVecEnv
from utsd.errors import UTSDError

SNAKE = [".....", "####.", ".....", ".####", "....."]
OPEN = ["....."] * 5


@pytest.fixture(scope="module")
def family() -> MazeFamily:
    return make_family("utsd.domains.maze:MazeFamily")


def one_maze(rows, start, direction, goal) -> MazeSet:
    return MazeSet(
        parse_layout(rows)[None],
        np.array([start]),
        np.array([direction]),
        np.array([goal]),
        {},
    ).check("test maze")


# ------------------------------------------------------------------------------ formulas
def test_solvability_and_paths_of_hand_made_mazes():
    open_maze, snake = parse_layout(OPEN), parse_layout(SNAKE)
    assert shortest_path_length(open_maze, (1, 1), (5, 5)) == 8
    assert is_solvable(open_maze, (1, 1), (5, 5)) and not is_solvable(open_maze, (2, 2), (2, 2))
    # the snake's only route from the top-left corner to the bottom-right one
    assert shortest_path_length(snake, (1, 1), (5, 5)) == 16
    wall = parse_layout(["..#..", "..#..", "..#..", "..#..", "..#.."])
    assert not is_solvable(wall, (1, 1), (5, 1)) and is_solvable(wall, (1, 1), (2, 5))
    assert not is_solvable(wall, (1, 1), (3, 1))  # the goal on a wall
    length, start, goal = longest_shortest_path(np.stack([open_maze, snake, wall]))
    assert length.tolist() == [8, 16, 5]
    assert start[0].tolist() == [1, 1] and goal[0].tolist() == [5, 5]
    assert start[1].tolist() == [1, 1] and goal[1].tolist() == [5, 5]
    full = np.ones((5, 5), dtype=bool)
    full[2, 2] = False
    assert longest_shortest_path(full[None])[0].tolist() == [0]  # one free cell: no path


def test_optimal_actions_count_turns():
    open_maze = parse_layout(OPEN)
    assert optimal_actions(open_maze, (1, 1), 0, (5, 1)) == 4  # straight ahead
    assert optimal_actions(open_maze, (1, 1), 2, (5, 1)) == 6  # turn around first
    assert optimal_actions(open_maze, (1, 1), 0, (5, 5)) == 9  # 8 moves, one turn
    snake = parse_layout(SNAKE)  # 16 moves and 4 turns from facing right
    assert optimal_actions(snake, (1, 1), 0, (5, 5)) == 20


def test_reward_and_score_formulas():
    assert goal_reward(10, 50) == pytest.approx(1 - 0.9 * 10 / 50)
    returns = np.array([goal_reward(9, 50), goal_reward(12, 50), 0.0])
    s = maze_score(returns, np.array([True, True, False]), np.array([9, 9, 9]), 50)
    assert s[0] == pytest.approx(1.0) and 0.0 < s[1] < 1.0 and s[2] == 0.0
    assert s[1] == pytest.approx(goal_reward(12, 50) / goal_reward(9, 50))


# ------------------------------------------------------------------------------ the view
def test_view_encoding_of_hand_made_positions():
    # facing up at (3, 3): a wall ahead-left at (2, 2), the goal two ahead at (3, 1)
    maze = one_maze([".....", ".#...", ".....", ".....", "....."], (3, 3), 3, (3, 1))
    core = MazeCore(maze, np.array([0]))
    core.reset_idx(np.array([0]))
    obs = core.obs()[0]
    assert obs.shape == (OBS_DIM,) and obs.dtype == np.float32
    cells = obs[:27].reshape(3, 3, 3)  # [vy, vx, (empty, wall, goal)]
    expected = [["empty", "goal", "empty"], ["wall", "empty", "empty"], ["empty"] * 3]
    names = np.array(["empty", "wall", "goal"])
    assert cells.sum(axis=-1).tolist() == [[1] * 3] * 3
    assert names[cells.argmax(axis=-1)].tolist() == expected
    assert obs[27:].tolist() == [0, 0, 0, 1]  # facing up
    # facing right at (4, 3): the goal ahead-left at (5, 2), the border and beyond it ahead
    maze = one_maze(OPEN, (4, 3), 0, (5, 2))
    core = MazeCore(maze, np.array([0]))
    core.reset_idx(np.array([0]))
    cells = core.obs()[0][:27].reshape(3, 3, 3)
    assert names[cells.argmax(axis=-1)].tolist() == [
        ["wall"] * 3,
        ["goal", "empty", "empty"],
        ["empty"] * 3,
    ]
    # a row of walls right ahead hides the row behind it (see_through_walls=False): unseen
    maze = one_maze([".....", ".....", ".###.", ".....", "....."], (3, 4), 3, (3, 1))
    core = MazeCore(maze, np.array([0]))
    core.reset_idx(np.array([0]))
    cells = core.obs()[0][:27].reshape(3, 3, 3)
    assert cells[0].sum() == 0  # the goal's row is unseen
    assert cells[1, :, 1].tolist() == [1, 1, 1]


def test_visibility_follows_minigrid_process_vis():
    minigrid = pytest.importorskip("minigrid")
    from minigrid.core.grid import Grid
    from minigrid.core.world_object import Wall

    del minigrid
    rng = np.random.default_rng(0)
    for _ in range(200):
        opaque = rng.random((3, 3)) < 0.4
        opaque[2, 1] = False  # the agent's cell
        grid = Grid(3, 3)
        for vy in range(3):
            for vx in range(3):
                if opaque[vy, vx]:
                    grid.set(vx, vy, Wall())
        expected = grid.process_vis(agent_pos=(1, 2)).T
        assert np.array_equal(visibility_mask(opaque), expected)


def test_numpy_maze_and_minigrid_package_agree(family):
    pytest.importorskip("minigrid")
    rng = np.random.default_rng(1)
    indices = list(range(0, family.n_train, 9)) + [family.n_train, family.n_train + 49]
    ended = unseen = 0
    for k in indices:
        theta = np.array([float(k)])
        mine, theirs = family.make_env(theta), family.make_minigrid_env(theta)
        a, _ = mine.reset(seed=k)
        b, _ = theirs.reset(seed=k)
        assert np.array_equal(a, b), k
        for t in range(2 * MAX_STEPS):
            action = int(rng.choice(3, p=[0.25, 0.25, 0.5]))
            oa, ra, ta, ua, ia = mine.step(action)
            ob, rb, tb, ub, ib = theirs.step(action)
            assert np.array_equal(oa, ob), (k, t)
            assert ra == pytest.approx(rb, abs=1e-6) and ta == tb, (k, t)
            assert ia["is_success"] == ib["is_success"] == ta
            assert ua == (ub and not tb)  # Minigrid also truncates a goal on step T
            unseen += int((oa[:27].reshape(9, 3).sum(axis=1) == 0).any())
            if ta or ua:
                ended += 1
                mine.reset()
                theirs.reset()
    assert ended > 5 and unseen > 0  # episode ends and hidden cells were exercised


# ------------------------------------------------------------------------------ set files
def test_maze_set_json_round_trip_and_errors(tmp_path, family):
    train = MazeSet.load(family.defaults().config_dir / "maze_set.json")
    assert train.meta["kind"] == "train" and len(train) == family.n_train
    path = tmp_path / "set.json"
    train.save(path)
    again = MazeSet.load(path)
    for name in ("walls", "start", "direction", "goal"):
        assert np.array_equal(getattr(again, name), getattr(train, name)), name
    assert again.meta == train.meta
    data = json.loads(path.read_text())
    assert data["format"] == FORMAT
    assert data["measures"] == train.measures().tolist()
    with pytest.raises(UTSDError, match="does not exist"):
        MazeSet.load(tmp_path / "missing.json")
    with pytest.raises(UTSDError, match="does not exist"):
        MazeFamily(maze_set=str(tmp_path / "missing.json"))
    data["format"] = "utsd.maze_set/0"
    (tmp_path / "old.json").write_text(json.dumps(data))
    with pytest.raises(UTSDError, match="format"):
        MazeFamily(maze_set=str(tmp_path / "old.json"))
    data["format"] = FORMAT
    data["mazes"][0]["walls"] = ["#####"] * 5
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(UTSDError, match="not solvable"):
        MazeSet.load(tmp_path / "bad.json")


def test_test_mazes_are_held_out_and_span_the_training_range(family):
    train = {w.tobytes() for w in family.all_mazes.walls[: family.n_train]}
    test = family.all_mazes.walls[family.n_train :]
    assert family.n_test == 50 and not any(w.tobytes() in train for w in test)
    measures = family.all_mazes.measures()
    tr, te = measures[: family.n_train], measures[family.n_train :]
    assert te.min(axis=0).tolist() >= tr.min(axis=0).tolist()
    assert te.max(axis=0).tolist() <= tr.max(axis=0).tolist()
    assert te[:, 1].max() >= 10 and te[:, 0].max() - te[:, 0].min() >= 15


# ------------------------------------------------------------------------------ θ space
def test_theta_space(family):
    n = family.n_train
    assert family.teacher_action_space.n == n and family.integer_theta
    assert family.decode(3).tolist() == [3.0] and family.encode(np.array([3.0])) == 3
    test = family.test_set()
    assert [int(t[0]) for t in test] == list(range(n, n + 50))
    with pytest.raises(UTSDError, match="outside"):
        family.validate(test[0])  # a test maze is not in the teacher's range
    assert family.validate(test[0], bounds="any").tolist() == [float(n)]
    with pytest.raises(UTSDError):
        family.decode(n)
    rng = np.random.default_rng(0)
    assert {int(family.sample(rng)[0]) for _ in range(2000)} == set(range(n))
    human = [int(t[0]) for t in family.human_sequence()]
    assert len(human) == 50 == len(set(human))
    paths = [family.maze(np.array([float(k)]))["path_length"] for k in human]
    assert paths == sorted(paths) and paths[0] == 1 and paths[-1] >= 15


def test_mutation_keeps_mazes_solvable_and_stays_on_the_set(family):
    rng = np.random.default_rng(0)
    m = family.all_mazes
    for k in range(0, family.n_train, 5):
        walls, goal = edit_maze(m.walls[k], m.start[k], m.goal[k], rng)
        assert is_solvable(walls, m.start[k], goal)
        assert (walls != m.walls[k]).sum() + (goal != m.goal[k]).any() == 1  # one edit
        theta = np.array([float(k)])
        new = family.mutate(theta, rng)
        assert 0 <= new[0] < family.n_train and new[0] != k
        before, after = family.maze(theta), family.maze(new)
        # projection: near the original in measure space (one edit moves a measure little)
        assert abs(before["n_walls"] - after["n_walls"]) <= 4
    measures = np.array([[3, 4], [3, 5], [10, 5]])
    layouts = np.zeros((3, 5, 5), dtype=bool)
    layouts[1, 0, 0] = True
    assert project_onto_set((3, 5), layouts[0], measures, layouts) == 1
    assert project_onto_set((3, 5), layouts[0], measures, layouts, exclude=1) == 0


# ------------------------------------------------------------------------------ batched envs
def test_vec_env_auto_resets_and_matches_single_envs(family):
    thetas = [np.array([float(k)]) for k in (0, 1, 40, family.n_train + 3)]
    vec = family.make_vec(thetas, seed=0)
    singles = [family.make_env(t) for t in thetas]
    obs = vec.reset()
    assert np.array_equal(obs, np.stack([e.reset()[0] for e in singles]))
    rng = np.random.default_rng(2)
    kinds = set()
    for _ in range(150):
        actions = rng.integers(0, 3, size=4)
        obs, rewards, dones, infos = vec.step(actions)
        for i, env in enumerate(singles):
            o, r, term, trunc, _ = env.step(int(actions[i]))
            assert rewards[i] == pytest.approx(r) and dones[i] == (term or trunc)
            if term or trunc:
                assert np.array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["TimeLimit.truncated"] == trunc
                assert infos[i]["is_success"] == term
                kinds.add("goal" if term else "limit")
                o, _ = env.reset()
            assert np.array_equal(obs[i], o)
    assert kinds == {"goal", "limit"}
    new = [np.array([5.0])] * 4
    assert np.array_equal(vec.set_thetas(new), np.stack([family.make_env(new[0]).reset()[0]] * 4))


def test_population_vec_matches_one_vec_env_per_member(family):
    groups = [([np.array([float(k)]) for k in (0, 2, 60)], seed) for seed in (11, 12, 13, 14)]
    fast = family.make_population_vec(groups)
    slow = PopulationVecEnv(family, groups)
    assert isinstance(fast, MazePopulationVec) and family.steps_natively
    assert np.array_equal(fast.reset(), slow.reset())
    rng = np.random.default_rng(0)
    ended = truncated = 0
    for t in range(200):
        members = np.array([0, 1, 2, 3]) if t % 3 else np.array([1, 3])
        if t == 50:
            thetas = [np.array([1.0]), np.array([100.0]), np.array([float(family.n_train)])]
            assert np.array_equal(fast.set_thetas(2, thetas), slow.set_thetas(2, thetas))
        actions = rng.integers(0, 3, (len(members), 3))
        a, b = fast.step(members, actions), slow.step(members, actions)
        for name in ("obs", "rewards", "dones", "truncated", "terminal_obs"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), (t, name)
        assert a.obs.shape == (len(members), 3, OBS_DIM) and a.obs.dtype == np.float32
        assert a.rewards.dtype == np.float32 and a.dones.dtype == np.float32
        ended += int(a.dones.sum())
        truncated += int(a.truncated.sum())
    assert ended > 10 and 0 < truncated < ended


def test_rollout_scores_and_behaviour(family):
    thetas = [np.array([float(k)]) for k in (0, 50, family.n_train + 10)]
    spin = family.rollout(lambda obs: np.zeros(len(obs), dtype=int), thetas, 2, 0)
    assert spin.lengths.tolist() == [[MAX_STEPS] * 2] * 3 and not spin.successes.any()
    assert family.score(spin).tolist() == [0.0] * 3
    assert spin.extras["distinct_cells"].tolist() == [[1, 1]] * 3
    behaviour = family.behavior(spin)
    assert behaviour.shape == (3, 2) and np.allclose(behaviour[:, 0], 1.0)
    # an optimal plan (found by trying every action sequence of length k*) scores 1
    theta = np.array(
        [
            float(
                next(
                    k
                    for k in range(family.n_train)
                    if 2 <= family.maze(np.array([float(k)]))["optimal_actions"] <= 5
                )
            )
        ]
    )
    k_star = family.maze(theta)["optimal_actions"]
    plan = None
    for code in range(3**k_star):
        seq = [(code // 3**i) % 3 for i in range(k_star)]
        env = family.make_env(theta)
        env.reset()
        if [env.step(a)[2] for a in seq][-1]:
            plan = seq
            break
    assert plan is not None
    steps = iter(plan)
    best = family.rollout(lambda obs: np.array([next(steps)]), [theta], 1, 0)
    assert best.successes.all() and best.lengths.tolist() == [[k_star]]
    assert family.score(best).tolist() == [pytest.approx(1.0)]
    assert best.returns[0, 0] == pytest.approx(goal_reward(k_star, MAX_STEPS))


def test_base_rollout_of_single_envs_scores_like_the_batched_one(family):
    thetas = [np.array([float(k)]) for k in (0, 3, 7, 30)]
    rng_policy = np.random.default_rng(5)
    table = rng_policy.integers(0, 3, size=1024)

    def policy(obs):  # a deterministic function of the observation
        keys = (obs @ (np.arange(OBS_DIM) * 7919 % 1021)).astype(np.int64) % 1024
        return table[keys]

    fast = family.rollout(policy, thetas, 1, 0)
    slow = super(MazeFamily, family).rollout(policy, thetas, 1, 0)
    assert np.array_equal(fast.lengths, slow.lengths)
    assert np.allclose(fast.returns, slow.returns)
    assert np.array_equal(fast.successes, slow.successes)
    assert np.allclose(family.score(fast), family.score(slow))


def test_encode_view_layout():
    types = np.array([[[0, 1, 2], [8, 1, 1], [1, 1, 2]]])
    obs = encode_view(types, np.array([1]))[0]
    assert obs[:3].tolist() == [0, 0, 0]  # unseen
    assert obs[3:6].tolist() == [1, 0, 0] and obs[6:9].tolist() == [0, 1, 0]
    assert obs[9:12].tolist() == [0, 0, 1]  # goal at vy = 1, vx = 0
    assert obs[27:].tolist() == [0, 1, 0, 0]


# ------------------------------------------------------------------------------ end to end
@pytest.mark.parametrize("backend", ["sb3", "batched"])
def test_tiny_run_end_to_end(tmp_path, backend, family):
    from utsd.experiments.run import RunConfig, execute_run

    cfg = RunConfig(
        domain="utsd.domains.maze:MazeFamily",
        teacher="dr",
        student="ppo",
        student_backend=backend,
        mdp={"budget": 512, "horizon": 2, "eval_episodes": 1},
    )
    summary = execute_run(cfg, str(tmp_path / backend), progress=False)
    assert 1 <= summary["sequence_length"] <= 2
    assert all(0 <= int(np.ravel(t)[0]) < family.n_train for t in summary["sequence"])
    assert 0.0 <= summary["final_test_score"] <= 1.0
