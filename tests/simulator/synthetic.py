"""Synthetic students with known score dynamics, written as utsd run records.

On Bit-Flipping's validation set [1, 2, 5, 8, 10, 12], training on θ = m moves the score on
validation task v towards 1 at the rate ``RATE[algo] * (1 if m >= v else 0.2)``:
s' = s + rate · (1 − s) + noise (sd ``NOISE``), clipped to [0, 1]. A fresh student starts at
``START[algo]`` on every task.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

VALIDATION = [1, 2, 5, 8, 10, 12]
RATE = {"ppo": 0.5, "dqn": 0.2}
START = {"ppo": 0.05, "dqn": 0.15}
NOISE = 0.02
SPECS = {
    "ppo": "ppo:net=64x64,lr=0.001,pretrain=0,n_envs=8,seed={seed},n_steps=64,batch_size=128,"
    "n_epochs=10",
    "dqn": "dqn:net=64x64,lr=0.001,pretrain=0,n_envs=8,seed={seed}",
}


def true_next(scores: np.ndarray, theta: int, algo: str) -> np.ndarray:
    """The mean of the next scores (no noise)."""
    gain = np.where(theta >= np.asarray(VALIDATION), 1.0, 0.2) * RATE[algo]
    return scores + gain * (1.0 - scores)


def write_runs(
    root: Path,
    n: int,
    seed: int = 0,
    algos=("ppo", "dqn"),
    horizon: int = 8,
    budget: int = 5000,
    validation=VALIDATION,
    spec_text: str | None = None,
) -> Path:
    """``n`` runs of random θ sequences under ``root`` (summary.json + steps.jsonl each)."""
    from utsd.domains import make_family
    from utsd.simulator.records import json_digest, theta_digest

    family = make_family("bitflip")
    test_sha = theta_digest(family, family.test_set())
    rng = np.random.default_rng(seed)
    for i in range(n):
        algo = algos[i % len(algos)]
        spec = (spec_text or SPECS[algo]).format(seed=seed * 1000 + i)
        s = np.clip(START[algo] + NOISE * rng.standard_normal(len(validation)), 0, 1)
        rows = []
        for t in range(1, horizon + 1):
            theta = int(rng.integers(1, 13))
            after = np.clip(true_next(s, theta, algo) + NOISE * rng.standard_normal(len(s)), 0, 1)
            rows.append(
                {
                    "step": t,
                    "theta": theta,
                    "validation_score": float(after.mean()),
                    "student_steps": t * budget,
                    "student": spec,
                    "validation_before": s.round(6).tolist(),
                    "validation_after": after.round(6).tolist(),
                    "test_before": None,
                    "test_after": None,
                }
            )
            s = after
        out = root / f"run{i}"
        out.mkdir(parents=True)
        (out / "steps.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
        summary = {
            "domain": "bitflip",
            "teacher": "dr",
            "student": spec,
            "budget": budget,
            "sequence_length": horizon,
            "validation_set": list(validation),
            "validation_set_sha256": json_digest(list(validation)),
            "test_set_sha256": test_sha,
        }
        (out / "summary.json").write_text(json.dumps(summary))
    return root
