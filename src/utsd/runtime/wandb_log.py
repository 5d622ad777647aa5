"""Weights & Biases logs of runs, teacher trainings and sequences (the optional ``wandb``
extra, ``pip install -e ".[wandb]"``), beside the TensorBoard logs of
:mod:`utsd.runtime.tensorboard`.

Nothing leaves the machine unasked: a run is written in offline mode (``WANDB_MODE=offline``)
unless the user set ``WANDB_MODE`` themselves; ``wandb sync DIR/wandb/offline-run-*`` uploads
it later. Each log holds:

- the scalars TensorBoard gets: ``curve/validation_score`` and ``curve/test_score`` per teacher
  step, and for a training ``episode/...`` (the ``metrics.jsonl`` columns TensorBoard logs)
  and ``teacher/...`` (the teacher's update metrics) per teacher episode;
- the sequence as a ``wandb.Table`` (step, θ, validation score, test score, reward; for a
  training, one row per episode with its sequence);
- where the family draws its environments (``EnvFamily.can_draw``: the Minigrid mazes), an
  image of every environment chosen.

Like the TensorBoard logs, they are written from the records utsd writes anyway
(``summary.json``, ``metrics.jsonl``, ``transitions.jsonl``), after the command has finished.
"""

from __future__ import annotations

import importlib.util
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from utsd.errors import UTSDError
from utsd.runtime.tensorboard import EPISODE_KEYS, scalar_items

EXTRA_HINT = 'pip install -e ".[wandb]"'
#: The folder of a run or training directory that holds its W&B files.
WANDB_DIR = "wandb"
#: At most this many environments are drawn per log.
MAX_IMAGES = 24
#: ``metrics.jsonl`` columns that are neither ``episode/`` scalars nor teacher metrics.
ROW_KEYS = {"episode", "member", "student", "sequence", "teacher_steps"}


def wandb_available() -> bool:
    """Whether the ``wandb`` package is installed."""
    return importlib.util.find_spec("wandb") is not None


def check_wandb(project: str | None) -> str | None:
    """``project`` if W&B logs can be written to it (None: no logs), else one clear line."""
    if project is None:
        return None
    if not isinstance(project, str) or not project.strip() or "/" in project:
        raise UTSDError(f"--wandb {project!r}: give a project name (no '/')")
    if not wandb_available():
        raise UTSDError(f"--wandb needs the wandb extra: {EXTRA_HINT}")
    return project.strip()


def wandb_mode() -> str:
    """The user's ``WANDB_MODE`` if set, else ``offline``."""
    return os.environ.get("WANDB_MODE") or "offline"


def start_run(
    project: str,
    out: str | os.PathLike,
    *,
    name: str | None = None,
    job_type: str = "run",
    config: Mapping[str, Any] | None = None,
    group: str | None = None,
):
    """A W&B run writing under ``out/wandb/`` (offline unless ``WANDB_MODE`` says otherwise)."""
    check_wandb(project)
    import wandb

    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    return wandb.init(
        project=project,
        dir=str(root),
        name=name,
        job_type=job_type,
        group=group,
        config=dict(config or {}),
        mode=wandb_mode(),
        reinit="finish_previous",
        settings=wandb.Settings(silent=True),
    )


def sequence_table(summary: Mapping[str, Any]):
    """One row per teacher step of a sequence's summary."""
    import wandb

    n = len(summary.get("sequence") or [])
    tests = summary.get("test_scores") or [None] * n
    rewards = summary.get("rewards") or [None] * n
    table = wandb.Table(columns=["step", "theta", "validation_score", "test_score", "reward"])
    for i, theta in enumerate(summary.get("sequence") or []):
        table.add_data(
            i + 1,
            json.dumps(theta),
            summary["validation_scores"][i],
            tests[i] if i < len(tests) else None,
            rewards[i] if i < len(rewards) else None,
        )
    return table


def theta_images(family: Any, thetas: Sequence[Any], limit: int = MAX_IMAGES) -> list:
    """``wandb.Image`` of each θ (the family's JSON values) where the family draws them."""
    if family is None or not getattr(family, "can_draw", False):
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import wandb

    images = []
    for i, theta in enumerate(list(thetas)[:limit]):
        fig, ax = plt.subplots(figsize=(3, 3))
        family.draw_theta(family.validate(theta, bounds="any"), ax)
        ax.set_title(f"step {i + 1}: {json.dumps(theta)}", fontsize=7)
        images.append(wandb.Image(fig, caption=f"step {i + 1}: θ = {json.dumps(theta)}"))
        plt.close(fig)
    return images


def log_sequence(
    run: Any, summary: Mapping[str, Any], family: Any = None, first_step: int = 1
) -> None:
    """Log one sequence's curve, its table and its drawn environments into ``run``."""
    tests = summary.get("test_scores") or []
    for i, val in enumerate(summary.get("validation_scores") or []):
        values = {"validation_score": val, "test_score": tests[i] if i < len(tests) else None}
        run.log(
            {tag: v for tag, v in scalar_items(values, "curve/")} | {"teacher_step": first_step + i}
        )
    extra: dict[str, Any] = {"sequence": sequence_table(summary)}
    images = theta_images(family, summary.get("sequence") or [])
    if images:
        extra["environments"] = images
    run.log(extra)
    for key in ("sequence_length", "terminated", "return", "final_test_score"):
        if key in summary:
            run.summary[key] = summary[key]


def family_of(out: Path) -> Any:
    """The family of a run or training directory (its ``config.yaml``), None if unknown."""
    try:
        import yaml

        from utsd.domains import make_family

        config = yaml.safe_load((out / "config.yaml").read_text())
        return make_family(config["domain"], **(config.get("domain_options") or {}))
    except Exception:  # a family that is not importable here: no pictures, the rest is logged
        return None


def _config(out: Path) -> dict[str, Any]:
    try:
        import yaml

        data = yaml.safe_load((out / "config.yaml").read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def log_run_dir(out: str | os.PathLike, project: str, *, group: str | None = None) -> Path:
    """Log a finished ``utsd run`` directory (its ``summary.json``); return the W&B folder."""
    root = Path(out)
    summary = json.loads((root / "summary.json").read_text())
    run = start_run(
        project, root, name=root.name, job_type="run", config=_config(root), group=group
    )
    try:
        log_sequence(run, summary, family_of(root))
    finally:
        run.finish()
    return root / WANDB_DIR


def _read_jsonl(path: Path) -> list[dict[str, Any]]:
    from utsd.runtime.rundir import read_jsonl

    return read_jsonl(path)


def _mean(values: Any) -> float | None:
    if not isinstance(values, list) or not values:
        return None
    try:
        return float(sum(values) / len(values))
    except TypeError:
        return None


def log_training_dir(out: str | os.PathLike, project: str, *, group: str | None = None) -> Path:
    """Log a teacher training directory (``metrics.jsonl``, and ``transitions.jsonl`` for the
    per-step curve); return the W&B folder."""
    import wandb

    root = Path(out)
    rows = _read_jsonl(root / "metrics.jsonl")
    if not rows:
        raise UTSDError(f"{root} holds no teacher training (metrics.jsonl is missing or empty)")
    run = start_run(
        project, root, name=root.name, job_type="train-teacher", config=_config(root), group=group
    )
    try:
        for row in rows:
            values = {
                f"episode/{k}": v for k, v in scalar_items({k: row.get(k) for k in EPISODE_KEYS})
            }
            metrics = {k: v for k, v in row.items() if k not in ROW_KEYS and k not in EPISODE_KEYS}
            values |= {f"teacher/{k}": v for k, v in scalar_items(metrics)}
            run.log(values | {"episode": row["episode"]})
        for i, step in enumerate(_read_jsonl(root / "transitions.jsonl")):
            values = {
                "validation_score": _mean(step.get("validation_after")),
                "test_score": _mean(step.get("test_after")),
            }
            run.log(dict(scalar_items(values, "curve/")) | {"teacher_step": i + 1})
        table = wandb.Table(
            columns=["episode", "student", "sequence", "return", "sequence_length", "terminated"]
        )
        for row in rows:
            table.add_data(
                row["episode"],
                str(row.get("student")),
                json.dumps(row.get("sequence")),
                row.get("return"),
                row.get("sequence_length"),
                row.get("terminated"),
            )
        extra: dict[str, Any] = {"sequences": table}
        images = theta_images(family_of(root), rows[-1].get("sequence") or [])
        if images:
            extra["last_sequence_environments"] = images
        run.log(extra)
    finally:
        run.finish()
    return root / WANDB_DIR


def log_dir(out: str | os.PathLike, project: str, *, group: str | None = None) -> list[Path]:
    """Log whatever ``out`` holds: a run, a training, or (a comparison) every run and
    training directory under it; the W&B folders written."""
    root = Path(out)
    if (root / "summary.json").is_file():
        return [log_run_dir(root, project, group=group)]
    if (root / "metrics.jsonl").is_file():
        return [log_training_dir(root, project, group=group)]
    found = []
    for path in sorted(root.rglob("*")):
        if WANDB_DIR in path.parts:
            continue
        if path.name == "summary.json" and (path.parent / "config.yaml").is_file():
            found.append(log_run_dir(path.parent, project, group=group or root.name))
        elif path.name == "metrics.jsonl":
            found.append(log_training_dir(path.parent, project, group=group or root.name))
    if not found:
        raise UTSDError(f"{root} holds no run or teacher training to log")
    return found


def log_summary(
    summary: Mapping[str, Any],
    project: str,
    out: str | os.PathLike = ".",
    *,
    family: Any = None,
    name: str | None = None,
) -> None:
    """Log a sequence designed in a loop of one's own (``TeacherVecEnv.summary()``, a
    session's ``summary()``, ``TeacherCallback.summary()``) under ``out/wandb/``."""
    run = start_run(
        project,
        out,
        name=name,
        job_type="sequence",
        config={"teacher": summary.get("teacher"), "domain": summary.get("domain")},
    )
    try:
        log_sequence(run, summary, family)
    finally:
        run.finish()
