"""MAP-Elites over Θ for the validation set (paper §"Student Policy Encoding", Algorithm 2).

Solutions are environment parameters θ in the teacher's range; the measures m(θ, π) are the
family's behaviour descriptors (:meth:`EnvFamily.behavior`) of a set of reference student
policies in θ, averaged over the policies; the objective f(θ, π) is the informativeness of θ,
the spread of the references' normalized scores (:func:`informativeness`). With
``QDConfig(difficulty=True)`` one more measure, the best reference's score on θ
(:func:`best_reference_score`), separates tasks that look alike in averaged behaviour but differ
in how hard they are. A pyribs
``GridArchive`` over the measure space, a ``GaussianEmitter`` over Θ and a ``Scheduler`` run the
ask/tell loop; the archive's elites, thinned to at most K by :func:`select_elites`, are the
validation set. Families with integer θ (Bit-Flipping's m) are searched in the continuous box
and every asked solution is clipped and rounded before it is evaluated
(:func:`solutions_to_thetas`), so each cell holds one integer θ and elites are de-duplicated.

Everything is deterministic for a seed: the archive and emitter generators, the reference
students and every θ's evaluation episodes (seeded by θ itself, so a θ scores the same whichever
batch asked for it) derive from it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from utsd.domains.base import EnvFamily, PolicyFn

if TYPE_CHECKING:
    from ribs.archives import GridArchive
from utsd.errors import UTSDError
from utsd.runtime.seeding import derive_seed


@dataclass(frozen=True)
class QDConfig:
    """Settings of the QD validation-set builder (defaults: about a minute on 2 CPU cores)."""

    size: int = 6  # K, the most environments the validation set keeps
    iterations: int = 30  # MAP-Elites ask/tell rounds
    batch_size: int = 8  # θ asked per round
    grid: tuple[int, ...] | None = None  # archive cells per measure (None: 10 per measure)
    sigma: float = 0.25  # Gaussian emitter step, as a fraction of each θ range
    episodes: int = 30  # evaluation episodes per θ and reference policy
    references: tuple[str, ...] = ()  # SPEC@STEPS reference students (): the domain's
    chunk: int = 1000  # steps per Domain-Randomized task when training them
    eval_seed: int = 2024  # root of the per-θ evaluation seeds
    difficulty: bool | None = None  # add the best reference score as a measure (None: domain's)

    def __post_init__(self) -> None:
        for key in ("size", "iterations", "batch_size", "episodes", "chunk"):
            val = getattr(self, key)
            if not isinstance(val, (int, np.integer)) or isinstance(val, bool) or val < 1:
                raise UTSDError(f"validation-set {key}={val!r} must be a positive integer")
        if self.grid is not None and (
            not self.grid or any(not isinstance(g, (int, np.integer)) or g < 1 for g in self.grid)
        ):
            raise UTSDError(f"validation-set grid={self.grid!r} must be positive cell counts")
        if self.difficulty is not None:
            if not isinstance(self.difficulty, (bool, np.bool_)):
                raise UTSDError(
                    f"validation-set difficulty={self.difficulty!r} must be true or false"
                )
            object.__setattr__(self, "difficulty", bool(self.difficulty))
        if not 0.0 < float(self.sigma) <= 1.0:
            raise UTSDError(f"validation-set sigma={self.sigma!r} must lie in (0, 1]")
        if self.grid is not None:
            object.__setattr__(self, "grid", tuple(int(g) for g in self.grid))
        object.__setattr__(self, "references", tuple(str(r) for r in self.references))

    def for_family(self, family: EnvFamily) -> QDConfig:
        """This config with the domain's settings where it leaves them open: its reference
        students (``family.defaults().references``) and whether to add the difficulty measure
        (``qd: {difficulty: ...}`` in the domain's ``family.yaml``, else no)."""
        defaults = family.defaults()
        config = self
        if config.difficulty is None:
            wanted = bool(defaults.qd.get("difficulty", False))
            config = dataclasses.replace(config, difficulty=wanted)
        if config.references:
            return config
        refs = tuple(defaults.references)
        if not refs:
            raise UTSDError(
                f"{family.name}: no reference students for the QD validation set; "
                "give them (SPEC@STEPS) or list them under references in the "
                "domain's family.yaml"
            )
        return dataclasses.replace(config, references=refs)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["grid"] = None if self.grid is None else list(self.grid)
        d["references"] = list(self.references)
        if not self.difficulty:  # sets built before the option keep their files and cache keys
            del d["difficulty"]
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> QDConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise UTSDError(
                f"unknown validation-set key(s) {', '.join(unknown)}; valid keys: "
                f"{', '.join(sorted(names))}"
            )
        clean = dict(data)
        # a stored config was resolved for its family; files from before the option lack it
        clean.setdefault("difficulty", False)
        for key in ("grid", "references"):
            if clean.get(key) is not None:
                clean[key] = tuple(clean[key])
        return cls(**clean)


def informativeness(scores: np.ndarray) -> np.ndarray:
    """QD objective f(θ) = std over reference policies of their normalized scores on θ.

    ``scores`` has shape (policies, θ). An environment every reference solves, or every
    reference fails, scores the same for a novice and an expert and tells the teacher nothing
    about where a student is on its learning curve; one whose score differs across training
    stages separates them. Scores lie in [0, 1], so f ∈ [0, 0.5] and empty cells (f = 0 in the
    paper's QD-score, eq. 2) are never better than a filled one.
    """
    return np.asarray(scores, dtype=float).std(axis=0)


#: The behaviour measure that ``QDConfig(difficulty=True)`` adds to the family's own.
BEST_SCORE = "best reference score"


def best_reference_score(scores: np.ndarray) -> np.ndarray:
    """Difficulty measure of θ: the highest normalized score any reference policy reaches on it.

    ``scores`` has shape (policies, θ); the result lies in [0, 1]. The paper's examples of QD
    measures include "how long the agent takes to learn a task" (§"Quality Diversity"): with
    references at increasing stages of training, a task the least trained ones already solve
    scores 1 and one that even the most trained reference fails scores near 0. It tells apart
    tasks whose averaged behaviour is the same, where the references all run out of steps, but
    whose difficulty is not (Bit-Flipping's m = 10, 11 and 12; docs/results.md, "QD validation
    set"), so the hardest tasks get cells, and a chance to enter the set, of their own.
    """
    return np.asarray(scores, dtype=float).max(axis=0)


def measure_space(family: EnvFamily, config: QDConfig) -> tuple[list[str], list[tuple]]:
    """(names, bounds) of the archive's behaviour measures: the family's, then
    :data:`BEST_SCORE` in [0, 1] where ``config.difficulty``."""
    names, bounds = list(family.measure_names), [tuple(b) for b in family.measure_bounds]
    if config.difficulty:
        names.append(BEST_SCORE)
        bounds.append((0.0, 1.0))
    return names, bounds


def solutions_to_thetas(family: EnvFamily, solutions: np.ndarray) -> np.ndarray:
    """Map emitter solutions to valid θ: clip to the teacher range, round integer families."""
    low, high = family.bounds("teacher")
    thetas = np.clip(np.asarray(solutions, dtype=float).reshape(-1, family.theta_dim), low, high)
    return np.round(thetas) if family.integer_theta else thetas


def theta_seed(eval_seed: int, theta: np.ndarray) -> int:
    """The evaluation seed of one θ: a function of θ, not of the batch it was asked in."""
    words = np.asarray(theta, dtype=np.float64).view(np.uint32).tolist()
    return derive_seed(eval_seed, *words)


class ReferenceEvaluator:
    """Objective and measures of θ under the reference policies, cached per θ."""

    def __init__(
        self,
        family: EnvFamily,
        policies: Sequence[PolicyFn],
        episodes: int,
        eval_seed: int,
        difficulty: bool = False,
    ):
        if len(policies) < 2:
            raise UTSDError("the QD objective needs at least two reference policies")
        self.family, self.policies = family, list(policies)
        self.episodes, self.eval_seed, self.difficulty = episodes, eval_seed, difficulty
        self._cache: dict[bytes, tuple[float, np.ndarray, np.ndarray]] = {}

    @property
    def unique_evaluations(self) -> int:
        return len(self._cache)

    def _evaluate_one(self, theta: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        seed = theta_seed(self.eval_seed, theta)
        results = [self.family.rollout(p, [theta], self.episodes, seed) for p in self.policies]
        scores = np.array([self.family.score(r)[0] for r in results])
        measures = np.mean([self.family.behavior(r)[0] for r in results], axis=0)
        if self.difficulty:
            measures = np.append(measures, best_reference_score(scores[:, None]))
        return float(informativeness(scores[:, None])[0]), measures, scores

    def __call__(self, thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(objective (N,), measures (N, k), scores (policies, N)) for θ of shape (N, d)."""
        out = []
        for theta in np.asarray(thetas, dtype=float):
            key = theta.tobytes()
            if key not in self._cache:
                self._cache[key] = self._evaluate_one(theta)
            out.append(self._cache[key])
        objective = np.array([o[0] for o in out])
        measures = np.stack([o[1] for o in out])
        scores = np.stack([o[2] for o in out], axis=1)
        return objective, measures, scores


@dataclass
class QDResult:
    """The final MAP-Elites archive (one row per elite) and per-iteration statistics."""

    thetas: np.ndarray
    objective: np.ndarray
    measures: np.ndarray
    history: list[dict[str, Any]] = field(default_factory=list)

    @property
    def coverage(self) -> float:
        return float(self.history[-1]["coverage"]) if self.history else 0.0

    @property
    def qd_score(self) -> float:
        return float(self.history[-1]["qd_score"]) if self.history else 0.0


#: Archive cells per behaviour measure when the config does not set a grid.
DEFAULT_CELLS = 10


def grid_dims(grid: Sequence[int] | None, n_measures: int) -> tuple[int, ...]:
    """The archive's cells per measure: ``grid``, or :data:`DEFAULT_CELLS` for each measure."""
    return tuple(grid) if grid else (DEFAULT_CELLS,) * n_measures


def make_archive(family: EnvFamily, config: QDConfig, seed: int) -> GridArchive:
    """A grid archive over the behaviour-measure bounds (:func:`measure_space`)."""
    # pyribs pulls in scikit-learn and joblib; import it only where an archive is built.
    from ribs.archives import GridArchive

    names, bounds = measure_space(family, config)
    dims = grid_dims(config.grid, len(bounds))
    if len(dims) != len(bounds):
        raise UTSDError(
            f"validation-set grid has {len(dims)} dimension(s) but {family.name} has "
            f"{len(bounds)} behaviour measure(s) here: {', '.join(names)}"
        )
    return GridArchive(
        solution_dim=family.theta_dim, dims=dims, ranges=bounds, qd_score_offset=0.0, seed=seed
    )


def map_elites(
    family: EnvFamily,
    evaluate: Callable[[np.ndarray], tuple],
    config: QDConfig,
    seed: int,
    on_iteration: Callable[[dict[str, Any]], None] | None = None,
) -> QDResult:
    """Run MAP-Elites (pyribs ask/tell) over Θ; return the elites and coverage/QD-score per round.

    Coverage = occupied cells / all cells and QD-score = Σ f over elites (eq. 2); MAP-Elites
    never empties a cell or lowers its objective, so both are non-decreasing over rounds.
    """
    from ribs.emitters import GaussianEmitter
    from ribs.schedulers import Scheduler

    low, high = family.bounds("teacher")
    archive = make_archive(family, config, derive_seed(seed, "archive"))
    emitter = GaussianEmitter(
        archive,
        sigma=config.sigma * (high - low),
        x0=(low + high) / 2.0,
        bounds=list(zip(low, high)),
        batch_size=config.batch_size,
        seed=derive_seed(seed, "emitter"),
    )
    scheduler = Scheduler(archive, [emitter])
    history: list[dict[str, Any]] = []
    for it in range(1, config.iterations + 1):
        thetas = solutions_to_thetas(family, scheduler.ask())
        objective, measures, _ = evaluate(thetas)
        scheduler.tell(objective, measures)
        stats = archive.stats
        row = {
            "iteration": it,
            "evaluations": it * config.batch_size,
            "elites": int(stats.num_elites),
            "coverage": float(stats.coverage),
            "qd_score": float(stats.qd_score),
        }
        history.append(row)
        if on_iteration is not None:
            on_iteration(row)
    data = archive.data()
    return QDResult(
        solutions_to_thetas(family, data["solution"]),
        np.asarray(data["objective"], float),
        np.asarray(data["measures"], float),
        history,
    )


def select_elites(
    thetas: np.ndarray,
    objective: np.ndarray,
    measures: np.ndarray,
    k: int,
    measure_bounds: Sequence[tuple[float, float]],
) -> np.ndarray:
    """Indices of at most ``k`` distinct elites, spread over the behaviour space, sorted by θ.

    Duplicated θ keep their most informative copy. When more than ``k`` remain, farthest-point
    selection in the normalized measure space keeps the set diverse: start from the most
    informative elite, then repeatedly add the elite farthest from those chosen (ties: higher
    objective, then smaller θ). Taking the k most informative elites instead would drop the
    extremes of behaviour (tasks every reference solves or every one fails), which the teacher
    needs to see to know when a student is competent everywhere.
    """
    thetas = np.asarray(thetas, float).reshape(len(objective), -1)
    order = np.lexsort((-np.asarray(objective),) + tuple(thetas.T[::-1]))
    best: dict[bytes, int] = {}
    for i in order:  # θ ascending; within a θ the highest objective comes first
        best.setdefault(thetas[i].tobytes(), int(i))
    idx = np.array(sorted(best.values(), key=lambda i: tuple(thetas[i])), dtype=int)
    if len(idx) > k:
        lo = np.array([b[0] for b in measure_bounds], float)
        span = np.array([b[1] - b[0] for b in measure_bounds], float)
        pts = (np.asarray(measures, float)[idx] - lo) / span
        obj = np.asarray(objective, float)[idx]
        # idx is θ-sorted, so argmax over (value, then lower position) breaks ties by θ.
        chosen = [int(np.argmax(obj))]
        dist = np.linalg.norm(pts - pts[chosen[0]], axis=1)
        while len(chosen) < k:
            dist[chosen] = -1.0  # never re-pick, even where elites share a measure vector
            cand = np.flatnonzero(dist == dist.max())
            nxt = int(cand[np.argmax(obj[cand])])
            chosen.append(nxt)
            dist = np.minimum(dist, np.linalg.norm(pts - pts[nxt], axis=1))
        idx = idx[sorted(chosen)]
    return idx
