"""Teacher-MDP transitions on record, read back for the student simulator.

Every sequence utsd runs writes, per teacher step, the full transition the teacher saw:

- ``utsd run``, ``compare``, ``transfer``: ``steps.jsonl`` beside ``summary.json`` in each run
  directory, one row per step with ``student`` (the spec), ``step``, ``theta``,
  ``student_steps``, ``validation_before`` / ``validation_after`` (the score vector Enc(π) on
  the validation set, in its order) and ``test_before`` / ``test_after`` (the test scores
  where they were measured, else null). The summary holds the run's ``validation_set``, its
  ``budget`` and the digests ``validation_set_sha256`` / ``test_set_sha256``;
- ``utsd train-teacher``: ``transitions.jsonl`` in the training directory, the same rows with
  ``episode``, ``budget``, the two digests and ``simulated`` (episodes of simulated students,
  never read back as data);
- ask/tell sessions: ``session.json`` (the told score vector of every step; no test scores).

Records written before transitions were kept (steps rows with only the mean scores) stay
readable: their rows are counted and skipped (:attr:`TransitionData.skipped`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from utsd.errors import UTSDError
from utsd.runtime.rundir import read_jsonl

#: The file of a training directory's transitions.
TRANSITIONS_FILE = "transitions.jsonl"


def theta_digest(family, thetas: Sequence[Any]) -> str:
    """A short sha256 of a θ list in its order (the identity of a validation or test set)."""
    text = json.dumps([family.theta_to_json(t) for t in thetas], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def json_digest(values: Sequence[Any]) -> str:
    """:func:`theta_digest` of θ already in their JSON form."""
    text = json.dumps(list(values), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclasses.dataclass
class Transition:
    """One teacher step of one student: before → θ → after."""

    source: str
    sequence: str  # the sequence it belongs to (run directory, or training dir + episode)
    teacher: str
    student: str  # the student's spec string
    step: int  # 1-based: the step that trained on θ
    theta: Any  # θ as JSON
    budget: int
    validation_before: np.ndarray
    validation_after: np.ndarray
    test_before: np.ndarray | None
    test_after: np.ndarray | None
    validation_sha: str
    test_sha: str | None


@dataclasses.dataclass
class TransitionData:
    """Transitions read from record directories, with what was skipped and why."""

    transitions: list[Transition]
    validation_sets: dict[str, list[Any]]  # digest -> θ list (JSON)
    sources: list[str]
    skipped: dict[str, int] = dataclasses.field(default_factory=dict)

    def sequences(self) -> dict[str, list[Transition]]:
        """Transitions grouped by sequence, in step order."""
        out: dict[str, list[Transition]] = {}
        for tr in self.transitions:
            out.setdefault(tr.sequence, []).append(tr)
        for rows in out.values():
            rows.sort(key=lambda r: r.step)
        return out

    def skip(self, why: str, count: int = 1) -> None:
        self.skipped[why] = self.skipped.get(why, 0) + count


def _vector(value: Any) -> np.ndarray | None:
    return None if value is None else np.asarray(value, dtype=np.float64)


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


def _from_row(row, source, sequence, teacher, budget, val_sha, test_sha) -> Transition:
    return Transition(
        source=source,
        sequence=sequence,
        teacher=teacher,
        student=str(row["student"]),
        step=int(row["step"]),
        theta=row["theta"],
        budget=int(row.get("budget", budget)),
        validation_before=_vector(row["validation_before"]),
        validation_after=_vector(row["validation_after"]),
        test_before=_vector(row.get("test_before")),
        test_after=_vector(row.get("test_after")),
        validation_sha=row.get("validation_set_sha256", val_sha),
        test_sha=row.get("test_set_sha256", test_sha),
    )


def _read_run(folder: Path, data: TransitionData) -> None:
    summary = _read_json(folder / "summary.json")
    if summary is None:
        data.skip("run without a readable summary.json")
        return
    rows = read_jsonl(folder / "steps.jsonl")
    if any(r.get("simulated") for r in rows):
        data.skip("transitions of simulated students", len(rows))
        return
    full = [r for r in rows if "validation_after" in r and "student" in r]
    if len(full) < len(rows):
        data.skip("steps written before transitions were recorded", len(rows) - len(full))
    if not full:
        return
    vset = summary.get("validation_set") or []
    val_sha = summary.get("validation_set_sha256") or json_digest(vset)
    data.validation_sets.setdefault(val_sha, vset)
    for row in full:
        data.transitions.append(
            _from_row(
                row,
                str(folder),
                str(folder),
                str(summary.get("teacher", "?")),
                int(summary.get("budget", 0)),
                val_sha,
                summary.get("test_set_sha256"),
            )
        )


def _read_training(folder: Path, data: TransitionData) -> None:
    import yaml

    try:
        config = yaml.safe_load((folder / "config.yaml").read_text()) or {}
    except (OSError, yaml.YAMLError):
        config = {}
    vset = config.get("validation") if isinstance(config.get("validation"), list) else None
    teacher = str(config.get("teacher", "?"))
    for row in read_jsonl(folder / TRANSITIONS_FILE):
        if row.get("simulated"):
            data.skip("transitions of simulated students")
            continue
        try:
            tr = _from_row(row, str(folder), f"{folder}#{row['episode']}", teacher, 0, "", None)
        except (KeyError, TypeError, ValueError):
            data.skip("unreadable transition rows")
            continue
        if vset is not None and tr.validation_sha not in data.validation_sets:
            if json_digest(vset) == tr.validation_sha:
                data.validation_sets[tr.validation_sha] = vset
        data.transitions.append(tr)


def _read_session(folder: Path, data: TransitionData) -> None:
    session = _read_json(folder / "session.json")
    if session is None or session.get("kind") != "utsd-design-session":
        return
    before, vset = session.get("initial_scores"), session.get("validation_set") or []
    sha = json_digest(vset)
    data.validation_sets.setdefault(sha, vset)
    budget = int((session.get("mdp") or {}).get("budget", 0))
    for t, step in enumerate(session.get("steps") or [], start=1):
        if before is None or step.get("scores") is None:
            break
        row = {
            "student": session.get("student", "?"),
            "step": t,
            "theta": step["theta"],
            "validation_before": before,
            "validation_after": step["scores"],
        }
        data.transitions.append(
            _from_row(row, str(folder), str(folder), str(session.get("teacher")), budget, sha, None)
        )
        before = step["scores"]


def record_dirs(paths: Iterable[str]) -> list[tuple[str, Path]]:
    """(kind, directory) of every record under ``paths``: ``run`` (summary.json), ``training``
    (transitions.jsonl) and ``session`` (session.json), in sorted order."""
    found = []
    for path in paths:
        root = Path(path)
        if not root.exists():
            raise UTSDError(f"{path}: no such directory")
        for marker, kind in (
            ("summary.json", "run"),
            (TRANSITIONS_FILE, "training"),
            ("session.json", "session"),
        ):
            hits = [root / marker] if (root / marker).is_file() else []
            hits += sorted(root.rglob(marker)) if root.is_dir() else []
            found += [(kind, p.parent) for p in dict.fromkeys(hits)]
    return sorted(set(found), key=lambda kd: (str(kd[1]), kd[0]))


def load_transitions(paths: Iterable[str]) -> TransitionData:
    """Every recorded transition under ``paths`` (directories searched recursively)."""
    paths = list(paths)
    data = TransitionData([], {}, [str(p) for p in paths])
    readers = {"run": _read_run, "training": _read_training, "session": _read_session}
    for kind, folder in record_dirs(paths):
        if kind == "run" and (folder / TRANSITIONS_FILE).is_file():
            continue
        readers[kind](folder, data)
    return data


def files_digest(paths: Iterable[str]) -> str:
    """sha256 over the record files a fit read (names and bytes, sorted): the data's identity
    in a simulator's provenance."""
    digest = hashlib.sha256()
    names = ("summary.json", "steps.jsonl", TRANSITIONS_FILE, "session.json", "config.yaml")
    for root in paths:
        files = sorted(
            {f for _, folder in record_dirs([root]) for n in names if (f := folder / n).is_file()}
        )
        for f in files:
            digest.update(str(f.relative_to(root) if f != Path(root) else f.name).encode())
            digest.update(f.read_bytes())
    return digest.hexdigest()
