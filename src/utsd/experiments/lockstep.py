"""Lockstep teaching: many training sequences with one batched-student population.

:func:`teach_lockstep` gives each member of a population its own teacher and steps all their
teacher MDPs together; :func:`collect_lockstep` uses it for a learning teacher's training
episodes, and ``utsd compare`` for held-out runs (``lockstep_runs``).

``collect_lockstep`` gives each member of a
:class:`~utsd.students.batched_core.BatchedPopulation` its own teacher actor (a copy of the
teacher's acting policy, from ``policy_state``, with its own context and exploration seed) and
steps all their teacher MDPs together through
:class:`~utsd.vec_teacher_mdp.VecTeacherMDP`: one batched ``learn`` trains every running member
on the θ its actor chose. Each member's episode comes back exactly as a worker process returns
it (a ``summary.json``-style dict and the actor's ``episode_record``), so the train-teacher loop
learns from it the same way.

Students an actor builds for itself in ``begin`` (PAIRED's antagonists, through
``ctx.make_student``) come from a :class:`CompanionPool`: after every actor has begun they
become one batched population of the same spec, and each step the companions the actors will
train (``Teacher.companion_training``) are trained together in one batched ``learn`` before
the actors observe it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from utsd.domains.base import EnvFamily, PolicyFn, Theta
from utsd.errors import UTSDError
from utsd.experiments.run import SequenceRecord, teaching_context
from utsd.runtime.seeding import derive_seed
from utsd.students.backends import get_backend
from utsd.students.base import Student
from utsd.students.batched import BatchedPopulation, BatchedStudent, make_population
from utsd.students.spec import StudentSpec
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import Teacher, make_teacher
from utsd.teachers.base import Transition
from utsd.vec_teacher_mdp import VecTeacherMDP


class CompanionPool:
    """The extra students the actors of one lockstep batch build, trained as one population.

    ``make(seed)`` hands out a :class:`CompanionStudent` (usable once :meth:`build` has made
    the population of every seed handed out); :meth:`train_together` trains several companions
    on their own θ in one batched ``learn`` and records it, so that each companion's own
    ``learn`` call for that θ and budget returns the steps without training again.
    """

    def __init__(self, family: EnvFamily, spec: StudentSpec):
        self.family = family
        self.spec = spec
        self.seeds: list[int] = []
        self.population: BatchedPopulation | None = None

    def make(self, seed: int) -> CompanionStudent:
        if self.population is not None:
            raise UTSDError("lockstep companion students must be built in the teacher's begin()")
        self.seeds.append(int(seed))
        return CompanionStudent(self, len(self.seeds) - 1)

    def build(self) -> None:
        """Create the population of every companion handed out so far (none: nothing)."""
        if self.seeds and self.population is None:
            self.population = make_population(self.family, self.spec, self.seeds)

    def member(self, index: int) -> BatchedStudent:
        if self.population is None:
            raise UTSDError("a lockstep companion student was used before its batch was built")
        return self.population.member(index)

    def train_together(self, jobs: Sequence[tuple[Student, Theta, int]]) -> None:
        """Train this pool's companions among ``jobs`` ((student, θ, steps) each) together, one
        batched ``learn`` per distinct budget; other students are left to train themselves."""
        mine = [
            (s, theta, int(steps))
            for s, theta, steps in jobs
            if isinstance(s, CompanionStudent) and s.pool is self
        ]
        if not mine:
            return
        for steps in sorted({steps for _, _, steps in mine}):
            thetas: list[Theta | None] = [None] * len(self.seeds)
            group = [(s, theta) for s, theta, n in mine if n == steps]
            for s, theta in group:
                thetas[s.index] = theta
            taken = self.population.learn(thetas, steps)
            for s, theta in group:
                s._trained = (self.family.theta_to_json(theta), steps, int(taken[s.index]))


class CompanionStudent(Student):
    """Member ``index`` of a :class:`CompanionPool`, behind the Student protocol."""

    def __init__(self, pool: CompanionPool, index: int):
        self.pool = pool
        self.index = index
        self.family = pool.family
        self.spec = pool.spec.with_seed(pool.seeds[index])
        #: (θ as JSON, steps, steps taken) of training already done by ``train_together``.
        self._trained: tuple[Any, int, int] | None = None

    def learn(self, theta: Theta, steps: int) -> int:
        done, self._trained = self._trained, None
        if done is not None and done[1] == steps and done[0] == self.family.theta_to_json(theta):
            return done[2]
        return self.pool.member(self.index).learn(theta, steps)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.pool.member(self.index).act(obs)

    def policy(self) -> PolicyFn:
        return self.pool.member(self.index).policy()

    has_value = True

    def value(self, obs: np.ndarray) -> np.ndarray:
        return self.pool.member(self.index).value(obs)

    @property
    def steps_trained(self) -> int:
        return self.pool.member(self.index).steps_trained

    def save(self, path: str) -> None:
        self.pool.member(self.index).save(path)


def population_of(family: EnvFamily, spec: StudentSpec, seeds: list[int], backend: str):
    """The students of ``spec``, one per seed, trained together by ``backend``'s population."""
    if backend == "batched":
        return make_population(family, spec, seeds)
    impl = get_backend(backend)
    if impl.make_population is None:
        raise UTSDError(f"student backend {backend!r} cannot train students in lockstep")
    impl.check(family, spec)
    return impl.make_population(family, spec, seeds)


def teach_lockstep(
    family: EnvFamily,
    spec: StudentSpec,
    student_seeds: Sequence[int],
    make_actor: Callable[[int], Teacher],
    episode_seeds: Sequence[int],
    mdp_config: TeacherMDPConfig,
    validation_set: Sequence[Theta],
    on_step: Callable[[int, dict[str, Any]], None] | None = None,
    backend: str = "batched",
) -> list[tuple[dict[str, Any], Teacher]]:
    """One teacher episode per member, all students of ``spec`` trained together by the
    population of student backend ``backend`` (``batched``, or ``simulator:SIM``).

    Member i's student has seed ``student_seeds[i]`` and is taught by ``make_actor(i)`` with
    run seed ``episode_seeds[i]``; ``on_step(i, row)`` gets each of its steps as it happens.
    Returns each member's (summary, teacher) after the teacher's ``end``.
    """
    population = population_of(family, spec, list(student_seeds), backend)
    vmdp = VecTeacherMDP(family, population, validation_set, mdp_config)
    obs, infos = vmdp.reset()
    n = population.size
    actors, records = [], []
    companions = CompanionPool(family, spec)
    for i in range(n):
        actor = make_actor(i)
        student = population.member(i)
        # A second student of the same spec (PAIRED's antagonist) joins the companion pool.
        actor.begin(teaching_context(family, student, vmdp.mdp, episode_seeds[i], companions.make))
        actors.append(actor)
        records.append(
            SequenceRecord(family, actor, student, vmdp.mdp, episode_seeds[i], obs[i], infos[i])
        )
    companions.build()
    terminated = np.zeros(n, dtype=bool)
    done = np.zeros(n, dtype=bool)
    last_infos = list(infos)
    while not done.all():
        actions = [actors[i].act(obs[i], last_infos[i]) if not done[i] else 0 for i in range(n)]
        running = np.flatnonzero(~done)
        next_obs, rewards, term, trunc, step_infos = vmdp.step(actions)
        companions.train_together(
            [
                (s, vmdp.sequences[i][-1], steps)
                for i in running
                for s, steps in actors[i].companion_training(vmdp.sequences[i][-1])
            ]
        )
        for i in running:
            actors[i].observe(
                Transition(
                    obs[i],
                    actions[i],
                    float(rewards[i]),
                    next_obs[i],
                    bool(term[i]),
                    bool(trunc[i]),
                    step_infos[i],
                )
            )
            row = records[i].add(next_obs[i], float(rewards[i]), step_infos[i])
            if on_step is not None:
                on_step(int(i), row)
            last_infos[i] = step_infos[i]
            terminated[i] = term[i]
            done[i] = term[i] or trunc[i]
        obs = next_obs
    return [
        (records[i].summary(bool(terminated[i]), obs[i], last_infos[i], actors[i].end()), actors[i])
        for i in range(n)
    ]


def collect_lockstep(
    family: EnvFamily,
    teacher_name: str,
    teacher_options: dict[str, Any],
    policy_state: Any,
    spec: StudentSpec,
    student_seeds: Sequence[int],
    episode_seeds: Sequence[int],
    mdp_config: TeacherMDPConfig,
    validation_set: Sequence[Theta],
    backend: str = "batched",
) -> list[tuple[dict[str, Any], Any]]:
    """One training episode per seed for actors of a learning teacher's acting policy, all
    students of ``spec`` trained together: each member's (summary with its ``transitions``,
    episode record)."""

    def make_actor(i: int) -> Teacher:
        actor = make_teacher(teacher_name, family, **teacher_options)
        actor.load_policy_state(policy_state, derive_seed(episode_seeds[i], "actions"))
        actor.training = True
        return actor

    rows: list[list[dict[str, Any]]] = [[] for _ in student_seeds]
    results = teach_lockstep(
        family,
        spec,
        student_seeds,
        make_actor,
        episode_seeds,
        mdp_config,
        validation_set,
        on_step=lambda i, row: rows[i].append(row),
        backend=backend,
    )
    return [
        ({**summary, "transitions": rows[i]}, actor.episode_record())
        for i, (summary, actor) in enumerate(results)
    ]
