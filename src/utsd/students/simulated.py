"""Simulated students: the student backend ``simulator:SIM``.

A simulated student follows a fitted student simulator (``utsd simulator fit``): it starts at
scores drawn for a fresh student of its spec, and every ``learn(θ, B)`` draws its next scores
on the simulator's validation and test sets. ``evaluate`` returns those scores, so the teacher
MDP, PEARL's context, the single-task ablation and every teacher that watches validation scores
run on it unchanged. It has no policy: teachers that need the student's actions or values
(PLR⊥, ACCEL, PAIRED, Minimax) keep real students.

Each student draws one ensemble member for its whole life and its noise from its own
generator, seeded by its spec's seed: the same seed gives the same student, in lockstep or not.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from utsd.domains.base import EnvFamily, Theta
from utsd.errors import UTSDError
from utsd.runtime.seeding import derive_seed
from utsd.students.backends import StudentBackend
from utsd.students.base import Student
from utsd.students.spec import StudentSpec

PREFIX = "simulator"
_LOADED: dict[str, Any] = {}


def simulator_at(path: str, family: EnvFamily | None = None):
    """The simulator saved at ``path`` (loaded once per process)."""
    from utsd.simulator.simulator import load_simulator

    key = str(Path(path).resolve())
    if key not in _LOADED:
        if not Path(path).is_dir():
            raise UTSDError(f"--student-backend simulator:{path}: no such simulator directory")
        _LOADED[key] = load_simulator(path, family)
    sim = _LOADED[key]
    if family is not None and family.name != sim.family.name:
        raise UTSDError(f"simulator {path} is of domain {sim.family.name!r}, not {family.name!r}")
    return sim


class SimulatedPopulation:
    """Students of one spec, one per seed, stepped together by one batched model call."""

    def __init__(self, family: EnvFamily, spec: StudentSpec, seeds: Sequence[int], sim):
        self.family, self.spec, self.sim = family, spec, sim
        self.seeds = [int(s) for s in seeds]
        self.size = len(self.seeds)
        self.rngs = [np.random.default_rng(derive_seed(s, "simulated-student")) for s in self.seeds]
        self.members = np.array([int(r.integers(sim.members)) for r in self.rngs])
        vec = sim.spec_vec(spec)
        self.spec_vecs = np.repeat(vec[None], self.size, axis=0)
        self.scores = sim.initial(self.spec_vecs, self.members, self.rngs)
        self.t = np.zeros(self.size, dtype=np.int64)
        self.steps = np.full(self.size, int(spec.pretrain), dtype=np.int64)

    def learn(self, thetas: Sequence[Theta | None], steps: int) -> np.ndarray:
        """Train every member whose θ is given for one budget; returns the steps each took."""
        if int(steps) != self.sim.budget:
            raise UTSDError(
                f"the simulator was fitted with B = {self.sim.budget} student steps per "
                f"environment; a simulated student cannot train {steps}"
            )
        idx = [i for i, th in enumerate(thetas) if th is not None]
        taken = np.zeros(self.size, dtype=np.int64)
        if not idx:
            return taken
        self.t[idx] += 1
        self.scores[idx] = self.sim.step(
            self.scores[idx],
            [thetas[i] for i in idx],
            self.t[idx],
            self.spec_vecs[idx],
            self.members[idx],
            [self.rngs[i] for i in idx],
        )
        self.steps[idx] += int(steps)
        taken[idx] = int(steps)
        return taken

    def evaluate_member(self, i: int, thetas: Sequence[Theta]) -> np.ndarray:
        out = np.empty(len(thetas))
        k = self.sim.k
        for j, theta in enumerate(thetas):
            where, pos = self.sim.index_of(theta)
            out[j] = self.scores[i, pos if where == "validation" else k + pos]
        return out

    def member(self, i: int) -> SimulatedStudent:
        return SimulatedStudent(self, i)


class SimulatedStudent(Student):
    """Member ``index`` of a :class:`SimulatedPopulation` behind the Student protocol."""

    simulated = True

    def __init__(self, population: SimulatedPopulation, index: int):
        self.population = population
        self.index = index
        self.family = population.family
        self.spec = population.spec.with_seed(population.seeds[index])

    def learn(self, theta: Theta, steps: int) -> int:
        thetas: list[Theta | None] = [None] * self.population.size
        thetas[self.index] = theta
        return int(self.population.learn(thetas, steps)[self.index])

    def evaluate(self, thetas: Sequence[Theta], episodes: int, seed: int) -> np.ndarray:
        return self.population.evaluate_member(self.index, thetas)

    def act(self, obs: np.ndarray) -> np.ndarray:
        raise UTSDError(
            "a simulated student has scores, not a policy: teachers that watch its actions or "
            "values (PLR⊥, ACCEL, PAIRED, Minimax) need real students"
        )

    def rollout(self, thetas, episodes, seed):
        self.act(np.zeros(0))

    @property
    def steps_trained(self) -> int:
        return int(self.population.steps[self.index])

    def save(self, path: str) -> None:
        pop, i = self.population, self.index
        Path(path).mkdir(parents=True, exist_ok=True)
        state = {
            "spec": self.spec.to_string(),
            "member": int(pop.members[i]),
            "t": int(pop.t[i]),
            "steps": int(pop.steps[i]),
            "scores": pop.scores[i].tolist(),
        }
        (Path(path) / "simulated_student.json").write_text(json.dumps(state))


def _parse(name: str) -> str:
    path = name.split(":", 1)[1] if ":" in name else ""
    if not path:
        raise UTSDError("give the simulator's directory: --student-backend simulator:SIM")
    return path


def simulator_backend(name: str) -> StudentBackend:
    """The backend ``simulator:SIM`` for the simulator saved at SIM."""
    path = _parse(name)

    def check(family: EnvFamily, spec: StudentSpec) -> None:
        simulator_at(path, family)

    def make_population(family: EnvFamily, spec: StudentSpec, seeds: Sequence[int]):
        return SimulatedPopulation(family, spec, seeds, simulator_at(path, family))

    def make_student(family: EnvFamily, spec: StudentSpec) -> Student:
        return make_population(family, spec, [spec.seed]).member(0)

    return StudentBackend(
        name,
        check=check,
        make_student=make_student,
        make_population=make_population,
        description="students simulated by a fitted student simulator (utsd simulator fit)",
    )


SIMULATOR_BACKEND = StudentBackend(
    PREFIX,
    check=lambda family, spec: _parse(PREFIX),
    make_student=lambda family, spec: _parse(PREFIX),
    description="simulator:SIM: students simulated by the simulator fitted into SIM",
    bind=simulator_backend,
)
