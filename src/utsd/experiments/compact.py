"""Compacting a finished teacher training to one policy-only checkpoint (``utsd compact``)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from utsd.errors import UTSDError
from utsd.experiments.train_config import TRAINER_STATE, load_train_config
from utsd.runtime import read_json, write_json_atomic
from utsd.runtime.checkpoint import CHECKPOINTS, LATEST, policy_checkpoint_name, resolve_checkpoint
from utsd.runtime.lock import directory_lock
from utsd.teachers import make_teacher


def compact_training(out: str | os.PathLike) -> Path | None:
    """Shrink a finished training directory to one policy-only checkpoint (``utsd compact``).

    The newest checkpoint is loaded and saved again with only what acting needs (see the
    teacher's ``save(policy_only=True)``), ``checkpoints/latest.json`` is switched to it, and
    only then are the full checkpoints removed, so an interruption leaves a usable directory.
    Teachers without policy-only checkpoints (small already, e.g. PAIRED) and directories
    compacted before are left alone (None). A training that has not finished raises: it still
    needs its full checkpoint to resume.
    """
    out = Path(out)
    with directory_lock(out, "training directory"):  # not while it trains or is compacted
        return _compact(out)


def _compact(out: Path) -> Path | None:
    config = load_train_config(out)
    ckpt = resolve_checkpoint(out)
    state = read_json(ckpt / TRAINER_STATE)
    done = int(state.get("episodes_done", 0)) if isinstance(state, dict) else 0
    if done < config.episodes:
        raise UTSDError(
            f"{out}: training stopped at episode {done} of {config.episodes}; "
            "finish it (--resume) before compacting"
        )
    family = config.make_family()
    teacher = make_teacher(config.teacher, family, **config.teacher_options)
    if not teacher.policy_checkpoints:
        return None
    teacher.load(str(ckpt))
    if teacher.policy_only:
        return None
    folder = out / CHECKPOINTS
    target = folder / policy_checkpoint_name(ckpt.name)
    teacher.save(str(target), policy_only=True)
    write_json_atomic(target / TRAINER_STATE, state)
    write_json_atomic(folder / LATEST, {"checkpoint": target.name})
    for stale in folder.iterdir():
        if stale.is_dir() and stale != target:
            shutil.rmtree(stale, ignore_errors=True)
    return target
