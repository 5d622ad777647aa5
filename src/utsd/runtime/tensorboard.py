"""TensorBoard logs of teacher trainings and runs (the optional ``tensorboard`` extra).

A training directory gets ``tensorboard/`` with two event streams:

- ``tensorboard/`` — one point per teacher episode: ``episode/return``,
  ``episode/sequence_length``, ``episode/final_test_score``, ``episode/final_validation_score``,
  ``episode/terminated``, ``episode/wall_seconds``, ``episode/process_seconds``, and under
  ``teacher/`` every metric the teacher's update returned (losses, KL, entropy, temperature, ...);
- ``tensorboard/curves/`` — one point per teacher step, across episodes:
  ``curve/validation_score`` (the mean over the validation set) and ``curve/test_score``.

A run directory (``utsd run``) gets the second kind for its one sequence. Logs are written from
the rows utsd also writes to ``metrics.jsonl``/``summary.json``, so they never hold anything
those files do not. On ``--resume`` the writer purges points at or after the checkpoint's step
(TensorBoard's ``purge_step``), as ``metrics.jsonl`` drops its rows. Open them with
``tensorboard --logdir DIR``.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import os
from collections.abc import Iterable, Mapping
from typing import Any

from utsd.errors import UTSDError

#: The folder of a run or training directory that holds its TensorBoard logs.
TB_DIR = "tensorboard"
EXTRA_HINT = 'pip install -e ".[tensorboard]"'


def tensorboard_available() -> bool:
    """Whether the ``tensorboard`` package is installed."""
    return importlib.util.find_spec("tensorboard") is not None


def resolve_tensorboard(wanted: bool | None) -> bool:
    """``None`` (the default) → log when the extra is installed; ``True`` without it → a
    one-line error naming the extra; ``False`` → no logs."""
    if wanted is None:
        return tensorboard_available()
    if wanted and not tensorboard_available():
        raise UTSDError(f"--tensorboard needs the tensorboard extra: {EXTRA_HINT}")
    return bool(wanted)


def scalar_items(values: Mapping[str, Any], prefix: str = "") -> Iterable[tuple[str, float]]:
    """The finite numbers of ``values`` (booleans as 0/1), keys prefixed; the rest is skipped."""
    for key, value in values.items():
        if isinstance(value, bool):
            value = float(value)
        if isinstance(value, int | float) and math.isfinite(value):
            yield prefix + key, float(value)


class ScalarLog:
    """One TensorBoard event stream in ``log_dir``; ``purge_step`` drops the points an
    interrupted writer left at or after that step."""

    def __init__(self, log_dir: str | os.PathLike, purge_step: int | None = None):
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(str(log_dir), purge_step=purge_step or None)

    def add(self, values: Mapping[str, Any], step: int, prefix: str = "") -> None:
        for tag, value in scalar_items(values, prefix):
            self.writer.add_scalar(tag, value, step)

    def curve(self, validation: list, test: list, first_step: int) -> None:
        """Validation (mean) and test score of consecutive teacher steps from ``first_step``."""
        for i, (val, tst) in enumerate(zip(validation, test)):
            self.add({"validation_score": val, "test_score": tst}, first_step + i, "curve/")

    def close(self) -> None:
        self.writer.flush()
        self.writer.close()


#: The ``metrics.jsonl`` columns logged under ``episode/``.
EPISODE_KEYS = (
    "return",
    "sequence_length",
    "terminated",
    "final_test_score",
    "final_validation_score",
    "real_student_environments",
    "wall_seconds",
    "process_seconds",
)


class TrainingLog:
    """The two streams of a teacher training (see the module docstring)."""

    def __init__(self, out: str | os.PathLike, episodes_done: int = 0, teacher_steps: int = 0):
        root = os.path.join(out, TB_DIR)
        self.episodes = ScalarLog(root, purge_step=episodes_done)
        # curve points are numbered from teacher step 1: the checkpoint's last one is kept
        self.curves = ScalarLog(os.path.join(root, "curves"), purge_step=teacher_steps + 1)

    def episode(self, row: Mapping[str, Any], summary: Mapping[str, Any]) -> None:
        """Log one ``metrics.jsonl`` row and the per-step scores of its episode."""
        step = int(row["episode"])
        self.episodes.add({k: row.get(k) for k in EPISODE_KEYS}, step, "episode/")
        self.episodes.add(summary.get("teacher_metrics") or {}, step, "teacher/")
        first = int(row["teacher_steps"]) - int(row["sequence_length"]) + 1
        self.curves.curve(summary["validation_scores"], summary["test_scores"], first)

    def close(self) -> None:
        self.episodes.close()
        self.curves.close()


@contextlib.contextmanager
def closing_log(log: TrainingLog | ScalarLog | None):
    """Close ``log`` (if any) when the block ends, however it ends."""
    try:
        yield log
    finally:
        if log is not None:
            log.close()


def log_run(out: str | os.PathLike, summary: Mapping[str, Any]) -> None:
    """Write a finished run's validation and test curve to ``out/tensorboard/``."""
    log = ScalarLog(os.path.join(out, TB_DIR))
    log.curve(summary["validation_scores"], summary["test_scores"], 1)
    log.close()
