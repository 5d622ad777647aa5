"""N teacher MDPs stepped in lockstep over a population of batched students.

Member i of a :class:`~utsd.students.batched_core.BatchedPopulation` is the student of teacher
MDP i.
One :meth:`VecTeacherMDP.step` trains every still-running member on its own θ in one batched
``learn`` call, then measures each member exactly as :class:`~utsd.teacher_mdp.TeacherMDP`
does (validation + test in one batched rollout on the fixed ``eval_seed`` episodes), with the
same info, reward, termination and truncation (:func:`~utsd.teacher_mdp.step_info`,
:func:`~utsd.teacher_mdp.step_outcome`). A finished MDP's member is no longer trained; its
entries keep their last values until :meth:`reset`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from utsd.domains.base import EnvFamily, Theta
from utsd.errors import UTSDError
from utsd.runtime.memory import trim_heap
from utsd.students.batched_core import BatchedPopulation
from utsd.teacher_mdp import TeacherMDP, TeacherMDPConfig, step_info
from utsd.validation.encoding import is_competent


class VecTeacherMDP:
    """``population.size`` teacher MDPs sharing one validation set and configuration."""

    def __init__(
        self,
        family: EnvFamily,
        population: BatchedPopulation,
        validation_set: Sequence[Theta],
        config: TeacherMDPConfig | None = None,
        test_set: Sequence[Theta] | None = None,
    ):
        self.family = family
        self.population = population
        self.num_envs = population.size
        # One single MDP supplies the validated sets, spaces and the measurement rule.
        self._mdp = TeacherMDP(family, None, validation_set, config, test_set)
        self.config = self._mdp.config
        self.observation_space = self._mdp.observation_space
        self.action_space = self._mdp.action_space
        self.t = np.zeros(self.num_envs, dtype=np.int64)
        self.done = np.zeros(self.num_envs, dtype=bool)
        self.competent = np.zeros(self.num_envs, dtype=bool)
        self.sequences: list[list[Theta]] = [[] for _ in range(self.num_envs)]
        self._obs = np.zeros((self.num_envs, self.observation_space.shape[0]), dtype=np.float32)

    @property
    def mdp(self) -> TeacherMDP:
        """The single teacher MDP whose validation/test sets and config every member shares."""
        return self._mdp

    def _measure(self, i: int) -> tuple[np.ndarray, dict[str, Any], tuple | None]:
        student = self.population.member(i)
        t = int(self.t[i])
        enc, test, outcome = self._mdp.measure_state(student, t, bool(self.competent[i]))
        self.competent[i] = self.competent[i] or is_competent(enc, self.config.epsilon)
        return enc, step_info(t, self.sequences[i], enc, test, student.steps_trained), outcome

    def reset(self) -> tuple[np.ndarray, list[dict[str, Any]]]:
        """Measure every member as it is now and start every MDP at t = 0."""
        self.t[:] = 0
        self.done[:] = False
        self.competent[:] = False
        self.sequences = [[] for _ in range(self.num_envs)]
        infos = []
        for i in range(self.num_envs):
            self._obs[i], info, _ = self._measure(i)
            infos.append(info)
        return self._obs.copy(), infos

    def step(
        self, actions: Sequence[Any]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """One teacher action per MDP (ignored for finished MDPs); returns
        (obs, rewards, terminated, truncated, infos), each with one entry per MDP."""
        if len(actions) != self.num_envs:
            raise UTSDError(f"expected {self.num_envs} teacher actions, got {len(actions)}")
        running = np.flatnonzero(~self.done)
        thetas: list[Theta | None] = [None] * self.num_envs
        for i in running:
            thetas[i] = self.family.decode(actions[i])
            self.sequences[i].append(thetas[i])
        self.population.learn(thetas, self.config.budget)
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in running:
            self.t[i] += 1
            self._obs[i], infos[i], (rewards[i], terminated[i], truncated[i]) = self._measure(i)
            self.done[i] = terminated[i] or truncated[i]
        trim_heap()  # a step's freed arrays go back to the system (runtime/memory.py)
        return self._obs.copy(), rewards, terminated, truncated, infos
