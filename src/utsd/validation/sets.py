"""Validation sets: construction by method (``validation_set.json``, caching and the run
setting are in :mod:`utsd.validation.store`, the heat-map in :mod:`utsd.validation.plot`).

Methods (the ablation switch ``--validation``):

- ``qd``: MAP-Elites over Θ with reference-policy behaviour measures (:mod:`utsd.validation.qd`);
- ``uniform``: a uniform grid over the teacher's range of θ with about K points (K per axis
  root: n = round(K^(1/d)) points per axis of a d-dimensional Θ), rounded and de-duplicated for
  integer families;
- ``all``: every θ of a small integer family (Bit-Flipping: m = 1..12).

:func:`build_validation_set` also evaluates ``uniform`` and ``all`` sets under the same
reference policies, so their measures, objective, coverage and QD-score in the same behaviour
grid are comparable with the QD set's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from utsd.domains.base import EnvFamily, PolicyFn, Theta
from utsd.errors import UTSDError, unknown_name
from utsd.runtime.seeding import LEGACY_SEEDING, recorded_seeding, seeding_scheme
from utsd.validation.qd import (
    QDConfig,
    ReferenceEvaluator,
    make_archive,
    map_elites,
    measure_space,
    select_elites,
)
from utsd.validation.references import parse_references, train_references

METHODS = ("qd", "uniform", "all")
FORMAT = "utsd.validation_set/1"
FILENAME = "validation_set.json"
#: ``all`` refuses families with more integer θ than this.
MAX_ALL = 4096


def family_signature(family: EnvFamily) -> dict[str, Any]:
    """The family's name and its scalar settings (e.g. Bit-Flipping's n_bits, rest_bits)."""
    settings = {
        k: v
        for k, v in sorted(vars(family).items())
        if not k.startswith("_") and isinstance(v, (bool, int, float, str))
    }
    return {"name": family.name, **settings}


def uniform_thetas(family: EnvFamily, k: int) -> list[Theta]:
    """A uniform grid over the teacher range with round(k^(1/d)) points per axis."""
    if k < 1:
        raise UTSDError(f"validation-set size={k} must be ≥ 1")
    low, high = family.bounds("teacher")
    n = max(1, int(round(k ** (1.0 / family.theta_dim))))
    axes = [
        np.linspace(lo, hi, n) if n > 1 else np.array([(lo + hi) / 2.0])
        for lo, hi in zip(low, high)
    ]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, family.theta_dim)
    if family.integer_theta:
        grid = np.unique(np.round(grid), axis=0)
    return [family.validate(t) for t in grid]


def all_thetas(family: EnvFamily) -> list[Theta]:
    """Every θ in the teacher range of an integer family, in lexicographic order."""
    if not family.integer_theta:
        raise UTSDError(
            f"validation 'all' needs integer θ; {family.name} has continuous θ (use qd or uniform)"
        )
    low, high = family.bounds("teacher")
    axes = [np.arange(int(lo), int(hi) + 1, dtype=float) for lo, hi in zip(low, high)]
    if int(np.prod([len(a) for a in axes])) > MAX_ALL:
        raise UTSDError(
            f"validation 'all': {family.name} has more than {MAX_ALL} θ (use qd or uniform)"
        )
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, family.theta_dim)
    return [family.validate(t) for t in grid]


def set_statistics(
    family: EnvFamily,
    config: QDConfig,
    thetas: Sequence[Theta],
    measures: np.ndarray,
    objective: np.ndarray,
) -> tuple[float, float]:
    """(coverage, QD-score) of a set of θ placed in the behaviour grid (eq. 2 and coverage)."""
    archive = make_archive(family, config, seed=0)
    archive.add(
        np.asarray(thetas, float).reshape(len(thetas), -1),
        np.asarray(objective, float),
        np.asarray(measures, float),
    )
    return float(archive.stats.coverage), float(archive.stats.qd_score)


@dataclass
class ValidationSet:
    """A validation set with how it was built and, where evaluated, its behaviour statistics."""

    method: str
    thetas: list[Theta]
    config: QDConfig
    seed: int
    family: dict[str, Any]
    measure_names: list[str]
    measure_bounds: list[list[float]]
    measures: np.ndarray | None = None
    objective: np.ndarray | None = None
    coverage: float | None = None
    qd_score: float | None = None
    #: ``qd`` only: the whole MAP-Elites archive and its per-iteration statistics.
    archive: dict[str, Any] | None = None
    #: The seeding scheme it was built with (a file without one: the legacy scheme).
    seeding: int = LEGACY_SEEDING

    def to_json(self, family: EnvFamily) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "method": self.method,
            "family": self.family,
            "seed": self.seed,
            "seeding": self.seeding,
            "config": self.config.to_dict(),
            "size": len(self.thetas),
            "thetas": [family.theta_to_json(t) for t in self.thetas],
            "measure_names": list(self.measure_names),
            "measure_bounds": [list(b) for b in self.measure_bounds],
            "measures": None if self.measures is None else np.asarray(self.measures).tolist(),
            "objective": None if self.objective is None else np.asarray(self.objective).tolist(),
            "coverage": self.coverage,
            "qd_score": self.qd_score,
            "archive": self.archive,
        }

    @classmethod
    def from_json(cls, data: Any, family: EnvFamily, source: str) -> ValidationSet:
        """Parse and check a ``validation_set.json`` document against ``family``."""
        if not isinstance(data, Mapping) or data.get("format") != FORMAT:
            raise UTSDError(f"{source} is not a utsd validation set (expected format {FORMAT})")
        expected = family_signature(family)
        if data.get("family") != expected:
            raise UTSDError(
                f"{source} was built for {_describe(data.get('family'))}, but this "
                f"run uses {_describe(expected)}; rebuild it with "
                "`utsd validation-set`"
            )
        try:
            method = data["method"]
            if method not in METHODS:
                raise UTSDError(f"{source} is corrupt: unknown method {method!r}")
            raw = data["thetas"]
            if not isinstance(raw, list) or not raw:
                raise UTSDError(f"{source} is corrupt: it holds no θ")
            try:
                thetas = [family.validate(t, bounds="any") for t in raw]
            except UTSDError as exc:
                raise UTSDError(f"{source} is corrupt: {exc}") from None
            size = data.get("size")
            if size is not None and (
                isinstance(size, bool) or not isinstance(size, int) or size != len(thetas)
            ):
                raise UTSDError(
                    f"{source} is corrupt: it declares size {size!r} but holds {len(thetas)} θ"
                )
            try:
                config = QDConfig.from_dict(data["config"])
            except UTSDError as exc:
                raise UTSDError(f"{source} is corrupt: {exc}") from None
            names = measure_space(family, config)[0]
            if list(data["measure_names"]) != names:
                raise UTSDError(
                    f"{source} describes θ by {data['measure_names']}, but "
                    f"{family.name} now measures {names}; "
                    "rebuild it with `utsd validation-set`"
                )
            k = len(thetas)
            measures = objective = None
            if data.get("measures") is not None:
                measures = np.asarray(data["measures"], dtype=float)
                if measures.shape != (k, len(names)):
                    raise UTSDError(
                        f"{source} is corrupt: measures have shape "
                        f"{measures.shape}, expected ({k}, {len(names)})"
                    )
            if data.get("objective") is not None:
                objective = np.asarray(data["objective"], dtype=float)
                if objective.shape != (k,):
                    raise UTSDError(
                        f"{source} is corrupt: objective has {objective.size} values for {k} θ"
                    )
            return cls(
                method=method,
                thetas=thetas,
                config=config,
                seed=int(data["seed"]),
                family=expected,
                measure_names=list(data["measure_names"]),
                measure_bounds=[list(map(float, b)) for b in data["measure_bounds"]],
                measures=measures,
                objective=objective,
                coverage=_opt_float(data.get("coverage")),
                qd_score=_opt_float(data.get("qd_score")),
                archive=data.get("archive"),
                seeding=recorded_seeding(data, source),
            )
        except UTSDError:
            raise
        except (KeyError, TypeError, ValueError) as exc:  # missing keys, non-numeric values
            raise UTSDError(f"{source} is corrupt ({type(exc).__name__}: {exc})") from None


def _opt_float(value: Any) -> float | None:
    return None if value is None else float(value)


def _describe(signature: Any) -> str:
    if not isinstance(signature, Mapping):
        return "an unknown family"
    rest = ", ".join(f"{k}={v}" for k, v in signature.items() if k != "name")
    return f"{signature.get('name')}({rest})"


def build_validation_set(
    family: EnvFamily,
    method: str = "qd",
    config: QDConfig | None = None,
    seed: int = 0,
    progress: bool = False,
    policies: Sequence[PolicyFn] | None = None,
) -> ValidationSet:
    """Train the reference policies, select θ by ``method`` and describe them in the grid.

    ``policies`` replaces the trained references (e.g. to build several methods' sets under the
    same ones); ``config.references`` is then only recorded, not trained.
    """
    if method not in METHODS:
        raise unknown_name("validation method", method, METHODS)
    config = (config or QDConfig()).for_family(family)
    names, bounds = measure_space(family, config)
    make_archive(family, config, seed)  # a grid that does not fit the measures fails here
    # uniform and all are fixed by the family: fail on a bad family before training anything
    if method == "all":
        thetas = all_thetas(family)
    elif method == "uniform":
        thetas = uniform_thetas(family, config.size)
    refs = parse_references(config.references)
    train = policies is None
    total = (sum(r.steps for r in refs) if train else 0) + (
        config.iterations if method == "qd" else 0
    )
    with tqdm(
        total=total,
        desc=f"validation set ({method})",
        unit="step",
        disable=not progress,
        leave=False,
    ) as bar:
        if train:
            policies = train_references(
                family, refs, seed, config.chunk, on_progress=lambda n: bar.update(n)
            )
        evaluate = ReferenceEvaluator(
            family, policies, config.episodes, config.eval_seed, config.difficulty
        )
        archive = None
        if method == "qd":

            def tick(row: dict[str, Any]) -> None:
                bar.update(1)
                bar.set_postfix(coverage=f"{row['coverage']:.3f}", qd=f"{row['qd_score']:.2f}")

            result = map_elites(family, evaluate, config, seed, on_iteration=tick)
            found = result.thetas, result.objective, result.measures
            idx = select_elites(*found, config.size, bounds)
            thetas = [family.validate(t) for t in result.thetas[idx]]
            measures, objective = result.measures[idx], result.objective[idx]
            order = np.lexsort(tuple(result.thetas.T[::-1]))
            archive = {
                "thetas": [family.theta_to_json(t) for t in result.thetas[order]],
                "measures": result.measures[order].tolist(),
                "objective": result.objective[order].tolist(),
                "coverage": result.coverage,
                "qd_score": result.qd_score,
                "unique_evaluations": evaluate.unique_evaluations,
                "history": result.history,
            }
        else:
            objective, measures, _ = evaluate(np.stack(thetas))
    coverage, qd_score = set_statistics(family, config, thetas, measures, objective)
    return ValidationSet(
        method=method,
        thetas=thetas,
        config=config,
        seed=int(seed),
        family=family_signature(family),
        measure_names=names,
        measure_bounds=[list(map(float, b)) for b in bounds],
        measures=np.asarray(measures),
        objective=np.asarray(objective),
        coverage=coverage,
        qd_score=qd_score,
        archive=archive,
        seeding=seeding_scheme(),
    )


def explicit_thetas(family: EnvFamily, thetas: Any) -> list[Theta]:
    """A validation set given as a list of θ, each checked against the family."""
    if not thetas:
        raise UTSDError("the validation set is empty")
    return [family.validate(t, bounds="any") for t in thetas]
