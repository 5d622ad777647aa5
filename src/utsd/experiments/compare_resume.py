"""What a ``utsd compare`` call may change in a comparison it resumes, and which of its teachers
the call works on (``--only``). Pure functions of stored configs and the directory's files."""

from __future__ import annotations

import glob
import json
import os
from collections.abc import Sequence
from typing import Any

from utsd.errors import UTSDError
from utsd.experiments.compare_config import CompareConfig
from utsd.runtime.seeding import LEGACY_SEEDING
from utsd.teachers import is_trainable


def trains_a_teacher(config: dict[str, Any]) -> bool:
    """Whether a comparison (its stored form) trains a learning teacher itself: one compared
    without a ``teacher_checkpoints`` entry. Only then do its ``train`` settings matter."""
    given = config.get("teacher_checkpoints") or {}
    return any(is_trainable(t) and t not in given for t in config.get("teachers") or [])


def resume_conflicts(
    earlier: dict[str, Any], now: dict[str, Any], runs_made: bool = True
) -> list[str]:
    """The settings that keep a comparison from being resumed with ``now`` (none: it may be).

    A comparison may be resumed with the same settings, or with teachers added to it, with
    held-out students appended to its list (student i keeps its seed, so the runs already made
    stay valid), or with more seeds (seed k's runs do not depend on how many there are). Where
    jobs run (``executor``, ``address``) does not change their results, nor do the ``train``
    settings of a comparison that trains no teacher (``--workers`` is stored there). Before any
    held-out run is made (``runs_made`` False) the settings of those runs alone
    (``student_backend``, ``lockstep_runs``) may change too: no trained teacher depends on them."""
    added = (
        "teachers",
        "teacher_options",
        "teacher_checkpoints",
        "teacher_mdp",
        "students",
        "seeds",
        "executor",
        "address",
    )
    if not trains_a_teacher(earlier) and not trains_a_teacher(now):
        added += ("train",)
    if not runs_made:
        added += ("student_backend", "lockstep_runs")
    # keys that a comparison written before they existed did not store hold their defaults
    # (a comparison stored without ``seeding`` was seeded by the legacy scheme)
    earlier = {
        **json.loads(json.dumps(CompareConfig().to_dict())),
        "seeding": LEGACY_SEEDING,
        **earlier,
    }
    changed = [
        _changed_key(k, earlier.get(k), now.get(k))
        for k in sorted(set(earlier) | set(now))
        if k not in added and earlier.get(k) != now.get(k)
    ]
    dropped = sorted(set(earlier.get("teachers", [])) - set(now.get("teachers", [])))
    if dropped:
        changed.append(f"teachers (dropped {', '.join(dropped)})")
    if int(now.get("seeds", 0)) < int(earlier.get("seeds", 0)):
        changed.append(f"seeds (fewer: {now.get('seeds')} < {earlier.get('seeds')})")
    old_students, new_students = earlier.get("students"), now.get("students")
    if isinstance(old_students, list) and isinstance(new_students, list):
        if new_students[: len(old_students)] != old_students:
            changed.append("students (the earlier ones must come first, unchanged)")
    elif old_students != new_students:
        changed.append("students")
    for key in ("teacher_options", "teacher_checkpoints", "teacher_mdp"):
        # a teacher already compared keeps its settings (none given stays none given)
        old, new = earlier.get(key) or {}, now.get(key) or {}
        moved = [t for t in earlier.get("teachers", []) if new.get(t) != old.get(t)]
        changed += [f"{key}.{t}" for t in moved]
    return changed


def _changed_key(key: str, old: Any, new: Any) -> str:
    """``key``, or ``key.sub, key.other`` where both are mappings (e.g. ``mdp.budget``)."""
    if isinstance(old, dict) and isinstance(new, dict):
        subs = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        return ", ".join(f"{key}.{k}" for k in subs)
    return key


def check_only(only: Sequence[str] | None, teachers: Sequence[str]) -> list[str]:
    """The teachers a call works on: ``only`` (each one of the comparison's; an entry may name
    seeds, ``meta@4``: :func:`only_seeds`), else all."""
    if not only:
        return list(teachers)
    names = [entry.split("@", 1)[0] for entry in only]
    unknown = [t for t in names if t not in teachers]
    if unknown:
        raise UTSDError(
            f"--only {','.join(unknown)}: not a teacher of this comparison "
            f"(its teachers: {', '.join(teachers)})"
        )
    return [t for t in teachers if t in names]


def only_seeds(only: Sequence[str] | None, seeds: range) -> dict[str, set[int]]:
    """The teachers whose trainings a call restricts to some seeds (``--only meta@4`` trains
    the meta-teacher's seed 4 only; ``meta@3,meta@4`` two of them), so that a long training
    can be split across processes or sittings; a teacher also named without seeds is not
    restricted. Its held-out runs wait for a call that trains every seed."""
    from utsd.teachers import is_trainable

    restricted: dict[str, set[int]] = {}
    bare = set()
    for entry in only or []:
        name, at, seed = entry.partition("@")
        if not at:
            bare.add(name)
            continue
        if not is_trainable(name):
            raise UTSDError(f"--only {entry}: {name} trains nothing; a seed names a training")
        try:
            k = int(seed)
        except ValueError:
            raise UTSDError(f"--only {entry}: the seed after @ must be an integer") from None
        if k not in seeds:
            raise UTSDError(
                f"--only {entry}: seed {k} is outside this comparison's seeds "
                f"({seeds.start}..{seeds.stop - 1})"
            )
        restricted.setdefault(name, set()).add(k)
    return {t: ks for t, ks in restricted.items() if t not in bare}


def any_run_made(root: str) -> bool:
    """Whether the comparison in ``root`` holds a finished held-out run (a ``summary.json``)."""
    pattern = os.path.join(glob.escape(root), "runs", "*", "*", "*", "summary.json")
    return any(glob.iglob(pattern))
