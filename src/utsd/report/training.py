"""The teacher trainings of a comparison (``root/train/<teacher>/seed<k>/metrics.jsonl``):
how long they took, how each teacher did on its training students at the end, and its
training curve — whether training helped at all, which a reviewer asks first of a learning
teacher (one that ends no better than it started has learnt nothing to transfer)."""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from utsd.report.aggregate import cost_seconds

#: episodes at the end of each training that ``end`` averages over
TRAINING_WINDOW = 32
#: episodes per point of a training curve (a lockstep round of 16 students)
CURVE_WINDOW = 16
CURVE_KEYS = ("return", "sequence_length", "terminated", "final_test_score")


def read_trainings(root: str) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """``{teacher: {"seed<k>": metric rows}}``; a line cut off by an interruption is skipped."""
    out: dict[str, dict[str, list[dict[str, Any]]]] = {}
    train_dir = os.path.join(root, "train")
    if not os.path.isdir(train_dir):
        return out
    for teacher in sorted(os.listdir(train_dir)):
        for name in sorted(os.listdir(os.path.join(train_dir, teacher))):
            path = os.path.join(train_dir, teacher, name, "metrics.jsonl")
            if not os.path.isfile(path):
                continue
            rows = []
            with open(path) as fh:
                for line in fh:
                    try:
                        rows.append(json.loads(line))
                    except json.JSONDecodeError:
                        continue
            out.setdefault(teacher, {})[name] = rows
    return out


def training_summary(root: str, window: int = TRAINING_WINDOW) -> dict[str, Any]:
    """Per teacher: the seeds, episodes in all (summed over seeds), episodes per seed, wall
    time and process time summed over its trainings (each episode row's ``wall_seconds`` and
    ``process_seconds`` are its share of its round's; :func:`cost_seconds`), how the teacher
    did on its training students over the last ``window`` episodes of each training (mean
    sequence length, fraction of episodes that ended competent, mean final normalized test
    score, each averaged over seeds: ``end``), and its training curve
    (:func:`training_curve`)."""
    out: dict[str, Any] = {}
    for teacher, seeds in read_trainings(root).items():
        rows_of = list(seeds.values())
        out[teacher] = {
            "seeds": list(seeds),
            "episodes": sum(len(r) for r in rows_of),
            "episodes_per_seed": [len(r) for r in rows_of],
            "wall_seconds": sum(float(x.get("wall_seconds", 0.0)) for r in rows_of for x in r),
            # None for trainings logged before process time was kept
            "process_seconds": (
                sum(cost_seconds(x) for r in rows_of for x in r)
                if all("process_seconds" in x for r in rows_of for x in r)
                else None
            ),
        }
        if any(x.get("simulated") for r in rows_of for x in r):
            # a training on simulated students: what it cost in real ones (its simulator's
            # data, then its real episodes), per seed
            out[teacher]["simulated_episodes"] = sum(
                bool(x.get("simulated")) for r in rows_of for x in r
            )
            out[teacher]["real_student_environments"] = [
                int(r[-1].get("real_student_environments", 0)) for r in rows_of if r
            ]
        ends = [
            [float(np.mean([x.get(k, np.nan) for x in r[-window:]])) for k in CURVE_KEYS[1:]]
            for r in rows_of
            if r
        ]
        if ends:
            length, competent, final = np.mean(ends, axis=0)
            out[teacher]["end"] = {
                "window": window,
                "sequence_length": float(length),
                "competent": float(competent),
                "final_test_score": float(final),
            }
            out[teacher]["curve"] = training_curve(rows_of)
    return out


def training_curve(trainings: list[list[dict[str, Any]]], window: int = CURVE_WINDOW):
    """Means over consecutive windows of ``window`` episodes, per training, then mean and
    standard error over the trainings (seeds) that reached the window: ``episodes`` (each
    window's last episode count), ``seeds`` (how many reached it) and ``<key>_mean`` /
    ``<key>_se`` for the teacher's return, sequence length, competent fraction and final
    test score on its training students. A window a training has not finished is left out."""
    n_windows = max((len(r) // window for r in trainings), default=0)
    curve: dict[str, list[float]] = {"episodes": [], "seeds": []}
    for key in CURVE_KEYS:
        curve[f"{key}_mean"], curve[f"{key}_se"] = [], []
    for w in range(n_windows):
        parts = [r[w * window : (w + 1) * window] for r in trainings if len(r) >= (w + 1) * window]
        curve["episodes"].append((w + 1) * window)
        curve["seeds"].append(len(parts))
        for key in CURVE_KEYS:
            values = np.array([np.mean([float(x.get(key, np.nan)) for x in p]) for p in parts])
            se = values.std(ddof=1) / np.sqrt(values.size) if values.size > 1 else 0.0
            curve[f"{key}_mean"].append(float(values.mean()))
            curve[f"{key}_se"].append(float(se))
    return curve
