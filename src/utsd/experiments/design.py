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

import dataclasses
import json
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from utsd.domains import DEFAULT_DOMAIN, FAMILIES, EnvFamily, Theta, make_family
from utsd.errors import UTSDError
from utsd.runtime.checkpoint import META, checkpoint_kind, resolve_checkpoint
from utsd.runtime.rundir import read_json, write_json_atomic
from utsd.runtime.seeding import derive_seed
from utsd.students.base import Student
from utsd.students.spec import StudentSpec
from utsd.teacher_mdp import TeacherMDPConfig, step_info, step_outcome
from utsd.teachers import TEACHERS, Teacher, TeachingContext, Transition, make_teacher
from utsd.validation.encoding import encode
from utsd.validation.store import resolve_validation

__all__ = ["DesignSession", "DesignTeacher", "ExternalStudent", "load_session", "load_teacher"]

SESSION_FILE = "session.json"
TEACHER_DIR = "teacher"
SESSION_FORMAT = 1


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
    values = list(np.asarray(scores, dtype=object).reshape(-1))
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


def _action_json(action: Any) -> Any:
    arr = np.asarray(action)
    return arr.tolist()


def _same_action(a: Any, recorded: Any) -> bool:
    x, y = np.asarray(_action_json(a), dtype=float), np.asarray(recorded, dtype=float)
    return x.shape == y.shape and bool(np.array_equal(x, y))


def _domain_spec(domain: str | EnvFamily | None, default: str | None) -> tuple[str | None, Any]:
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


def _jsonable_options(options: Mapping[str, Any]) -> dict[str, Any]:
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
        self.options = _jsonable_options(options)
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
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise UTSDError(f"seed={seed!r} must be an integer")
        if not isinstance(student, str) or not student.strip():
            raise UTSDError(f"student={student!r} must be a non-empty name")
        config = TeacherMDPConfig.for_family(self.family, mdp)
        thetas = resolve_validation(self.family, validation_set)
        if not thetas:
            raise UTSDError("the validation set is empty")
        thetas = [self.family.validate(t, bounds="any") for t in thetas]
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
        checkpoint = resolve_checkpoint(ref)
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
    spec, family = _domain_spec(domain, family_default)
    if not isinstance(family, EnvFamily):
        family = make_family(family, **dict(domain_options or {}))
    return DesignTeacher(name, family, spec, domain_options or {}, options, checkpoint)


# --------------------------------------------------------------------------- the session
class DesignSession:
    """One student's training sequence, designed one :meth:`ask` / :meth:`tell` at a time."""

    def __init__(
        self,
        owner: DesignTeacher,
        seed: int,
        config: TeacherMDPConfig,
        validation_set: list[Theta],
        student: str,
        teacher: Teacher,
    ):
        self.owner = owner
        self.family = owner.family
        self.seed = seed
        self.config = config
        self.student = student
        self._thetas = validation_set
        self._teacher = teacher
        self.initial_scores: list[float] | None = None
        #: One entry per asked θ: its action, θ, and (once told) the scores and student steps.
        self._steps: list[dict[str, Any]] = []
        self._obs: np.ndarray | None = None
        self._info: dict[str, Any] = {}
        self._sequence: list[Theta] = []
        self.history: list[dict[str, Any]] = []
        self.terminated = self.truncated = False
        self.teacher_metrics: dict[str, Any] | None = None
        stand_in = ExternalStudent(self.family, student, owner.name)
        self._ctx = TeachingContext(
            self.family,
            stand_in,
            config,
            validation_set,
            np.random.default_rng(derive_seed(seed, "teacher")),
            lambda s: ExternalStudent(self.family, f"{student}-companion", owner.name),
        )

    # ----------------------------------------------------------------- state
    @property
    def teacher_name(self) -> str:
        return self.owner.name

    @property
    def validation_set(self) -> list[Any]:
        """The θ to measure the student on (the family's JSON values), in the order to tell."""
        return [self.family.theta_to_json(t) for t in self._thetas]

    @property
    def done(self) -> bool:
        """True once the student is competent (every score ≥ 1 − ε) or at the horizon H."""
        return self.terminated or self.truncated

    @property
    def t(self) -> int:
        """Environments told so far."""
        return len(self.history)

    @property
    def pending(self) -> Any | None:
        """The θ asked and not yet told, if any."""
        if self._steps and self._steps[-1].get("scores") is None:
            return self._steps[-1]["theta"]
        return None

    @property
    def sequence(self) -> list[Any]:
        return [row["theta"] for row in self.history]

    # ----------------------------------------------------------------- ask / tell
    def ask(self) -> Any:
        """The next θ to train the student on (asking again before a tell gives the same θ)."""
        if self._obs is None:
            raise UTSDError(
                "tell the student's initial scores on session.validation_set first "
                "(or give start(initial_scores=...))"
            )
        if self.done:
            raise UTSDError(f"the session is done ({self._why_done()}): there is no next θ")
        if self.pending is None:
            self._act(None)
        return self.pending

    @property
    def told_returns(self) -> tuple[str, ...]:
        """The roles whose evaluation returns on the asked θ this teacher learns from, if told
        (``("student",)`` for Minimax, ``("student", "antagonist")`` for PAIRED; else none)."""
        return tuple(self._teacher.told_returns)

    def tell(
        self,
        validation_scores: Sequence[float],
        *,
        student_steps: int | None = None,
        returns: Mapping[str, Sequence[float]] | None = None,
    ) -> dict[str, Any] | None:
        """Record the student's normalized scores on the validation set, in [0, 1].

        The first tell of a session without ``initial_scores`` gives the scores before any
        training (returns None); every later one the scores after training on the asked θ
        (returns the history row). ``student_steps``: the student's training steps so far, for
        the record and the teacher's info (default: the budget B per environment).
        ``returns``: for a teacher with :attr:`told_returns` (PAIRED, Minimax), the greedy
        evaluation returns on the asked θ after training there, by role, e.g.
        ``{"student": [r1, r2, ...]}``; the teacher learns from them.
        """
        scores = check_scores(validation_scores, len(self._thetas))
        told = None if returns is None else check_returns(returns, self.told_returns, self)
        if student_steps is not None and (
            isinstance(student_steps, bool)
            or not isinstance(student_steps, (int, np.integer))
            or student_steps < 0
        ):
            raise UTSDError(f"student_steps={student_steps!r} must be a non-negative integer")
        if self._obs is None:
            if told is not None:
                raise UTSDError("the initial scores come before any θ: they take no returns")
            self._begin(scores)
            return None
        if self.done:
            raise UTSDError(f"the session is done ({self._why_done()}): it takes no more scores")
        if self.pending is None:
            raise UTSDError("ask for the next θ before telling the scores it led to")
        return self._apply(scores, None if student_steps is None else int(student_steps), told)

    # ----------------------------------------------------------------- the protocol
    def _begin(self, scores: list[float]) -> None:
        self.initial_scores = scores
        self._teacher.begin(self._ctx)
        self._obs = encode(np.asarray(scores))
        self._info = step_info(0, [], self._obs, None, 0)

    def _act(self, recorded: dict[str, Any] | None) -> None:
        action = self._teacher.act(self._obs, self._info)
        theta = self.family.decode(action)
        if recorded is not None and not _same_action(action, recorded["action"]):
            raise UTSDError(
                f"the saved session does not replay: at step {len(self._steps) + 1} the teacher "
                f"chose {_action_json(action)!r}, the session recorded {recorded['action']!r} "
                "(was the teacher's checkpoint changed?)"
            )
        self._steps.append(
            {
                "action": _action_json(action),
                "theta": self.family.theta_to_json(theta),
                "scores": None,
                "student_steps": None,
                "_raw": action,
                "_theta": theta,
            }
        )

    def _apply(
        self,
        scores: list[float],
        student_steps: int | None,
        returns: dict[str, list[float]] | None = None,
    ) -> dict[str, Any]:
        step = self._steps[-1]
        t = len(self.history) + 1
        steps = student_steps if student_steps is not None else t * self.config.budget
        self._sequence.append(step["_theta"])
        enc = encode(np.asarray(scores))
        info = step_info(t, self._sequence, enc, None, steps)
        reward, terminated, truncated = step_outcome(enc, t, self.config)
        transition = Transition(self._obs, step["_raw"], reward, enc, terminated, truncated, info)
        if not self.told_returns:
            self._teacher.observe(transition)
        elif returns is not None:
            self._teacher.observe_returns(transition, returns)
        # else: a teacher that learns from returns, told none, acts without learning
        step["scores"], step["student_steps"] = scores, student_steps
        if returns is not None:
            step["returns"] = returns
        row = {
            "step": t,
            "theta": step["theta"],
            "validation_scores": scores,
            "validation_score": float(np.mean(scores)),
            "reward": float(reward),
            "terminated": bool(terminated),
            "truncated": bool(truncated),
            "student_steps": steps,
        }
        self.history.append(row)
        self._obs, self._info = enc, info
        self.terminated, self.truncated = bool(terminated), bool(truncated)
        if self.done:
            self.teacher_metrics = {k: float(v) for k, v in self._teacher.end().items()}
        return row

    def _why_done(self) -> str:
        if self.terminated:
            return f"competent after {self.t} environment(s)"
        return f"horizon H = {self.config.horizon} reached"

    # ----------------------------------------------------------------- records
    def summary(self) -> dict[str, Any]:
        """The sequence so far, like ``utsd run``'s summary (without test scores)."""
        return {
            "domain": self.family.name,
            "teacher": self.teacher_name,
            "student": self.student,
            "seed": self.seed,
            "sequence": self.sequence,
            "sequence_length": self.t,
            "terminated": self.terminated,
            "done": self.done,
            "horizon": self.config.horizon,
            "initial_validation_score": (
                None if self.initial_scores is None else float(np.mean(self.initial_scores))
            ),
            "validation_scores": [row["validation_score"] for row in self.history],
            "rewards": [row["reward"] for row in self.history],
            "return": float(sum(row["reward"] for row in self.history)),
            "validation_set": self.validation_set,
            "pending": self.pending,
            "teacher_metrics": self.teacher_metrics,
        }

    def to_dict(self) -> dict[str, Any]:
        """Everything :func:`load_session` needs besides the teacher's checkpoint (JSON)."""
        owner = self.owner
        return {
            "format": SESSION_FORMAT,
            "kind": "utsd-design-session",
            "teacher": owner.name,
            "teacher_options": owner.options,
            "teacher_checkpoint": TEACHER_DIR if owner.checkpoint is not None else None,
            "domain": owner.domain,
            "domain_options": owner.domain_options,
            "family": self.family.name,
            "seed": self.seed,
            "student": self.student,
            "mdp": dataclasses.asdict(self.config),
            "validation_set": self.validation_set,
            "initial_scores": self.initial_scores,
            "steps": [{k: v for k, v in s.items() if not k.startswith("_")} for s in self._steps],
            "summary": self.summary(),
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Write ``path/session.json`` and ``path/teacher/`` (a copy of the teacher's checkpoint,
        unless it is already there); the directory is created if missing."""
        out = Path(path)
        out.mkdir(parents=True, exist_ok=True)
        ckpt = self.owner.checkpoint
        if ckpt is not None:
            dest = out / TEACHER_DIR
            if not (dest.exists() and dest.resolve() == ckpt.resolve()):
                _copy_checkpoint(ckpt, dest)
        write_json_atomic(out / SESSION_FILE, self.to_dict())
        return out


def _copy_checkpoint(src: Path, dest: Path) -> None:
    """Copy a checkpoint directory into ``dest`` (kept when it already holds the same one)."""
    if (dest / META).is_file() and read_json(dest / META) == read_json(src / META):
        return
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=dest.parent))
    try:
        shutil.copytree(src, tmp, dirs_exist_ok=True)
        if dest.exists():
            shutil.rmtree(dest)
        os.replace(tmp, dest)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def load_session(
    path: str | os.PathLike,
    domain: EnvFamily | str | None = None,
) -> DesignSession:
    """A session saved by :meth:`DesignSession.save`, in the state it was saved in.

    ``domain`` is needed only for a family given as an object that cannot be re-imported by
    name (e.g. a class defined in a script): pass the same family again.
    """
    root = Path(path)
    file = root / SESSION_FILE
    if not file.is_file():
        raise UTSDError(f"{root} holds no ask/tell session ({SESSION_FILE} is missing)")
    data = read_json(file)
    if not isinstance(data, dict) or data.get("kind") != "utsd-design-session":
        raise UTSDError(f"{file} is not a utsd ask/tell session")
    if data.get("format") != SESSION_FORMAT:
        raise UTSDError(f"{file}: unknown session format {data.get('format')!r}")
    try:
        stored_domain = data["domain"]
        if domain is None and stored_domain is None:
            raise UTSDError(
                f"{file}: the session's family {data['family']!r} was given as an object; "
                "pass it again: load_session(path, domain=family)"
            )
        spec, family = _domain_spec(domain if domain is not None else stored_domain, None)
        if not isinstance(family, EnvFamily):
            family = make_family(family, **data.get("domain_options", {}))
        if family.name != data["family"]:
            raise UTSDError(
                f"{file}: the session is for domain {data['family']!r}, not {family.name!r}"
            )
        checkpoint = None
        if data["teacher_checkpoint"] is not None:
            checkpoint = resolve_checkpoint(root / data["teacher_checkpoint"])
        owner = DesignTeacher(
            data["teacher"],
            family,
            spec if domain is not None else stored_domain,
            data.get("domain_options", {}),
            data.get("teacher_options", {}),
            checkpoint,
        )
        session = owner.start(
            int(data["seed"]),
            validation_set=list(data["validation_set"]),
            mdp=data["mdp"],
            student=data["student"],
        )
        if data["initial_scores"] is not None:
            session._begin(check_scores(data["initial_scores"], len(session._thetas)))
        for step in data["steps"]:
            session._act(step)
            if step.get("scores") is not None:
                returns = step.get("returns")
                session._apply(
                    check_scores(step["scores"], len(session._thetas)),
                    step.get("student_steps"),
                    None if returns is None else check_returns(returns, session.told_returns),
                )
    except (KeyError, TypeError, ValueError) as exc:
        raise UTSDError(f"{file} is damaged or incomplete: {type(exc).__name__} {exc}") from None
    return session
