"""A fixed-capacity ring buffer of teacher transitions, stored as numpy arrays.

The teacher-MDP transitions are tiny (K validation scores, one action, one reward), so a buffer
is five arrays; it round-trips through a checkpoint as named arrays, never as a pickle.
"""

from __future__ import annotations

import numpy as np

from utsd.errors import UTSDError

FIELDS = ("obs", "act", "rew", "next_obs", "done")


class ReplayBuffer:
    """(s, a, r, s′, done) rows; ``act`` holds action features (one-hot or box in [−1, 1])."""

    def __init__(self, obs_dim: int, act_dim: int, capacity: int):
        if capacity < 1:
            raise UTSDError(f"replay buffer capacity={capacity} must be ≥ 1")
        self.capacity = int(capacity)
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.act = np.zeros((capacity, act_dim), np.float32)
        self.rew = np.zeros((capacity,), np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.done = np.zeros((capacity,), np.float32)
        self.size = 0
        self.pos = 0

    def __len__(self) -> int:
        return self.size

    def add(
        self,
        obs: np.ndarray,
        act: np.ndarray,
        rew: np.ndarray,
        next_obs: np.ndarray,
        done: np.ndarray,
    ) -> None:
        """Append a batch of rows, overwriting the oldest once full."""
        n = len(rew)
        idx = (self.pos + np.arange(n)) % self.capacity
        self.obs[idx], self.act[idx], self.rew[idx] = obs, act, rew
        self.next_obs[idx], self.done[idx] = next_obs, done
        self.pos = int((self.pos + n) % self.capacity)
        self.size = int(min(self.capacity, self.size + n))

    def sample(self, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``n`` rows drawn uniformly with replacement (early buffers are smaller than a batch)."""
        idx = rng.integers(0, self.size, size=n)
        return {f: getattr(self, f)[idx] for f in FIELDS}

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """The filled rows, oldest first, as named arrays for a checkpoint."""
        order = (
            np.arange(self.size) + (self.pos if self.size == self.capacity else 0)
        ) % self.capacity
        return {f"{prefix}.{f}": getattr(self, f)[order] for f in FIELDS}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str, capacity: int) -> ReplayBuffer:
        try:
            rows = {f: arrays[f"{prefix}.{f}"] for f in FIELDS}
        except KeyError as exc:
            raise UTSDError(f"checkpoint lacks replay array {exc}") from None
        buf = cls(rows["obs"].shape[1], rows["act"].shape[1], capacity)
        keep = slice(max(0, len(rows["rew"]) - capacity), None)
        buf.add(*(rows[f][keep] for f in FIELDS))
        return buf


class TaskBuffers(dict):
    """Task → its own :class:`ReplayBuffer` (PEARL's per-student replay), made on first use."""

    def __init__(self, obs_dim: int, act_dim: int, capacity: int):
        super().__init__()
        self.obs_dim, self.act_dim, self.capacity = int(obs_dim), int(act_dim), int(capacity)

    def add(self, record: dict) -> None:
        """Append an episode record to its student's buffer (an empty one is skipped)."""
        if len(record["rew"]) == 0:
            return
        buf = self.get(record["task"])
        if buf is None:
            buf = self[record["task"]] = ReplayBuffer(self.obs_dim, self.act_dim, self.capacity)
        buf.add(*(record[f] for f in FIELDS))

    def to_arrays(self, tasks: list[str]) -> dict[str, np.ndarray]:
        """``replay.{i}.*``: the buffer of ``tasks[i]``, for students with one."""
        arrays: dict[str, np.ndarray] = {}
        for i, task in enumerate(tasks):
            if task in self:
                arrays.update(self[task].to_arrays(f"replay.{i}"))
        return arrays

    def restore(self, arrays: dict[str, np.ndarray], tasks: list[str], buffered: list) -> None:
        """Inverse of :meth:`to_arrays`; ``buffered[i]`` says whether ``tasks[i]`` has one."""
        for i, task in enumerate(tasks):
            if buffered[i]:
                self[task] = ReplayBuffer.from_arrays(arrays, f"replay.{i}", self.capacity)
