"""Lockstep collection: one learning teacher's episodes with a whole batched-student population.

``collect_lockstep`` gives each member of a
:class:`~utsd.students.batched_core.BatchedPopulation` its own teacher actor (a copy of the
teacher's acting policy, from ``policy_state``, with its own context and exploration seed) and
steps all their teacher MDPs together through
:class:`~utsd.vec_teacher_mdp.VecTeacherMDP`: one batched ``learn`` trains every running member
on the θ its actor chose. Each member's episode comes back exactly as a worker process returns
it (a ``summary.json``-style dict and the actor's ``episode_record``), so the train-teacher loop
learns from it the same way.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from utsd.domains.base import EnvFamily, Theta
from utsd.experiments.run import SequenceRecord, teaching_context
from utsd.runtime.seeding import derive_seed
from utsd.students import make_student
from utsd.students.batched import make_population
from utsd.students.spec import StudentSpec
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import make_teacher
from utsd.teachers.base import Transition
from utsd.vec_teacher_mdp import VecTeacherMDP


def collect_lockstep(family: EnvFamily, teacher_name: str, teacher_options: dict[str, Any],
                     policy_state: Any, spec: StudentSpec, student_seeds: Sequence[int],
                     episode_seeds: Sequence[int], mdp_config: TeacherMDPConfig,
                     validation_set: Sequence[Theta]) -> list[tuple[dict[str, Any], Any]]:
    """One teacher episode per seed, all students of ``spec`` trained together."""
    population = make_population(family, spec, list(student_seeds))
    vmdp = VecTeacherMDP(family, population, validation_set, mdp_config)
    obs, infos = vmdp.reset()
    n = population.size
    actors, records = [], []
    for i in range(n):
        actor = make_teacher(teacher_name, family, **teacher_options)
        actor.load_policy_state(policy_state, derive_seed(episode_seeds[i], "actions"))
        actor.training = True
        student = population.member(i)
        # A second student of the same spec (PAIRED's antagonist) is a plain SB3 student.
        actor.begin(teaching_context(family, student, vmdp.mdp, episode_seeds[i],
                                     lambda s: make_student(family, spec.with_seed(s))))
        actors.append(actor)
        records.append(SequenceRecord(family, actor, student, vmdp.mdp, episode_seeds[i],
                                      obs[i], infos[i]))
    terminated = np.zeros(n, dtype=bool)
    done = np.zeros(n, dtype=bool)
    last_infos = list(infos)
    while not done.all():
        actions = [actors[i].act(obs[i], last_infos[i]) if not done[i] else 0 for i in range(n)]
        next_obs, rewards, term, trunc, step_infos = vmdp.step(actions)
        for i in np.flatnonzero(~done):
            actors[i].observe(Transition(obs[i], actions[i], float(rewards[i]), next_obs[i],
                                         bool(term[i]), bool(trunc[i]), step_infos[i]))
            records[i].add(next_obs[i], float(rewards[i]), step_infos[i])
            last_infos[i] = step_infos[i]
            terminated[i] = term[i]
            done[i] = term[i] or trunc[i]
        obs = next_obs
    out = []
    for i in range(n):
        summary = records[i].summary(bool(terminated[i]), obs[i], last_infos[i], actors[i].end())
        out.append((summary, actors[i].episode_record()))
    return out
