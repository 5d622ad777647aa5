"""A fitted student simulator: the model of :mod:`utsd.simulator.model` with what it was fitted
on (domain, validation and test sets, budget, horizon, the algorithms it knows), its data's
provenance, and save / load as ``SIM/tensors.safetensors`` + ``SIM/meta.json``.

:meth:`Simulator.initial` and :meth:`Simulator.step` are the dynamics a simulated student
(:mod:`utsd.students.simulated`) follows, batched over students.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from utsd.errors import UTSDError
from utsd.runtime.checkpoint import load_checkpoint, save_checkpoint
from utsd.simulator import model as M
from utsd.simulator.features import (
    parse_any_spec,
    spec_features,
    step_feature,
    theta_features,
    theta_key,
    theta_width,
)
from utsd.students.spec import StudentSpec

KIND = "utsd-student-simulator"
FORMAT = 1


@dataclasses.dataclass
class Dataset:
    """Model inputs and targets built from transitions (see :func:`build_dataset`)."""

    x: np.ndarray
    y: np.ndarray
    mask: np.ndarray
    groups: np.ndarray
    transitions: int
    sequences: int


class Simulator:
    """The student simulator of one domain, validation set and budget."""

    def __init__(
        self,
        family,
        *,
        validation_set: list[Any],
        test_set: list[Any],
        budget: int,
        horizon: int,
        algos: Sequence[str],
        config: M.ModelConfig,
        net: M.Ensemble | None = None,
        norm: dict[str, np.ndarray] | None = None,
        info: dict[str, Any] | None = None,
    ):
        self.family = family
        self.validation_set = list(validation_set)
        self.test_set = list(test_set)
        self.budget, self.horizon = int(budget), int(horizon)
        self.algos = tuple(algos)
        self.config = config
        self.net, self.norm = net, norm
        self.info = dict(info or {})
        self.k, self.t_size = len(self.validation_set), len(self.test_set)
        self.theta_width = theta_width(family)
        self._val_index = {theta_key(family, t): i for i, t in enumerate(self.validation_set)}
        self._test_index = {theta_key(family, t): i for i, t in enumerate(self.test_set)}
        self._theta_cache: dict[str, np.ndarray] = {}

    # ----------------------------------------------------------------- shapes
    @property
    def n_inputs(self) -> int:
        return self.k + self.theta_width + 1 + len(self.algos) + 4 + 1

    @property
    def n_outputs(self) -> int:
        return self.k + self.t_size

    @property
    def members(self) -> int:
        return self.config.members

    def index_of(self, theta: Any) -> tuple[str, int]:
        """("validation" | "test", position) of θ in the simulator's sets."""
        key = theta_key(self.family, theta)
        if key in self._val_index:
            return "validation", self._val_index[key]
        if key in self._test_index:
            return "test", self._test_index[key]
        raise UTSDError(
            f"θ={key} is in neither the simulator's validation set nor its test set: a "
            "simulated student has scores on those only"
        )

    # ----------------------------------------------------------------- inputs
    def theta_vec(self, theta: Any) -> np.ndarray:
        key = theta_key(self.family, theta)
        if key not in self._theta_cache:
            self._theta_cache[key] = theta_features(self.family, theta)
        return self._theta_cache[key]

    def spec_vec(self, spec: StudentSpec | None) -> np.ndarray:
        return spec_features(spec, self.algos)

    def inputs(
        self,
        before: np.ndarray | None,
        theta: Any | None,
        t: int,
        spec_vec: np.ndarray,
    ) -> np.ndarray:
        """One input row: a transition's (before, θ, step t), or the initial row (θ None)."""
        if theta is None:
            head = np.zeros(self.k + self.theta_width + 1, dtype=np.float32)
            return np.concatenate([head, spec_vec, [1.0]]).astype(np.float32)
        return np.concatenate(
            [
                M.logit(np.asarray(before, dtype=np.float64)).astype(np.float32),
                self.theta_vec(theta),
                step_feature(t, self.horizon),
                spec_vec,
                [0.0],
            ]
        ).astype(np.float32)

    # ----------------------------------------------------------------- dynamics
    def _draw(self, x: np.ndarray, members: np.ndarray, rngs: Sequence[np.random.Generator]):
        p, q = M.predict(self.net, self.norm, self.config, x, self.k)
        rows = np.arange(len(x))
        p, q = p[members, rows], q[members, rows]
        out = np.stack([M.head_sample(self.config.head, p[i], q[i], r) for i, r in enumerate(rngs)])
        return np.clip(out, 0.0, 1.0)

    def initial(self, spec_vecs: np.ndarray, members: np.ndarray, rngs) -> np.ndarray:
        """Scores (N, K + T) of fresh students with these spec features."""
        x = np.stack([self.inputs(None, None, 0, s) for s in spec_vecs])
        return self._draw(x, members, rngs)

    def step(self, before: np.ndarray, thetas, ts, spec_vecs, members, rngs) -> np.ndarray:
        """Scores (N, K + T) after each student trains on its θ for one budget at step t."""
        x = np.stack(
            [
                self.inputs(b[: self.k], th, t, s)
                for b, th, t, s in zip(before, thetas, ts, spec_vecs)
            ]
        )
        return self._draw(x, members, rngs)

    def mean_step(self, before, thetas, ts, spec_vecs) -> np.ndarray:
        """The ensemble's mean prediction (N, K + T), averaged over members (for fidelity)."""
        x = np.stack(
            [
                self.inputs(b[: self.k], th, t, s)
                for b, th, t, s in zip(before, thetas, ts, spec_vecs)
            ]
        )
        p, q = M.predict(self.net, self.norm, self.config, x, self.k)
        return M.head_mean(self.config.head, p, q).mean(axis=0)

    # ----------------------------------------------------------------- files
    def meta(self) -> dict[str, Any]:
        return {
            "kind": KIND,
            "simulator_format": FORMAT,
            "domain": self.family.name,
            "validation_set": self.validation_set,
            "test_set": self.test_set,
            "budget": self.budget,
            "horizon": self.horizon,
            "algos": list(self.algos),
            "model": M.config_to_json(self.config),
            **self.info,
        }

    def save(self, path: str | Path) -> Path:
        if self.net is None or self.norm is None:
            raise UTSDError("the simulator has not been fitted")
        save_checkpoint(path, M.state_arrays(self.net, self.norm), self.meta())
        return Path(path)


def load_simulator(path: str | Path, family=None) -> Simulator:
    """The simulator saved in ``path``; with ``family``, refused unless it is of that domain."""
    from utsd.domains import make_family

    arrays, meta = load_checkpoint(path)
    if meta.get("kind") != KIND or meta.get("simulator_format") != FORMAT:
        raise UTSDError(f"{path} holds no utsd student simulator (utsd simulator fit --out)")
    try:
        if family is None:
            family = make_family(meta["domain"], **(meta.get("domain_options") or {}))
        elif family.name != meta["domain"]:
            raise UTSDError(
                f"simulator {path} is of domain {meta['domain']!r}, not {family.name!r}"
            )
        config = M.config_from_json(meta["model"])
        extra = {k: v for k, v in meta.items() if k in INFO_KEYS}
        sim = Simulator(
            family,
            validation_set=meta["validation_set"],
            test_set=meta["test_set"],
            budget=meta["budget"],
            horizon=meta["horizon"],
            algos=meta["algos"],
            config=config,
            info=extra,
        )
    except (KeyError, TypeError) as exc:
        raise UTSDError(f"{path}/meta.json is damaged (missing {exc})") from None
    sim.net, sim.norm = M.from_arrays(arrays, sim.n_inputs, sim.n_outputs, config)
    return sim


#: Keys of ``meta.json`` besides the model's own: where the data came from and the fit.
INFO_KEYS = ("domain_options", "provenance", "fit", "support", "seed")


def build_dataset(sim: Simulator, sequences: dict[str, list]) -> Dataset:
    """Inputs and targets of every transition and every sequence's initial state."""
    xs, ys, masks, groups = [], [], [], []
    k, t_size = sim.k, sim.t_size
    spec_cache: dict[str, np.ndarray] = {}
    n_tr = 0
    for g, (_name, rows) in enumerate(sorted(sequences.items())):
        student = rows[0].student
        if student not in spec_cache:
            spec_cache[student] = sim.spec_vec(parse_any_spec(student, sim.family))
        svec = spec_cache[student]

        def target(val, test):
            y = np.zeros(k + t_size, dtype=np.float32)
            m = np.zeros(k + t_size, dtype=np.float32)
            y[:k], m[:k] = val, 1.0
            if t_size and test is not None and len(test) == t_size:
                y[k:], m[k:] = test, 1.0
            return y, m

        if rows[0].step == 1:
            y, m = target(rows[0].validation_before, rows[0].test_before)
            xs.append(sim.inputs(None, None, 0, svec))
            ys.append(y)
            masks.append(m)
            groups.append(g)
        for tr in rows:
            y, m = target(tr.validation_after, tr.test_after)
            xs.append(sim.inputs(tr.validation_before, tr.theta, tr.step, svec))
            ys.append(y)
            masks.append(m)
            groups.append(g)
            n_tr += 1
    return Dataset(
        np.stack(xs), np.stack(ys), np.stack(masks), np.asarray(groups), n_tr, len(sequences)
    )
