"""One student's ask/tell session: :class:`DesignSession` (ask, tell, save) and
:func:`load_session`, which rebuilds a saved session by replaying its told steps
(:mod:`utsd.experiments.design` has the protocol and the teachers that serve it)."""

from __future__ import annotations

import dataclasses
import os
import shutil
import tempfile
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from utsd.domains import EnvFamily, Theta, make_family
from utsd.errors import UTSDError
from utsd.experiments.design import (
    DesignTeacher,
    ExternalStudent,
    action_json,
    check_returns,
    check_scores,
    domain_spec,
    same_action,
)
from utsd.runtime.checkpoint import META, TENSORS, resolve_checkpoint
from utsd.runtime.lock import directory_lock
from utsd.runtime.rundir import (
    clear_own_entries,
    describe_contents,
    directory_contents,
    read_json,
    write_json_atomic,
)
from utsd.runtime.seeding import derive_seed, recorded_seeding, seeding_scheme, using_seeding
from utsd.teacher_mdp import TeacherMDPConfig, step_info, step_outcome
from utsd.teachers import Teacher, TeachingContext, Transition
from utsd.validation.encoding import encode

SESSION_FILE = "session.json"
TEACHER_DIR = "teacher"
SESSION_FORMAT = 1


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
        #: The seeding scheme of the session's generator (the process's when it started).
        self.seeding = seeding_scheme()
        #: Tells this session's saves from another session's (``save`` replaces only its own).
        self.id = uuid.uuid4().hex
        #: The directory it was loaded from (a session saved before ids were recorded has none).
        self._loaded_from: Path | None = None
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
        if recorded is not None and not same_action(action, recorded["action"]):
            raise UTSDError(
                f"the saved session does not replay: at step {len(self._steps) + 1} the teacher "
                f"chose {action_json(action)!r}, the session recorded {recorded['action']!r} "
                "(was the teacher's checkpoint changed?)"
            )
        self._steps.append(
            {
                "action": action_json(action),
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
            "id": self.id,
            "teacher": owner.name,
            "teacher_options": owner.options,
            "teacher_checkpoint": TEACHER_DIR if owner.checkpoint is not None else None,
            "domain": owner.domain,
            "domain_options": owner.domain_options,
            "family": self.family.name,
            "seed": self.seed,
            "seeding": self.seeding,
            "student": self.student,
            "mdp": dataclasses.asdict(self.config),
            "validation_set": self.validation_set,
            "initial_scores": self.initial_scores,
            "steps": [{k: v for k, v in s.items() if not k.startswith("_")} for s in self._steps],
            "summary": self.summary(),
        }

    def save(self, path: str | os.PathLike, *, overwrite: bool = False) -> Path:
        """Write ``path/session.json`` and ``path/teacher/`` (a copy of the teacher's checkpoint,
        unless it is already there); the directory is created if missing.

        ``path`` must be new or empty, or hold this session (saved before, or loaded from
        there). Another session there is replaced only with ``overwrite``; files utsd did not
        write (a ``session.json`` of the user's, anything of theirs under ``teacher/``) never
        are. The directory is locked while it is written."""
        out = Path(path)
        if out.exists() and not out.is_dir():
            raise UTSDError(f"session path {out} is a file: save(path) takes a directory")
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UTSDError(f"cannot create session directory {out}: {exc.strerror}") from None
        with directory_lock(out, "session directory"):
            held = directory_contents(out)
            if held is not None and not (held[0] == "session" and self._owns(out)):
                if held[0] == "session" and not overwrite:
                    raise UTSDError(
                        f"session directory {out} holds another ask/tell session; save to a "
                        "new directory, or pass overwrite=True to replace it"
                    )
                if held[0] != "session" and (held[0] in ("user", "legacy") or not overwrite):
                    raise UTSDError(
                        f"session directory {out} holds {describe_contents(held)}; save to a "
                        "new or empty directory"
                    )
                if held[0] != "session":  # utsd's output of another kind, replaced
                    clear_own_entries(out, held[0])
            ckpt = self.owner.checkpoint
            if ckpt is not None:
                dest = out / TEACHER_DIR
                if not (dest.exists() and dest.resolve() == ckpt.resolve()):
                    _copy_checkpoint(ckpt, dest)
            write_json_atomic(out / SESSION_FILE, self.to_dict())
        self._loaded_from = out.resolve()
        return out

    def _owns(self, out: Path) -> bool:
        """Whether the session saved in ``out`` is this one."""
        if self._loaded_from is not None and self._loaded_from == out.resolve():
            return True
        saved = read_json(out / SESSION_FILE)
        return isinstance(saved, dict) and saved.get("id") == self.id


def _copy_checkpoint(src: Path, dest: Path) -> None:
    """Copy a checkpoint directory into ``dest`` (kept when it already holds the same one).
    A ``dest`` that holds anything but a checkpoint's files is refused, not replaced."""
    if dest.exists():
        if not dest.is_dir():
            raise UTSDError(f"{dest} is a file utsd did not write; move it to save the session")
        own = {META, TENSORS, *(p.name for p in src.iterdir())}
        foreign = sorted(p.name for p in dest.iterdir() if p.name not in own)
        if foreign:
            raise UTSDError(
                f"{dest} holds files utsd did not write ({', '.join(foreign[:3])}); move them "
                "to save the session there"
            )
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
        spec, family = domain_spec(domain if domain is not None else stored_domain, None)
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
        with using_seeding(recorded_seeding(data, str(file))):  # the scheme it was made with
            session = owner.start(
                int(data["seed"]),
                validation_set=list(data["validation_set"]),
                mdp=data["mdp"],
                student=data["student"],
            )
        session.id = data["id"] if isinstance(data.get("id"), str) else session.id
        session._loaded_from = root.resolve()
        if data["initial_scores"] is not None:
            session._begin(check_scores(data["initial_scores"], len(session._thetas)))
        elif data["steps"]:  # a step is asked only after the initial scores are told
            raise UTSDError(
                f"{file} is damaged: it has {len(data['steps'])} step(s) but no initial_scores"
            )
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
