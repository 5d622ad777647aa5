"""Inputs of the student simulator: θ, the step index and the student's spec as numbers.

- θ: from the family's teacher action (``family.encode(θ)``): one-hot for a ``Discrete`` space,
  each coordinate scaled to [−1, 1] for a ``Box`` (a family may define
  ``simulator_features(θ) -> np.ndarray`` instead);
- step: (t − 1) / H, the fraction of the horizon before the step;
- spec: one-hot of the algorithm over the algorithms of the fitting data (an unseen one is all
  zeros), log2 of the hidden units, the depth, log10 of the learning rate and
  log1p(pre-training steps) / log1p(10⁵).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from utsd.errors import UTSDError
from utsd.students.spec import StudentSpec, parse_spec


def theta_width(family) -> int:
    """How many numbers :func:`theta_features` gives for one θ of ``family``."""
    space = family.teacher_action_space
    if hasattr(family, "simulator_features"):
        return int(np.asarray(family.simulator_features(family.decode(space.sample()))).size)
    if isinstance(space, spaces.Discrete):
        return int(space.n)
    if isinstance(space, spaces.Box):
        return int(np.prod(space.shape))
    raise UTSDError(
        f"the simulator cannot encode θ of a {type(space).__name__} action space; give the "
        "family a simulator_features(theta) method"
    )


def theta_features(family, theta: Any) -> np.ndarray:
    """θ (a family value or its JSON) as the simulator's numbers."""
    if not isinstance(theta, np.ndarray) or theta.dtype == object:
        theta = family.validate(theta, bounds="any")
    if hasattr(family, "simulator_features"):
        return np.asarray(family.simulator_features(theta), dtype=np.float32).ravel()
    space = family.teacher_action_space
    action = family.encode(theta)
    if isinstance(space, spaces.Discrete):
        out = np.zeros(int(space.n), dtype=np.float32)
        out[int(np.asarray(action).item()) - int(space.start)] = 1.0
        return out
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    a = np.asarray(action, dtype=np.float64).ravel()
    return (2.0 * (a - low.ravel()) / (high.ravel() - low.ravel()) - 1.0).astype(np.float32)


def theta_key(family, theta: Any) -> str:
    """A hashable key of θ (its JSON text), to look θ up in the simulator's sets."""
    import json

    if isinstance(theta, np.ndarray) and theta.dtype != object:
        theta = family.theta_to_json(theta)
    elif not isinstance(theta, (int, float, str, list, dict)):
        theta = family.theta_to_json(theta)
    return json.dumps(theta, sort_keys=True)


def parse_any_spec(text: str, family) -> StudentSpec | None:
    """The spec of a record's ``student`` string; None where it is not a spec (a session's own
    label for its student)."""
    try:
        return parse_spec(text, family.student_defaults)
    except Exception:  # a free label is no spec: the simulator then knows nothing of it
        return None


def spec_features(spec: StudentSpec | None, algos: Sequence[str]) -> np.ndarray:
    """The student's spec as numbers (see the module docstring); zeros for an unknown one."""
    out = np.zeros(len(algos) + 4, dtype=np.float32)
    if spec is None:
        return out
    algo = spec.algo.lower()
    if algo in algos:
        out[list(algos).index(algo)] = 1.0
    k = len(algos)
    out[k] = np.log2(float(sum(spec.net)))
    out[k + 1] = float(len(spec.net))
    out[k + 2] = np.log10(float(spec.lr))
    out[k + 3] = np.log1p(float(spec.pretrain)) / np.log1p(1e5)
    return out


def step_feature(t: int, horizon: int) -> np.ndarray:
    """(t − 1) / H for the step t that trains on θ (0 for the first)."""
    return np.asarray([(t - 1) / float(horizon)], dtype=np.float32)
