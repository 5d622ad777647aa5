"""Ask/tell: a trained teacher serves a training loop that is not utsd's own.

For students that utsd cannot step itself — a robot, a slow simulator, a person — the teacher
is driven by the user, one environment at a time, in the style of pyribs and Optuna::

    teacher = utsd.load_teacher("runs/meta", domain="bitflip")   # or "human", "dr"
    session = teacher.start(seed=0)
    session.tell(initial_scores)          # the student's scores on session.validation_set
    while not session.done:
        theta = session.ask()             # θ as the family's JSON value
        ...                               # train the student on θ, however you like
        session.tell(scores)              # normalized scores in [0, 1] on the validation set
    session.save("runs/session")          # and utsd.load_session("runs/session") later

Internally the session drives the :class:`~utsd.teachers.Teacher` protocol exactly as
``utsd run`` does (``begin``, ``act``, ``observe``, ``end``): the observation is the told scores
(Enc(π), eq. 4), the info dict is :func:`~utsd.teacher_mdp.step_info`'s and reward and
termination are :func:`~utsd.teacher_mdp.step_outcome`'s. The teacher never sees a student
object: ``TeachingContext.student`` is a stand-in that raises :class:`UTSDError` if used.

Choices per teacher:

- ``human``/``fixed`` and ``dr``: as in ``utsd run``;
- ``meta`` and ``single-task`` (trained checkpoints): act as in ``utsd run`` (weights frozen);
  the meta-teacher infers its posterior from the transitions told in this session;
- ``paired`` and ``minimax`` (trained checkpoints, or untrained ones): their adversary keeps
  learning online, as in ``utsd run``, from the returns the user tells with the scores
  (``tell(scores, returns={"student": [...]})`` for Minimax, plus ``"antagonist"`` — the
  returns of a second student of the same spec that the user trains on the same θ — for
  PAIRED): greedy evaluation returns on the asked θ after training on it. Without them they act
  with the adversary as it is (the teacher's :attr:`~utsd.teachers.Teacher.told_returns`);
- ``plr`` and ``accel``: refused at :meth:`DesignTeacher.start`, since their regret estimates
  need the student's value function and evaluation rollouts
  (:attr:`~utsd.teachers.Teacher.needs_student`).

A saved session (:meth:`DesignSession.save`) is ``session.json`` (settings, initial scores and
every asked θ with its told scores) plus ``teacher/``, a copy of the teacher's checkpoint;
nothing is pickled. :func:`load_session` rebuilds the teacher from them and replays the told
steps through the same protocol calls, so the teacher's acting state (its generator, the
meta-teacher's context of the current student) is what it was, and the next ``ask`` gives
exactly the θ it would have given without the save and load (a replay that differs raises).
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from utsd.domains import DEFAULT_DOMAIN, FAMILIES, EnvFamily, Theta, make_family
from utsd.errors import UTSDError
from utsd.experiments.train_config import trained_checkpoint
from utsd.runtime.checkpoint import META, checkpoint_kind
from utsd.runtime.rundir import read_json
from utsd.students.base import Student
from utsd.students.spec import StudentSpec
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import TEACHERS, Teacher, make_teacher
from utsd.validation.store import resolve_validation

if TYPE_CHECKING:
    from utsd.experiments.design_session import DesignSession, load_session

__all__ = ["DesignSession", "DesignTeacher", "ExternalStudent", "load_session", "load_teacher"]


def __getattr__(name: str) -> Any:
    # the session half lives in design_session.py; its names stay importable from here
    if name in ("DesignSession", "load_session", "SESSION_FILE"):
        from utsd.experiments import design_session

        return getattr(design_session, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# --------------------------------------------------------------------------- the stand-in
class ExternalStudent(Student):
    """The stand-in for a student that lives outside utsd: a teacher in ask/tell sees the
    student only through the scores it is told; any other use raises :class:`UTSDError`."""

    def __init__(self, family: EnvFamily, name: str, teacher: str):
        self.family = family
        self.spec = StudentSpec(algo=name)
        self._teacher = teacher

    def _refuse(self, what: str):
        raise UTSDError(
            f"teacher {self._teacher!r} tried to {what} the student, which lives outside utsd: "
            "in ask/tell a teacher sees the student only through the scores it is told"
        )

    def learn(self, theta: Theta, steps: int) -> int:
        self._refuse("train")

    def act(self, obs: np.ndarray) -> np.ndarray:
        self._refuse("run")

    @property
    def steps_trained(self) -> int:
        self._refuse("count the training steps of")

    def save(self, path: str) -> None:
        self._refuse("save")

    def value(self, obs: np.ndarray) -> np.ndarray:
        self._refuse("query the value function of")

    def rollout(self, thetas, episodes, seed):
        self._refuse("evaluate")

    def evaluate(self, thetas, episodes, seed):
        self._refuse("evaluate")


# --------------------------------------------------------------------------- helpers
def check_scores(scores: Any, size: int, what: str = "scores") -> list[float]:
    """The told scores as floats, or a one-line :class:`UTSDError`: ``size`` numbers in [0, 1]."""
    if isinstance(scores, (str, bytes)) or not isinstance(scores, (Sequence, np.ndarray)):
        raise UTSDError(f"{what}: expected a list of {size} numbers in [0, 1], got {scores!r}")
    try:
        array = np.asarray(scores, dtype=object)
    except ValueError:  # ragged nesting
        array = None
    if (
        array is None
        or array.ndim != 1
        or any(isinstance(v, (Sequence, np.ndarray)) and not isinstance(v, str) for v in array)
    ):
        shape = "nested" if array is None else "x".join(map(str, array.shape))
        raise UTSDError(
            f"{what}: expected a flat list of {size} numbers, one per validation environment, "
            f"got an array of shape {shape}"
        )
    values = list(array)
    if len(values) != size:
        raise UTSDError(
            f"{what}: got {len(values)} value(s), the validation set has {size} environment(s)"
        )
    out = []
    for i, v in enumerate(values):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.number)):
            raise UTSDError(f"{what}: value {i + 1} ({v!r}) is not a number")
        f = float(v)
        if not math.isfinite(f):
            raise UTSDError(f"{what}: value {i + 1} is {f}, not a finite number")
        if not 0.0 <= f <= 1.0:
            raise UTSDError(f"{what}: value {i + 1} ({f:g}) is outside [0, 1]")
        out.append(f)
    return out


def check_returns(
    returns: Any, roles: tuple[str, ...], session: DesignSession | None = None
) -> dict[str, list[float]]:
    """Told evaluation returns as ``{role: [finite floats]}`` for exactly ``roles``; anything
    else is a one-line :class:`UTSDError`."""
    if not roles:
        name = session.teacher_name if session is not None else "this teacher"
        raise UTSDError(f"teacher {name!r} learns from the scores alone: tell it no returns")
    if not isinstance(returns, Mapping):
        raise UTSDError(f"returns must map {', '.join(roles)} to lists of evaluation returns")
    if set(returns) != set(roles):
        raise UTSDError(
            f"returns: give {', '.join(repr(r) for r in roles)} (got "
            f"{', '.join(repr(r) for r in returns) or 'none'})"
        )
    out = {}
    for role in roles:
        values = returns[role]
        if isinstance(values, (int, float, np.number)) and not isinstance(values, bool):
            values = [values]
        if isinstance(values, (str, bytes)) or not isinstance(values, (Sequence, np.ndarray)):
            raise UTSDError(f"returns[{role!r}] must be a list of numbers")
        try:
            floats = [float(v) for v in values]
        except (TypeError, ValueError):
            raise UTSDError(f"returns[{role!r}] must be a list of numbers") from None
        if not floats or not all(math.isfinite(v) for v in floats):
            raise UTSDError(f"returns[{role!r}] must be a non-empty list of finite numbers")
        out[role] = floats
    return out


def action_json(action: Any) -> Any:
    arr = np.asarray(action)
    return arr.tolist()


def same_action(a: Any, recorded: Any) -> bool:
    x, y = np.asarray(action_json(a), dtype=float), np.asarray(recorded, dtype=float)
    return x.shape == y.shape and bool(np.array_equal(x, y))


def domain_spec(domain: str | EnvFamily | None, default: str | None) -> tuple[str | None, Any]:
    """(the domain as a re-loadable name or None, the family or the name to build)."""
    if isinstance(domain, EnvFamily):
        cls = type(domain)
        if domain.name in FAMILIES and FAMILIES.get(domain.name) is cls:
            return domain.name, domain
        module = sys.modules.get(cls.__module__)
        importable = cls.__module__ != "__main__" and getattr(module, cls.__qualname__, None) is cls
        return (f"{cls.__module__}:{cls.__qualname__}" if importable else None), domain
    name = domain if domain is not None else (default or DEFAULT_DOMAIN)
    return name, name


def jsonable_options(options: Mapping[str, Any]) -> dict[str, Any]:
    try:
        return json.loads(json.dumps(dict(options)))
    except (TypeError, ValueError):
        raise UTSDError(f"teacher options {dict(options)!r} must be plain JSON values") from None


# --------------------------------------------------------------------------- the teacher
class DesignTeacher:
    """A teacher ready to serve ask/tell sessions (made by :func:`load_teacher`)."""

    def __init__(
        self,
        name: str,
        family: EnvFamily,
        domain: str | None,
        domain_options: Mapping[str, Any],
        options: Mapping[str, Any],
        checkpoint: Path | None,
    ):
        self.name = name
        self.family = family
        self.domain = domain
        self.domain_options = dict(domain_options)
        self.options = jsonable_options(options)
        self.checkpoint = checkpoint
        self._make()  # unknown options and a checkpoint of another family fail here

    def _make(self) -> Teacher:
        teacher = make_teacher(self.name, self.family, **self.options)
        if self.checkpoint is not None:
            teacher.load(str(self.checkpoint))
        return teacher

    def start(
        self,
        seed: int = 0,
        *,
        validation_set: Any = "default",
        mdp: Mapping[str, Any] | None = None,
        initial_scores: Sequence[float] | None = None,
        student: str = "external",
    ) -> DesignSession:
        """A new session for one student.

        ``validation_set``: a list of θ, or a validation setting (``default``, ``uniform``,
        ``all``, ``qd``, a ``validation_set.json`` path). ``mdp``: overrides of the family's
        teacher-MDP settings (``horizon``, ``epsilon``, ``step_cost``, ...). ``initial_scores``:
        the student's scores before any training; without them the first :meth:`tell` gives
        them. ``student``: a name for the student (the meta-teacher keys stored context by it;
        a name it was never trained on starts from the prior).
        """
        teacher = self._make()
        if teacher.needs_student:
            raise UTSDError(
                f"teacher {self.name!r} needs a student's value function and evaluation "
                "rollouts (regret estimates), which ask/tell does not have: use it with utsd run"
            )
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise UTSDError(f"seed={seed!r} must be a non-negative integer")
        if not isinstance(student, str) or not student.strip():
            raise UTSDError(f"student={student!r} must be a non-empty name")
        config = TeacherMDPConfig.for_family(self.family, mdp)
        thetas = resolve_validation(self.family, validation_set)
        if not thetas:
            raise UTSDError("the validation set is empty")
        thetas = [self.family.validate(t, bounds="any") for t in thetas]
        from utsd.experiments.design_session import DesignSession

        session = DesignSession(self, int(seed), config, thetas, student, teacher)
        if initial_scores is not None:
            session.tell(initial_scores)
        return session


def load_teacher(
    checkpoint_or_name: str | os.PathLike,
    domain: str | EnvFamily | None = None,
    *,
    domain_options: Mapping[str, Any] | None = None,
    **options: Any,
) -> DesignTeacher:
    """A teacher for ask/tell sessions.

    ``checkpoint_or_name``: a trained teacher's checkpoint (``utsd train-teacher --out DIR``, its
    ``checkpoints/`` folder or one checkpoint; its kind is read from ``meta.json``), or the name
    of a teacher that learns nothing (``human``, ``fixed``, ``dr``). ``domain``: a domain name,
    ``package.module:Class`` or an :class:`EnvFamily` (default: the checkpoint's family, else
    the default domain). ``options``: teacher options (``sequence=`` for ``human``,
    ``eval_latent=`` for ``meta``, ...).
    """
    ref = os.fspath(checkpoint_or_name)
    checkpoint: Path | None = None
    family_default = None
    if os.path.isdir(ref):
        checkpoint = trained_checkpoint(ref)
        name = checkpoint_kind(checkpoint)
        meta = read_json(checkpoint / META)
        family_default = meta.get("family") if isinstance(meta, dict) else None
    else:
        name = ref
        factory = TEACHERS.get(name)  # an unknown name raises UTSDError listing the known ones
        if getattr(factory, "trainable", False):
            raise UTSDError(
                f"teacher {name!r} learns across students: give its checkpoint directory "
                "(utsd train-teacher --out DIR) instead of its name"
            )
    spec, family = domain_spec(domain, family_default)
    if not isinstance(family, EnvFamily):
        family = make_family(family, **dict(domain_options or {}))
    return DesignTeacher(name, family, spec, domain_options or {}, options, checkpoint)
