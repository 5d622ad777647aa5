"""The maze domain on the real ``minigrid`` package (``pip install minigrid``).

:class:`MazeMiniGridEnv` is a ``MiniGridEnv`` built from a wall layout, a goal, a start position
and a start direction: a 7×7 grid (5×5 interior and a wall border), ``agent_view_size=3``,
Minigrid's default ``see_through_walls=False``, ``max_steps`` = T (50). Its action space is cut
to left, right, forward (``Discrete(3)``; Minigrid's other four actions do nothing in a maze
without objects). :class:`MazeObservation` turns Minigrid's observation (the 3×3×3 ``image``
of ``gen_obs`` and the ``direction``) into the float32 encoding of
:func:`utsd.domains.maze_grid.encode_view` and adds ``info["is_success"]``. The numpy maze of
:mod:`utsd.domains.maze` reproduces this env step for step (tests/domains/test_maze.py); this
one is for users who want Minigrid's own env and its rendering (``render_mode="rgb_array"``).

One difference in the flags: Minigrid sets ``truncated`` on step T even when that step reaches the
goal; the numpy maze then reports ``terminated`` only (``truncated`` means "hit the limit without
reaching the goal", the stable-baselines3 convention).
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from minigrid.core.grid import Grid
from minigrid.core.mission import MissionSpace
from minigrid.core.world_object import Goal, Wall
from minigrid.minigrid_env import MiniGridEnv

from utsd.domains.maze_grid import GRID, MAX_STEPS, OBS_DIM, SIZE, VIEW, encode_view


class MazeMiniGridEnv(MiniGridEnv):
    """A fixed Minigrid maze. ``walls`` (SIZE, SIZE) is indexed [y − 1, x − 1]; ``start`` and
    ``goal`` are grid (x, y) in 1..SIZE; ``direction`` is Minigrid's (0 right .. 3 up)."""

    def __init__(
        self,
        walls: np.ndarray,
        start: Sequence[int],
        direction: int,
        goal: Sequence[int],
        max_steps: int = MAX_STEPS,
        render_mode: str | None = None,
    ):
        self.layout = np.asarray(walls, dtype=bool).copy()
        self.start_pos = (int(start[0]), int(start[1]))
        self.start_dir = int(direction)
        self.goal_pos = (int(goal[0]), int(goal[1]))
        super().__init__(
            mission_space=MissionSpace(mission_func=lambda: "get to the green goal square"),
            grid_size=GRID,
            max_steps=int(max_steps),
            see_through_walls=False,
            agent_view_size=VIEW,
            render_mode=render_mode,
        )
        self.action_space = spaces.Discrete(3)  # left, right, forward

    def _gen_grid(self, width: int, height: int) -> None:
        self.grid = Grid(width, height)
        self.grid.wall_rect(0, 0, width, height)
        for y in range(SIZE):
            for x in range(SIZE):
                if self.layout[y, x]:
                    self.grid.set(x + 1, y + 1, Wall())
        self.put_obj(Goal(), *self.goal_pos)
        self.agent_pos = self.start_pos
        self.agent_dir = self.start_dir
        self.mission = "get to the green goal square"


class MazeObservation(gym.Wrapper):
    """Minigrid's observation → our float32 view encoding; ``info["is_success"]`` on each step."""

    def __init__(self, env: MazeMiniGridEnv):
        super().__init__(env)
        self.observation_space = spaces.Box(0.0, 1.0, (OBS_DIM,), dtype=np.float32)
        self.action_space = spaces.Discrete(3)

    @staticmethod
    def encode(obs: dict) -> np.ndarray:
        """Minigrid's ``image`` is indexed [vx, vy, (type, colour, state)]; ours is [vy, vx]."""
        types = np.asarray(obs["image"])[:, :, 0].T
        return encode_view(types[None], np.array([obs["direction"]]))[0]

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self.encode(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(int(action))
        info = {**info, "is_success": bool(terminated)}
        return self.encode(obs), float(reward), terminated, truncated, info


def make_minigrid_maze(
    walls: np.ndarray,
    start: Sequence[int],
    direction: int,
    goal: Sequence[int],
    max_steps: int = MAX_STEPS,
    render_mode: str | None = None,
) -> MazeObservation:
    """The wrapped Minigrid maze (what ``MazeFamily.make_minigrid_env`` returns)."""
    return MazeObservation(
        MazeMiniGridEnv(walls, start, direction, goal, max_steps, render_mode=render_mode)
    )
