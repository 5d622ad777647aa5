"""The teacher MDP ⟨S, A, T, R, H⟩ of UTSD as a ``gymnasium.Env``.

- state: Enc(π_t), the student's normalized scores on the validation set (eq. 4);
- action: the family's teacher action, decoded to the next training environment θ_t;
- transition: the student trains on θ_t for the per-step budget B, then is re-encoded;
- reward: :func:`utsd.validation.encoding.teacher_reward` (eq. 5, normalized);
- termination: every validation score ≥ 1 − ε; truncation at the horizon H.

With ``stop_at_competence=False`` the student keeps training to H after it first becomes
competent (the paper's over-fitting question, Figures 7 and 8: does training past competence
lower the test score?); the state of first competence is then measured on the test set too.

Validation and test envs are evaluated together in one batched rollout, on the same fixed
episodes at every step (``eval_seed``), so the state changes only when the student does. Where
measuring the test set costs more than training (Lunar-Lander: long episodes, 20 test θ),
``track_test="final"`` measures it only in the state that ends an episode.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from utsd.domains.base import EnvFamily, Theta
from utsd.errors import UTSDError
from utsd.runtime.config import dataclass_from_mapping
from utsd.runtime.memory import trim_heap
from utsd.students.base import Student
from utsd.validation.encoding import encode, is_competent, teacher_reward

#: Upper bounds of the integer settings: a typo of a few zeros is refused, not run for days.
LIMITS = {"budget": 100_000_000, "horizon": 10_000, "eval_episodes": 100_000}
#: The values of ``track_test`` (see :class:`TeacherMDPConfig`).
TRACK_TEST = (True, False, "final")


@dataclasses.dataclass
class TeacherMDPConfig:
    """Budgets, horizon and evaluation settings of the teacher MDP.

    ``budget`` (B) and ``horizon`` (H) are calibrated per domain and have no default here:
    :meth:`for_family` takes them from the family's ``defaults().mdp``.
    """

    budget: int
    horizon: int
    epsilon: float = 0.05
    eval_episodes: int = 100
    eval_seed: int = 12345
    #: When the test set is measured: True = in every state (adaptation curves; validation
    #: and test in one rollout), "final" = only in the state that ends the episode (the final
    #: test score, from a rollout of the test θ alone), False = never. With "final" and False
    #: the validation set is measured alone, on its own fixed episodes: the same states as each
    #: other, but where a family draws a rollout's episodes jointly (Bit-Flipping) not the
    #: episodes of True, so such a run is another draw of the same protocol.
    track_test: bool | str = True
    #: Constant cost per environment in the reward (see ``teacher_reward``): without it the
    #: meta-teacher never learned to end sequences early (docs/results.md, "Meta-teacher").
    step_cost: float = 0.2
    #: End the episode when every validation score is ≥ 1 − ε (the paper's rule). False keeps
    #: training to the horizon H, so one run measures the test score both at first competence
    #: (where it would have stopped) and after all H environments.
    stop_at_competence: bool = True

    def __post_init__(self) -> None:
        for key, most in LIMITS.items():
            val = getattr(self, key)
            if not isinstance(val, (int, np.integer)) or isinstance(val, bool) or val < 1:
                raise UTSDError(f"{key}={val!r} must be a positive integer")
            if val > most:
                raise UTSDError(f"{key}={val} is beyond any sensible protocol (at most {most:,})")
        for key in ("epsilon", "step_cost"):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, float, np.floating)):
                raise UTSDError(f"{key}={val!r} must be a number")
        if not 0.0 <= float(self.epsilon) < 1.0:
            raise UTSDError(f"epsilon={self.epsilon!r} must lie in [0, 1)")
        if not (float(self.step_cost) >= 0.0 and np.isfinite(self.step_cost)):
            raise UTSDError(f"step_cost={self.step_cost!r} must be a finite non-negative number")
        if isinstance(self.eval_seed, bool) or not isinstance(self.eval_seed, (int, np.integer)):
            raise UTSDError(f"eval_seed={self.eval_seed!r} must be an integer")
        if not isinstance(self.stop_at_competence, bool):
            raise UTSDError(f"stop_at_competence={self.stop_at_competence!r} must be true or false")
        if not any(self.track_test is v for v in TRACK_TEST[:2]) and self.track_test != "final":
            raise UTSDError(
                f"track_test={self.track_test!r}: choose true (every state), final or false"
            )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TeacherMDPConfig:
        missing = [k for k in ("budget", "horizon") if k not in data]
        if missing:
            raise UTSDError(
                f"teacher MDP: {' and '.join(missing)} not set (the domain's "
                "defaults give them: configs/<domain>/family.yaml, mdp)"
            )
        return dataclass_from_mapping(cls, data, "teacher MDP")

    @classmethod
    def for_family(
        cls, family: EnvFamily, overrides: Mapping[str, Any] | None = None
    ) -> TeacherMDPConfig:
        """The family's calibrated settings (``family.defaults().mdp``) with ``overrides``."""
        return cls.from_dict({**family.defaults().mdp, **(overrides or {})})


def step_info(
    t: int,
    sequence: Sequence[Theta],
    enc: np.ndarray,
    test: np.ndarray | None,
    student_steps: int,
) -> dict[str, Any]:
    """The ``info`` of a teacher-MDP state: step t, the sequence so far, Enc(π), the student's
    steps and (when measured) the test scores. Shared by :class:`TeacherMDP` and
    :class:`~utsd.vec_teacher_mdp.VecTeacherMDP`."""
    info: dict[str, Any] = {
        "t": t,
        "sequence": [theta.copy() for theta in sequence],
        "validation_scores": enc.copy(),
        "student_steps": student_steps,
    }
    if sequence:
        info["theta"] = sequence[-1].copy()
    if test is not None:
        info["test_scores"] = test
        info["test_score"] = float(np.mean(test))
    return info


def step_outcome(enc: np.ndarray, t: int, config: TeacherMDPConfig) -> tuple[float, bool, bool]:
    """(reward, terminated, truncated) after step t with encoding Enc(π_t): the reward of eq. 5
    (:func:`~utsd.validation.encoding.teacher_reward`), termination at competence on every
    validation environment (unless ``config.stop_at_competence`` is False), truncation at the
    horizon H."""
    reward = teacher_reward(enc, config.step_cost)
    terminated = config.stop_at_competence and is_competent(enc, config.epsilon)
    return reward, terminated, (not terminated) and t >= config.horizon


class TeacherMDP(gym.Env):
    """A gymnasium env whose agent is the teacher and whose dynamics are a learning student.

    ``student_factory(seed)`` builds a fresh student for every ``reset``; pass
    ``options={"student": s}`` to ``reset`` to teach a given student instead.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        family: EnvFamily,
        student_factory: Callable[[int], Student] | None,
        validation_set: Sequence[Theta],
        config: TeacherMDPConfig | None = None,
        test_set: Sequence[Theta] | None = None,
    ):
        self.family = family
        self.student_factory = student_factory
        self.config = config or TeacherMDPConfig.for_family(family)
        if len(validation_set) == 0:
            raise UTSDError("the validation set is empty")
        self.validation_set = [family.validate(t, bounds="any") for t in validation_set]
        self.test_set = [
            family.validate(t, bounds="any")
            for t in (test_set if test_set is not None else family.test_set())
        ]
        k = len(self.validation_set)
        self.observation_space = spaces.Box(0.0, 1.0, (k,), dtype=np.float32)
        self.action_space = family.teacher_action_space
        self.student: Student | None = None
        self._t = 0
        self._sequence: list[Theta] = []
        self._competent = False

    # ----------------------------------------------------------------- measurement
    def measure(self, student: Student, with_test: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """(Enc(π), test scores or None), from one batched rollout of validation (+ test)."""
        thetas = self.validation_set + (self.test_set if with_test else [])
        scores = student.evaluate(thetas, self.config.eval_episodes, self.config.eval_seed)
        k = len(self.validation_set)
        return encode(scores[:k]), (scores[k:] if with_test else None)

    def measure_state(
        self, student: Student, t: int, competent_before: bool = False
    ) -> tuple[np.ndarray, np.ndarray | None, tuple[float, bool, bool] | None]:
        """(Enc(π), test scores or None, (reward, terminated, truncated) or None at t = 0) of
        the state after step t, measuring the test set as ``config.track_test`` says: with
        "final", in the state that ends the episode and, when the episode goes on past
        competence, in the first competent state (``competent_before`` False)."""
        track = self.config.track_test
        enc, test = self.measure(student, track is True)
        outcome = step_outcome(enc, t, self.config) if t else None
        if track == "final" and outcome is not None:
            first = not competent_before and is_competent(enc, self.config.epsilon)
            if outcome[1] or outcome[2] or first:
                test = student.evaluate(
                    self.test_set, self.config.eval_episodes, self.config.eval_seed
                )
        return enc, test, outcome

    def _info(self, enc: np.ndarray, test: np.ndarray | None) -> dict[str, Any]:
        steps = self.student.steps_trained if self.student else 0
        return step_info(self._t, self._sequence, enc, test, steps)

    # ----------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        if "student" in options:
            self.student = options["student"]
        elif self.student_factory is not None:
            self.student = self.student_factory(int(self.np_random.integers(2**31 - 1)))
        else:
            raise UTSDError("TeacherMDP.reset needs a student_factory or options['student']")
        self._t = 0
        self._sequence = []
        enc, test, _ = self.measure_state(self.student, 0)
        self._competent = is_competent(enc, self.config.epsilon)
        return enc, self._info(enc, test)

    def step(self, action: Any):
        if self.student is None:
            raise RuntimeError("call reset() before step()")
        theta = self.family.decode(action)
        self.student.learn(theta, self.config.budget)
        self._t += 1
        self._sequence.append(theta)
        enc, test, (reward, terminated, truncated) = self.measure_state(
            self.student, self._t, self._competent
        )
        self._competent = self._competent or is_competent(enc, self.config.epsilon)
        trim_heap()  # a step's freed arrays go back to the system (runtime/memory.py)
        return enc, reward, terminated, truncated, self._info(enc, test)
