"""The 5×5 maze itself, as pure functions of wall layouts: shortest paths, the optimal action
count, the reward and normalized score, the 3×3 egocentric view and its encoding, and ACCEL's
solvable edit. The choices behind them (size, actions, episode limit, view, observation, score)
are listed in :mod:`utsd.domains.maze`.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np

from utsd.errors import UTSDError

#: Interior side length: mazes are SIZE × SIZE cells inside a wall border.
SIZE = 5
#: Side of the Minigrid grid, border included.
GRID = SIZE + 2
#: Agent view side (Minigrid requires an odd view of at least 3).
VIEW = 3
#: Episode limit T = 2·SIZE².
MAX_STEPS = 2 * SIZE * SIZE
#: Minigrid's direction vectors (0 right, 1 down, 2 left, 3 up) as (dx, dy).
DIR_TO_VEC = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)], dtype=np.int64)
#: Minigrid's OBJECT_TO_IDX codes of the cell types that occur in a maze view.
UNSEEN, EMPTY, WALL, GOAL = 0, 1, 2, 8
#: One-hot channels of a view cell, in order.
CHANNELS = (EMPTY, WALL, GOAL)
#: Observation length: 9 cells × (empty, wall, goal) + 4 directions.
OBS_DIM = VIEW * VIEW * len(CHANNELS) + 4
#: Student actions: Minigrid's left, right and forward.
LEFT, RIGHT, FORWARD = 0, 1, 2
#: Where the agent sits in its own view, as (vx, vy).
AGENT_VIEW_POS = (VIEW // 2, VIEW - 1)


# ------------------------------------------------------------------------------ maze formulas
def parse_layout(rows: Sequence[str]) -> np.ndarray:
    """Interior wall flags (SIZE, SIZE), indexed [y − 1, x − 1], from rows of ``#`` (wall) and
    ``.`` (free), top row first."""
    if len(rows) != SIZE or any(len(r) != SIZE or set(r) - {"#", "."} for r in rows):
        raise UTSDError(f"a maze layout is {SIZE} rows of {SIZE} '#' or '.' characters: {rows!r}")
    return np.array([[c == "#" for c in r] for r in rows], dtype=bool)


def format_layout(walls: np.ndarray) -> list[str]:
    """The inverse of :func:`parse_layout`."""
    return ["".join("#" if w else "." for w in row) for row in np.asarray(walls, bool)]


def bfs_distances(walls: np.ndarray, source: tuple[int, int]) -> np.ndarray:
    """Shortest-path distances (in moves between 4-neighbour free cells) from grid position
    ``source`` = (x, y) to every interior cell, shape (SIZE, SIZE) indexed [y − 1, x − 1];
    −1 where unreachable (walls included)."""
    walls = np.asarray(walls, bool)
    dist = np.full((SIZE, SIZE), -1, dtype=np.int64)
    x0, y0 = int(source[0]) - 1, int(source[1]) - 1
    if walls[y0, x0]:
        return dist
    dist[y0, x0] = 0
    queue = deque([(x0, y0)])
    while queue:
        x, y = queue.popleft()
        for dx, dy in DIR_TO_VEC:
            nx, ny = x + dx, y + dy
            if 0 <= nx < SIZE and 0 <= ny < SIZE and not walls[ny, nx] and dist[ny, nx] < 0:
                dist[ny, nx] = dist[y, x] + 1
                queue.append((nx, ny))
    return dist


def shortest_path_length(walls: np.ndarray, start: Sequence[int], goal: Sequence[int]) -> int:
    """Moves on a shortest path from ``start`` to ``goal`` (grid (x, y)); −1 if none."""
    return int(bfs_distances(walls, (start[0], start[1]))[int(goal[1]) - 1, int(goal[0]) - 1])


def is_solvable(walls: np.ndarray, start: Sequence[int], goal: Sequence[int]) -> bool:
    """True where start and goal are distinct free cells and the goal is reachable."""
    return tuple(start) != tuple(goal) and shortest_path_length(walls, start, goal) > 0


def all_pairs_distances(walls: np.ndarray) -> np.ndarray:
    """Shortest-path distances between all interior cells of a batch of layouts (B, SIZE, SIZE):
    (B, 25, 25) with cells in row-major order (index (y − 1)·SIZE + (x − 1)) and ``inf`` where
    unreachable (walls included). Floyd–Warshall, batched over layouts."""
    walls = np.asarray(walls, bool).reshape(-1, SIZE * SIZE)
    n = SIZE * SIZE
    ys, xs = np.divmod(np.arange(n), SIZE)
    adjacent = (np.abs(ys[:, None] - ys[None]) + np.abs(xs[:, None] - xs[None])) == 1
    free = ~walls
    edge = adjacent[None] & free[:, :, None] & free[:, None, :]
    dist = np.where(edge, 1.0, np.inf)
    idx = np.arange(n)
    dist[:, idx, idx] = np.where(free, 0.0, np.inf)
    for k in range(n):
        dist = np.minimum(dist, dist[:, :, k, None] + dist[:, None, k, :])
    return dist


def longest_shortest_path(
    walls: np.ndarray, dist: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """DSAGE's start and goal for a batch of layouts (B, SIZE, SIZE): the two ends of the longest
    shortest path between free cells. Returns (length (B,), start (B, 2), goal (B, 2)) with
    positions as grid (x, y); the start is the end that comes first in row-major order, and ties
    go to the first pair in that order. Length 0 (start = goal) where no two free cells connect.
    ``dist`` is the layouts' :func:`all_pairs_distances`, where already computed.
    """
    dist = all_pairs_distances(walls) if dist is None else dist
    b = dist.shape[0]
    finite = np.where(np.isfinite(dist), dist, -1.0).reshape(b, -1)
    best = finite.argmax(axis=1)
    length = finite[np.arange(b), best].astype(np.int64)
    i, j = np.divmod(best, SIZE * SIZE)  # the first maximum in row-major order has i ≤ j
    length = np.maximum(length, 0)

    def to_xy(cell: np.ndarray) -> np.ndarray:
        y, x = np.divmod(cell, SIZE)
        return np.stack([x + 1, y + 1], axis=1)

    return length, to_xy(i), to_xy(j)


def optimal_actions(
    walls: np.ndarray, start: Sequence[int], direction: int, goal: Sequence[int]
) -> int:
    """The fewest left/right/forward actions from (start, direction) to the goal, −1 if none:
    breadth-first search over (x, y, direction) states."""
    walls = np.asarray(walls, bool)
    gx, gy = int(goal[0]), int(goal[1])
    first = (int(start[0]), int(start[1]), int(direction))
    seen = {first: 0}
    queue = deque([first])
    while queue:
        x, y, d = state = queue.popleft()
        k = seen[state]
        dx, dy = DIR_TO_VEC[d]
        nx, ny = x + dx, y + dy
        moves = [(x, y, (d - 1) % 4), (x, y, (d + 1) % 4)]
        if 1 <= nx <= SIZE and 1 <= ny <= SIZE and not walls[ny - 1, nx - 1]:
            if (nx, ny) == (gx, gy):
                return k + 1
            moves.append((nx, ny, d))
        for nxt in moves:
            if nxt not in seen:
                seen[nxt] = k + 1
                queue.append(nxt)
    return -1


def goal_reward(step: np.ndarray | int, max_steps: int) -> np.ndarray:
    """Minigrid's reward for reaching the goal on step ``step`` (1-based): 1 − 0.9·step/T."""
    return 1.0 - 0.9 * (np.asarray(step, dtype=float) / max_steps)


def maze_score(
    returns: np.ndarray, successes: np.ndarray, optimal: np.ndarray, max_steps: int
) -> np.ndarray:
    """Normalized episode score R / R* (R* = the return of the fewest actions k*, R_min = 0),
    clipped to [0, 1]; 0 where the goal was not reached."""
    best = goal_reward(np.asarray(optimal, dtype=float), max_steps)
    s = np.asarray(returns, dtype=float) / best
    return np.where(np.asarray(successes, bool), np.clip(s, 0.0, 1.0), 0.0)


# ------------------------------------------------------------------------------ the 3×3 view
def view_offsets() -> np.ndarray:
    """(4, VIEW, VIEW, 2): the world offset (dx, dy) of view cell [vy, vx] for each direction.

    Minigrid's view (``get_view_exts`` + ``rotate_left``) puts the agent at (vx, vy) = (1, 2)
    looking towards vy = 0: the cell ``VIEW − 1 − vy`` steps ahead and ``vx − 1`` steps to the
    right, the right of direction (dx, dy) being (−dy, dx).
    """
    out = np.zeros((4, VIEW, VIEW, 2), dtype=np.int64)
    for d, (fx, fy) in enumerate(DIR_TO_VEC):
        rx, ry = -fy, fx
        for vy in range(VIEW):
            for vx in range(VIEW):
                ahead, right = VIEW - 1 - vy, vx - VIEW // 2
                out[d, vy, vx] = (ahead * fx + right * rx, ahead * fy + right * ry)
    return out


def visibility_mask(opaque: np.ndarray) -> np.ndarray:
    """Which view cells the agent sees, given which are opaque (walls): a port of Minigrid's
    ``Grid.process_vis`` for one view. ``opaque`` and the result are indexed [vy, vx]."""
    opaque = np.asarray(opaque, bool)
    h, w = opaque.shape
    mask = np.zeros((w, h), dtype=bool)  # Minigrid indexes [i = x, j = y]
    mask[AGENT_VIEW_POS] = True
    for j in reversed(range(h)):
        for i in range(w - 1):
            if not mask[i, j] or opaque[j, i]:
                continue
            mask[i + 1, j] = True
            if j > 0:
                mask[i + 1, j - 1] = True
                mask[i, j - 1] = True
        for i in reversed(range(1, w)):
            if not mask[i, j] or opaque[j, i]:
                continue
            mask[i - 1, j] = True
            if j > 0:
                mask[i - 1, j - 1] = True
                mask[i, j - 1] = True
    return mask.T


def visibility_table() -> np.ndarray:
    """(512, VIEW, VIEW) :func:`visibility_mask` of every wall pattern, pattern code
    Σ opaque[vy, vx] · 2^(VIEW·vy + vx)."""
    n = VIEW * VIEW
    bits = (np.arange(2**n)[:, None] >> np.arange(n)[None]) & 1
    return np.stack([visibility_mask(b.reshape(VIEW, VIEW)) for b in bits.astype(bool)])


VIEW_OFFSETS = view_offsets()
VIS_TABLE = visibility_table()
VIEW_POW2 = (1 << np.arange(VIEW * VIEW)).reshape(VIEW, VIEW)


def encode_view(types: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """The student's observation from view cell types (N, VIEW, VIEW) indexed [vy, vx], with
    Minigrid's codes (0 unseen, 1 empty, 2 wall, 8 goal), and directions (N,): float32 (N, 31)."""
    types = np.asarray(types)
    n = types.shape[0]
    onehot = np.stack([types == c for c in CHANNELS], axis=-1).reshape(n, -1)
    compass = np.eye(4, dtype=bool)[np.asarray(direction, dtype=np.int64)]
    return np.concatenate([onehot, compass], axis=1).astype(np.float32)


# ------------------------------------------------------------------------------ ACCEL's edit
def edit_maze(
    walls: np.ndarray,
    start: Sequence[int],
    goal: Sequence[int],
    rng: np.random.Generator,
    tries: int = 20,
) -> tuple[np.ndarray, np.ndarray]:
    """One random solvable edit of a maze: with probability 1/2 flip one interior cell (add or
    remove a wall) other than start and goal, else move the goal to a random free 4-neighbour.
    Edits that make the maze unsolvable are redrawn (up to ``tries`` times; then the maze is
    returned unchanged). Returns (walls, goal)."""
    walls = np.asarray(walls, bool)
    start, goal = np.asarray(start, np.int64), np.asarray(goal, np.int64)
    for _ in range(tries):
        new_walls, new_goal = walls.copy(), goal.copy()
        if rng.random() < 0.5:
            x, y = int(rng.integers(1, SIZE + 1)), int(rng.integers(1, SIZE + 1))
            if (x, y) in (tuple(start), tuple(goal)):
                continue
            new_walls[y - 1, x - 1] = not new_walls[y - 1, x - 1]
        else:
            new_goal = goal + DIR_TO_VEC[int(rng.integers(4))]
            if not np.all((new_goal >= 1) & (new_goal <= SIZE)):
                continue
            if new_walls[new_goal[1] - 1, new_goal[0] - 1]:
                continue
        if is_solvable(new_walls, start, new_goal):
            return new_walls, new_goal
    return walls.copy(), goal.copy()


def project_onto_set(
    measure: Sequence[float],
    walls: np.ndarray,
    set_measures: np.ndarray,
    set_walls: np.ndarray,
    exclude: int | None = None,
) -> int:
    """Index of the set maze nearest to a maze with ``measure`` = (walls, path length) and
    layout ``walls``: smallest distance in measure space with each measure scaled by the set's
    range, ties broken by layout Hamming distance, then by index; ``exclude`` is skipped when the
    set has another maze."""
    m = np.asarray(set_measures, dtype=float)
    span = np.maximum(m.max(axis=0) - m.min(axis=0), 1.0)
    dist = np.sqrt((((m - np.asarray(measure, float)) / span) ** 2).sum(axis=1))
    hamming = (np.asarray(set_walls, bool) != np.asarray(walls, bool)[None]).sum(axis=(1, 2))
    if exclude is not None and len(m) > 1:
        dist[exclude] = np.inf
    order = np.lexsort((np.arange(len(m)), hamming, np.round(dist, 12)))
    return int(order[0])
