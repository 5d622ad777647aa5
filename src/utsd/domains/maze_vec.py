"""The numpy maze: many mazes and episodes stepped in lockstep (:class:`MazeCore`), and the
gymnasium, SB3-vector and population-vector envs built on it. It agrees step for step with the
real ``minigrid`` package's env (:mod:`utsd.domains.maze_minigrid`; tests/domains/test_maze.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

from utsd.domains.base import OneCoreEnv, Theta
from utsd.domains.maze_grid import (
    AGENT_VIEW_POS,
    DIR_TO_VEC,
    EMPTY,
    FORWARD,
    GOAL,
    GRID,
    LEFT,
    MAX_STEPS,
    OBS_DIM,
    RIGHT,
    SIZE,
    UNSEEN,
    VIEW_OFFSETS,
    VIEW_POW2,
    VIS_TABLE,
    WALL,
    encode_view,
    goal_reward,
)
from utsd.domains.maze_set import MazeSet
from utsd.domains.population_vec import CorePopulationVec
from utsd.domains.vector import CoreVecEnv
from utsd.errors import UTSDError

if TYPE_CHECKING:
    from utsd.domains.maze import MazeFamily


# ------------------------------------------------------------------------------ numpy maze
class MazeCore:
    """Batched maze state: ``num`` envs, env i on maze ``maze[i]`` of a :class:`MazeSet`.

    Walls are kept padded by two wall cells on each side of the 7×7 grid, so that every 3×3
    view indexes inside the array (Minigrid shows off-grid cells as walls).
    """

    PAD = 2

    def __init__(self, mazes: MazeSet, maze: np.ndarray, max_steps: int = MAX_STEPS):
        self.mazes = mazes
        self.max_steps = int(max_steps)
        pad = self.PAD
        side = GRID + 2 * pad
        self.walls = np.ones((len(mazes), side, side), dtype=bool)
        self.walls[:, pad + 1 : pad + 1 + SIZE, pad + 1 : pad + 1 + SIZE] = mazes.walls
        self.maze = np.asarray(maze, dtype=np.int64).copy()
        n = self.maze.shape[0]
        self.pos = np.zeros((n, 2), dtype=np.int64)
        self.dir = np.zeros(n, dtype=np.int64)
        self.t = np.zeros(n, dtype=np.int64)
        self.visited = np.zeros((n, GRID, GRID), dtype=bool)

    def reset_idx(self, idx: np.ndarray) -> None:
        """Start new episodes in the envs ``idx`` (deterministic: each maze's start)."""
        idx = np.asarray(idx, dtype=np.int64)
        m = self.maze[idx]
        self.pos[idx] = self.mazes.start[m]
        self.dir[idx] = self.mazes.direction[m]
        self.t[idx] = 0
        self.visited[idx] = False
        self.visited[idx, self.pos[idx, 1], self.pos[idx, 0]] = True

    def obs(self, rows: np.ndarray | None = None) -> np.ndarray:
        """Observations (:func:`encode_view`) of every env, or of the envs ``rows``."""
        rows = np.arange(self.maze.shape[0]) if rows is None else np.asarray(rows, np.int64)
        pad = self.PAD
        d = self.dir[rows]
        off = VIEW_OFFSETS[d]  # (n, 3, 3, 2)
        wx = self.pos[rows, 0, None, None] + off[..., 0]
        wy = self.pos[rows, 1, None, None] + off[..., 1]
        m = self.maze[rows]
        wall = self.walls[m[:, None, None], wy + pad, wx + pad]
        goal = self.mazes.goal[m]
        is_goal = (wx == goal[:, 0, None, None]) & (wy == goal[:, 1, None, None])
        code = (wall * VIEW_POW2).sum(axis=(1, 2))
        types = np.where(wall, WALL, np.where(is_goal, GOAL, EMPTY))
        types[:, AGENT_VIEW_POS[1], AGENT_VIEW_POS[0]] = EMPTY
        types = np.where(VIS_TABLE[code], types, UNSEEN)
        return encode_view(types, d)

    def step(
        self, actions: np.ndarray, idx: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One action in each env (or in the envs ``idx``): (reward, terminated, truncated),
        truncated meaning "hit the step limit without reaching the goal"."""
        a = np.asarray(actions, dtype=np.int64).reshape(-1)
        rows = np.arange(a.shape[0]) if idx is None else np.asarray(idx, np.int64)
        d = self.dir[rows]
        pos = self.pos[rows]
        fwd = pos + DIR_TO_VEC[d]
        m = self.maze[rows]
        blocked = self.walls[m, fwd[:, 1] + self.PAD, fwd[:, 0] + self.PAD]
        move = (a == FORWARD) & ~blocked
        goal = self.mazes.goal[m]
        reached = move & (fwd == goal).all(axis=1)
        self.dir[rows] = np.where(a == LEFT, (d - 1) % 4, np.where(a == RIGHT, (d + 1) % 4, d))
        new = np.where(move[:, None], fwd, pos)
        self.pos[rows] = new
        self.visited[rows, new[:, 1], new[:, 0]] = True
        self.t[rows] += 1
        t = self.t[rows]
        reward = np.where(reached, goal_reward(t, self.max_steps), 0.0).astype(np.float32)
        truncated = (t >= self.max_steps) & ~reached
        return reward, reached, truncated


class MazeEnv(OneCoreEnv):
    """One numpy maze as a plain ``gymnasium.Env`` (the family's ``make_env``)."""

    metadata = {"render_modes": ["ansi"]}

    def __init__(self, mazes: MazeSet, index: int, max_steps: int = MAX_STEPS, render_mode=None):
        self.mazes, self.index, self.max_steps = mazes, int(index), int(max_steps)
        self.render_mode = render_mode
        self.observation_space = spaces.Box(0.0, 1.0, (OBS_DIM,), dtype=np.float32)
        self.action_space = spaces.Discrete(3)
        self._core: MazeCore | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._core = MazeCore(self.mazes, np.array([self.index]), self.max_steps)
        self._core.reset_idx(np.array([0]))
        return self._core.obs()[0], {}

    def render(self):
        if self._core is None:
            return ""
        return render_maze(
            self.mazes.walls[self.index],
            self._core.pos[0],
            int(self._core.dir[0]),
            self.mazes.goal[self.index],
        )


def render_maze(walls: np.ndarray, agent: Sequence[int], direction: int, goal: Sequence[int]):
    """A text picture of a maze (border included): ``#`` wall, ``G`` goal, ``>v<^`` agent."""
    rows = []
    for y in range(GRID):
        row = ""
        for x in range(GRID):
            if (x, y) == (int(agent[0]), int(agent[1])):
                row += ">v<^"[direction]
            elif (x, y) == (int(goal[0]), int(goal[1])):
                row += "G"
            elif x in (0, GRID - 1) or y in (0, GRID - 1) or walls[y - 1, x - 1]:
                row += "#"
            else:
                row += "."
        rows.append(row)
    return "\n".join(rows)


class MazeVecEnv(CoreVecEnv):
    """A natively batched SB3 ``VecEnv`` of numpy mazes, one θ per env, with auto-reset."""

    def __init__(self, family: MazeFamily, thetas: Sequence[Theta], seed: int | None = None):
        self.family = family
        index = family.indices(thetas)
        core = MazeCore(family.all_mazes, index, family.max_steps)
        super().__init__(core, len(index), family.observation_space, family.action_space)

    def set_thetas(self, thetas: Sequence[Theta]) -> np.ndarray:
        """Move every env to a new maze (one θ per env) and start new episodes."""
        index = self.family.indices(thetas)
        if index.shape[0] != self.num_envs:
            raise UTSDError(f"expected {self.num_envs} θ, got {index.shape[0]}")
        self.core.maze[:] = index
        return self.reset()

    def seed(self, seed: int | None = None) -> list[int | None]:
        return [seed] * self.num_envs  # the mazes have no randomness


class MazePopulationVec(CorePopulationVec):
    """Every member's mazes in one :class:`MazeCore` of K × E rows. The mazes have no
    randomness, so a member's stream (its seed) draws nothing; the member steps exactly as its
    own :class:`MazeVecEnv` would."""

    def __init__(self, family: MazeFamily, groups: Sequence[tuple[Sequence[Theta], int]]):
        self.family = family
        self.size = len(groups)
        self.n_envs = len(groups[0][0])
        if any(len(thetas) != self.n_envs for thetas, _ in groups):
            raise UTSDError("every population member needs the same number of envs")
        self.obs_dim = OBS_DIM
        index = np.concatenate([family.indices(thetas) for thetas, _ in groups])
        self.core = MazeCore(family.all_mazes, index, family.max_steps)
        self._rows = np.arange(self.size * self.n_envs).reshape(self.size, self.n_envs)

    def reset(self) -> np.ndarray:
        self.core.reset_idx(self._rows.reshape(-1))
        return self.core.obs().reshape(self.size, self.n_envs, self.obs_dim)

    def set_thetas(self, member: int, thetas: Sequence[Theta]) -> np.ndarray:
        index = self.family.indices(thetas)
        if index.shape[0] != self.n_envs:
            raise UTSDError(f"expected {self.n_envs} θ, got {index.shape[0]}")
        rows = self._rows[member]
        self.core.maze[rows] = index
        self.core.reset_idx(rows)
        return self.core.obs(rows)

    def _restart(self, rows: np.ndarray, owners: np.ndarray, members: np.ndarray) -> None:
        self.core.reset_idx(rows)  # a maze has no randomness: every restart is the same
