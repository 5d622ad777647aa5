"""The part of a teacher every integration shares: :class:`TeacherLoop`.

A :class:`TeacherLoop` holds one ask/tell :class:`~utsd.experiments.design.DesignSession` and
does, for a training loop that is not utsd's, what ``utsd run`` does for its own students:

- it counts the student's training steps on the current θ, and says when the budget B of the
  teacher MDP is used up (:attr:`TeacherLoop.due`);
- it measures the validation set with the user's policy (``policy(obs) -> actions``, called on
  a batch of observations where ``batched`` is True, one observation at a time otherwise) in
  the family's batched rollout, on the same fixed episodes as ``utsd run`` (``eval_episodes``
  episodes from ``eval_seed``, the test set in the same rollout where ``track_test`` is true);
- it tells the session the scores and asks it for the next θ, until the student is competent
  or H environments have been trained (:attr:`TeacherLoop.done`).

The teacher itself is driven only through the session's ``tell``/``ask``: the loop adds the
measuring and the counting, nothing of the method. The gymnasium envs of
:mod:`utsd.integrations.envs` and the SB3 callback of :mod:`utsd.integrations.sb3` are built on
it; it has no stable-baselines3 import.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from utsd.domains import EnvFamily, RolloutResult, Theta, make_family
from utsd.errors import UTSDError
from utsd.validation.encoding import encode, is_competent

#: A policy as the user gives it: observations -> actions (batched or one at a time).
Policy = Callable[[Any], Any]
#: A user's own env builder: θ as the family's JSON value -> a ``gymnasium.Env``.
MakeEnv = Callable[[Any], gym.Env]


# --------------------------------------------------------------------------- the family
def resolve_family(family: EnvFamily | str | None) -> EnvFamily | None:
    """``family`` as an :class:`EnvFamily` (a registry name or ``package.module:Class`` is
    built), or None."""
    if family is None or isinstance(family, EnvFamily):
        return family
    if isinstance(family, str):
        return make_family(family)
    raise UTSDError(f"family={family!r}: give an EnvFamily or a domain name")


class OwnEnvFamily(EnvFamily):
    """A family whose environments come from a user's ``make_env(theta)``: everything else (θ
    space, scores, sets) is ``base``'s. The vector env and the rollout are the generic ones
    over single ``make_env`` envs; ``make_env`` gets θ as the family's JSON value."""

    def __init__(self, base: EnvFamily, make_env: MakeEnv):
        if not callable(make_env):
            raise UTSDError(f"make_env={make_env!r} must be a function of θ")
        self.base, self._make_env = base, make_env
        self.name = base.name
        self.integer_theta = base.integer_theta

    def defaults(self):
        return self.base.defaults()

    teacher_action_space = property(lambda self: self.base.teacher_action_space)
    theta_low = property(lambda self: self.base.theta_low)
    theta_high = property(lambda self: self.base.theta_high)
    observation_space = property(lambda self: self.base.observation_space)
    action_space = property(lambda self: self.base.action_space)

    def accepted_bounds(self):
        return self.base.accepted_bounds()

    def decode(self, action):
        return self.base.decode(action)

    def encode(self, theta):
        return self.base.encode(theta)

    def mutate(self, theta, rng):
        return self.base.mutate(theta, rng)

    def test_set(self):
        return self.base.test_set()

    def score(self, result: RolloutResult) -> np.ndarray:
        return self.base.score(result)

    def make_env(self, theta: Theta) -> gym.Env:
        env = self._make_env(self.base.theta_to_json(theta))
        if not isinstance(env, gym.Env):
            value = self.base.theta_to_json(theta)
            raise UTSDError(f"make_env({value!r}) gave {env!r}, not a gymnasium.Env")
        return env


# --------------------------------------------------------------------------- the policy
def sb3_hint(out: Any) -> str:
    return (
        " (a stable-baselines3 model's predict returns (actions, state): "
        "use lambda obs: model.predict(obs, deterministic=True)[0])"
        if isinstance(out, tuple) and len(out) == 2
        else ""
    )


class CheckedPolicy:
    """The user's policy as a batched ``obs (N, ...) -> actions (N, ...)`` numpy function whose
    every answer is checked against the family's action space (one clear line if not)."""

    def __init__(self, policy: Policy, action_space: gym.Space, batched: bool, family: str):
        if not callable(policy):
            raise UTSDError(f"policy={policy!r} must be a function obs -> action")
        self.policy, self.space, self.batched, self.family = policy, action_space, batched, family

    @staticmethod
    def _array(out: Any) -> np.ndarray:
        if hasattr(out, "detach"):  # a torch tensor
            out = out.detach().cpu().numpy()
        return np.asarray(out)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        n = len(obs)
        shape = tuple(self.space.shape or ())
        if self.batched:
            out = self.policy(obs)
            if isinstance(out, tuple):
                raise UTSDError(f"policy(obs) returned a tuple, not actions{sb3_hint(out)}")
            actions = self._array(out)
            want = (n, *shape)
        else:
            rows = []
            for o in obs:
                out = self.policy(o)
                if isinstance(out, tuple):
                    raise UTSDError(f"policy(obs) returned a tuple, not an action{sb3_hint(out)}")
                rows.append(self._array(out))
            actions = np.stack(rows) if rows else np.zeros((0, *shape))
            want = (n, *shape)
        if actions.shape != want:
            each = "a batch of" if self.batched else "one observation at a time,"
            raise UTSDError(
                f"policy: for {each} {n} observation(s) it gave actions of shape "
                f"{actions.shape}; {self.family}'s action space {self.space} needs shape {want}"
            )
        if isinstance(self.space, spaces.Discrete):
            if actions.size and (
                not np.all(np.equal(np.mod(actions, 1), 0))
                or actions.min() < self.space.start
                or actions.max() >= self.space.start + self.space.n
            ):
                raise UTSDError(
                    f"policy: actions {actions.reshape(-1)[:8].tolist()} are not all in "
                    f"{self.family}'s action space {self.space}"
                )
            actions = actions.astype(np.int64)
        elif not np.all(np.isfinite(actions)):
            raise UTSDError("policy: its actions are not all finite numbers")
        return actions


# --------------------------------------------------------------------------- the loop
def open_session(
    teacher: Any,
    family: EnvFamily | str | None,
    seed: int,
    *,
    validation_set: Any = "default",
    mdp: Mapping[str, Any] | None = None,
    student: str = "external",
    teacher_options: Mapping[str, Any] | None = None,
):
    """A new :class:`~utsd.experiments.design.DesignSession` for ``teacher``: a teacher's name
    (``human``, ``dr``, ...), a trained teacher's checkpoint directory, a
    :class:`~utsd.experiments.design.DesignTeacher` or a session already started."""
    from utsd.experiments.design import DesignTeacher, load_teacher
    from utsd.experiments.design_session import DesignSession

    fam = resolve_family(family)
    if isinstance(teacher, DesignSession):
        if teacher_options:
            raise UTSDError("teacher options go to load_teacher, not to a session already started")
        session = teacher
    else:
        if isinstance(teacher, DesignTeacher):
            if teacher_options:
                raise UTSDError("teacher options go to load_teacher, not to a loaded teacher")
            owner = teacher
        elif isinstance(teacher, str | os.PathLike):
            ref = os.fspath(teacher)
            if fam is not None and os.path.isdir(ref):
                check_checkpoint_domain(ref, fam)
            owner = load_teacher(ref, domain=fam, **dict(teacher_options or {}))
        else:
            raise UTSDError(
                f"teacher={teacher!r}: give a teacher's name (human, dr, ...), a trained "
                "teacher's checkpoint directory, or utsd.load_teacher(...)"
            )
        session = owner.start(seed, validation_set=validation_set, mdp=mdp, student=student)
    if fam is not None and session.family.name != fam.name:
        raise UTSDError(
            f"the teacher is for domain {session.family.name!r}, the family is {fam.name!r}"
        )
    return session


def check_checkpoint_domain(ref: str, family: EnvFamily) -> None:
    """A trained teacher's checkpoint for another domain than ``family``: one clear line."""
    from utsd.experiments.train_config import trained_checkpoint
    from utsd.runtime.checkpoint import META
    from utsd.runtime.rundir import read_json

    meta = read_json(trained_checkpoint(ref) / META)
    domain = meta.get("family") if isinstance(meta, dict) else None
    if domain is not None and domain != family.name:
        raise UTSDError(
            f"the teacher checkpoint {ref} is for domain {domain!r}, the family is "
            f"{family.name!r}: give the checkpoint of a teacher trained on {family.name!r}"
        )


class TeacherLoop:
    """One student's training sequence, designed by a utsd teacher for the user's own loop.

    ``teacher``: a name, a checkpoint directory, a ``DesignTeacher`` or a started session;
    ``family``: an :class:`EnvFamily` or a domain name (default: the teacher's); ``seed``: the
    run seed (the teacher's random stream is ``utsd run --seed``'s); ``policy``: the default
    policy to measure with; ``env_family``: the family the validation rollout runs in (a
    :class:`OwnEnvFamily` for a user's ``make_env``; default the teacher's family).
    """

    def __init__(
        self,
        teacher: Any,
        family: EnvFamily | str | None = None,
        *,
        seed: int = 0,
        policy: Policy | None = None,
        batched: bool = True,
        env_family: EnvFamily | None = None,
        validation_set: Any = "default",
        mdp: Mapping[str, Any] | None = None,
        student: str = "external",
        teacher_options: Mapping[str, Any] | None = None,
    ):
        self.session = open_session(
            teacher,
            family,
            seed,
            validation_set=validation_set,
            mdp=mdp,
            student=student,
            teacher_options=teacher_options,
        )
        self.family: EnvFamily = self.session.family
        if env_family is not None and env_family.name != self.family.name:
            raise UTSDError(
                f"the teacher is for domain {self.family.name!r}, the envs are "
                f"{env_family.name!r}'s"
            )
        self.env_family = env_family if env_family is not None else self.family
        self.config = self.session.config
        self.policy, self.batched = policy, bool(batched)
        fam = self.family
        self.validation = [fam.validate(t, bounds="any") for t in self.session.validation_set]
        self.test = [fam.validate(t, bounds="any") for t in fam.test_set()]
        #: Student steps counted in all, and since the current θ was set.
        self.steps = 0
        self.steps_on_theta = 0
        self.theta: Theta | None = None
        #: One row per told environment: the session's history row plus its test score.
        self.rows: list[dict[str, Any]] = []
        self.initial_test_score: float | None = None
        self._competent_seen = False

    # ----------------------------------------------------------------- state
    @property
    def budget(self) -> int:
        """B: student steps per environment."""
        return self.config.budget

    @property
    def horizon(self) -> int:
        """H: the most environments in the sequence."""
        return self.config.horizon

    @property
    def max_steps(self) -> int:
        """H · B: the student steps of a sequence that runs to the horizon."""
        return self.config.horizon * self.config.budget

    @property
    def started(self) -> bool:
        return self.session.initial_scores is not None and (self.theta is not None or self.done)

    @property
    def done(self) -> bool:
        """The teacher's sequence is over: the student is competent, or H environments."""
        return self.session.done

    @property
    def due(self) -> bool:
        """The budget B on the current θ is used up: a validation pass is due."""
        return self.started and not self.done and self.steps_on_theta >= self.config.budget

    @property
    def theta_json(self) -> Any:
        return None if self.theta is None else self.family.theta_to_json(self.theta)

    def count(self, steps: int) -> bool:
        """Add ``steps`` student steps on the current θ; return :attr:`due`."""
        self.steps += int(steps)
        self.steps_on_theta += int(steps)
        return self.due

    # ----------------------------------------------------------------- measuring
    def _policy(self, policy: Policy | None) -> CheckedPolicy:
        policy = policy if policy is not None else self.policy
        if policy is None:
            raise UTSDError(
                "no policy to measure the student with: give policy=(obs -> actions) when "
                "building the env, or to validate(policy)"
            )
        return CheckedPolicy(policy, self.family.action_space, self.batched, self.family.name)

    def measure(
        self, policy: Policy | None = None, with_test: bool | None = None
    ) -> tuple[list[float], list[float] | None]:
        """(validation scores, test scores or None) of ``policy`` in [0, 1], from one batched
        rollout on the protocol's fixed episodes (``with_test``: default as ``track_test``)."""
        fn = self._policy(policy)
        cfg = self.config
        with_test = (cfg.track_test is True) if with_test is None else with_test
        thetas = self.validation + (self.test if with_test else [])
        family = self.env_family
        scores = family.score(family.rollout(fn, thetas, cfg.eval_episodes, cfg.eval_seed))
        k = len(self.validation)
        enc = encode(np.asarray(scores[:k]))
        test = [float(s) for s in np.asarray(scores[k:])] if with_test else None
        return [float(s) for s in enc], test

    def _measure_test(self, policy: Policy | None) -> list[float]:
        fn = self._policy(policy)
        cfg, family = self.config, self.env_family
        scores = family.score(family.rollout(fn, self.test, cfg.eval_episodes, cfg.eval_seed))
        return [float(s) for s in np.asarray(scores)]

    # ----------------------------------------------------------------- the sequence
    def start(self, policy: Policy | None = None) -> Theta | None:
        """Measure the untrained student (unless the session has its initial scores), ask the
        first θ and return it (None if the student is competent already)."""
        if self.started:
            raise UTSDError("the teacher's sequence has started already")
        if self.session.initial_scores is None:
            val, test = self.measure(policy)
            self.session.tell(val)
            self.initial_test_score = None if test is None else float(np.mean(test))
        initial = np.asarray(self.session.initial_scores)
        self._competent_seen = is_competent(initial, self.config.epsilon)
        if self.done:
            return None
        return self._next()

    def _next(self) -> Theta | None:
        if self.done:
            self.theta = None
            return None
        self.theta = self.family.validate(self.session.ask(), bounds="any")
        self.steps_on_theta = 0
        return self.theta

    def validate(
        self, policy: Policy | None = None, student_steps: int | None = None
    ) -> Theta | None:
        """Measure ``policy`` on the validation set, tell the teacher, and ask the next θ;
        return it, or None when the sequence is over. ``student_steps``: the student's steps
        so far, for the record (default: the steps counted)."""
        if not self.started:
            raise UTSDError("start the sequence first (the untrained student's scores)")
        if self.done:
            raise UTSDError("the teacher's sequence is over: there is nothing to validate")
        val, test = self.measure(policy)
        steps = self.steps if student_steps is None else student_steps
        row = self.session.tell(val, student_steps=steps)
        competent = is_competent(np.asarray(val), self.config.epsilon)
        if test is None and self.config.track_test == "final":
            first = competent and not self._competent_seen
            if self.done or first:
                test = self._measure_test(policy)
        self._competent_seen = self._competent_seen or competent
        # the mean as utsd run takes it: over Enc(π), in float32
        row = {
            **row,
            "validation_score": float(np.mean(encode(np.asarray(val)))),
            "test_score": None if test is None else float(np.mean(test)),
        }
        if test is not None:
            row["test_scores"] = test
        self.rows.append(row)
        return self._next()

    # ----------------------------------------------------------------- records
    def summary(self) -> dict[str, Any]:
        """The session's summary, with the test scores measured and the steps counted."""
        out = self.session.summary()
        out["budget"] = self.config.budget
        out["student_steps"] = self.steps
        out["initial_test_score"] = self.initial_test_score
        out["validation_scores"] = [row["validation_score"] for row in self.rows]
        out["test_scores"] = [row["test_score"] for row in self.rows]
        out["final_test_score"] = out["test_scores"][-1] if self.rows else None
        return out
