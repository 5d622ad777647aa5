"""Run directories and atomic file writes.

Every file is written to a temporary sibling and renamed into place, so an interrupted run never
leaves a half-written summary, metrics file or checkpoint behind.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from utsd.errors import UTSDError
from utsd.runtime.lock import LOCK_FILE

#: Files whose presence means a directory holds an earlier run.
RUN_MARKERS = ("summary.json", "config.yaml", "metrics.jsonl", "results.json")


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def umask_mode() -> int:
    """The mode a new file gets under the user's umask (temporary files are created 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to a temporary sibling and rename it into place, with the mode of a file
    the user creates (their umask), so a reader never sees a half-written file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, umask_mode())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json_atomic(path: str | os.PathLike, data: Any) -> None:
    write_text_atomic(path, json.dumps(_jsonable(data), indent=2) + "\n")


def write_yaml_atomic(path: str | os.PathLike, data: Any) -> None:
    write_text_atomic(path, yaml.safe_dump(_jsonable(data), sort_keys=False))


def read_json(path: str | os.PathLike) -> Any:
    """Read a JSON file, with a clear error if it is missing or corrupt."""
    try:
        with open(path) as fh:
            return json.load(fh)
    except FileNotFoundError:
        raise UTSDError(f"{path} does not exist") from None
    except json.JSONDecodeError as exc:
        raise UTSDError(f"{path} is corrupt (not valid JSON: {exc})") from None


#: How the kinds of directory utsd writes are named in messages.
KIND_LABELS = {
    "run": "run",
    "train": "training",
    "compare": "comparison",
    "transfer": "transfer",
    "session": "ask/tell session",
    "validation-set": "validation set",
    "collect": "simulator data collection",
    "simulator": "student simulator",
}
#: The kinds a command continues with ``--resume`` (the others start again or are replaced).
RESUMABLE = ("train", "compare", "collect")
#: The manifest utsd writes into every directory it creates: what it is and whether it finished.
MANIFEST = ".utsd-run.json"
#: Entries that utsd writes into a directory of each kind (``--overwrite`` removes these, of
#: the kind the directory holds, and nothing else), besides :data:`COMMON_ENTRIES`.
KIND_ENTRIES: dict[str, frozenset[str]] = {
    "run": frozenset({"config.yaml", "summary.json", "steps.jsonl", "tensorboard"}),
    "train": frozenset(
        {"config.yaml", "metrics.jsonl", "transitions.jsonl", "checkpoints", "tensorboard"}
    ),
    "compare": frozenset({"config.yaml", "runs", "train", "results.json", "report.md", "figures"}),
    "transfer": frozenset({"results.json", "curves.csv"}),
    "session": frozenset({"session.json", "teacher"}),
    "validation-set": frozenset({"validation_set.json", "archive.png"}),
    "collect": frozenset({"config.yaml", "runs"}),
    "simulator": frozenset({"tensors.safetensors", "meta.json", "check"}),
}
COMMON_ENTRIES = frozenset({MANIFEST, "error.log"})
#: Every entry utsd writes into a directory of some kind.
OWN_ENTRIES = COMMON_ENTRIES.union(*KIND_ENTRIES.values())


def read_jsonl(path: str | os.PathLike) -> list[dict[str, Any]]:
    """The object rows of a JSONL file ([] where it is missing); a line cut off by an
    interruption, or one that is not an object, is skipped."""
    rows = []
    try:
        lines = Path(path).read_text().splitlines()
    except FileNotFoundError:
        return rows
    for line in lines:
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict):
            rows.append(row)
    return rows


def read_manifest(path: str | os.PathLike) -> dict[str, Any] | None:
    """The manifest of a run directory, or None if utsd did not make it (or it is unreadable)."""
    try:
        with open(Path(path) / MANIFEST) as fh:
            data = json.load(fh)
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _json_file(path: Path) -> Any:
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def directory_contents(path: str | os.PathLike) -> tuple[str, bool] | None:
    """What directory ``path`` holds, as (kind, finished), or None where it holds nothing (or
    does not exist). ``kind`` is a kind of :data:`KIND_LABELS` (from the manifest; sessions
    and validation sets, which have none, from their files), ``"legacy"`` (a run made before
    manifests existed) or ``"user"`` (files utsd did not write). Lock files do not count."""
    folder = Path(path)
    try:
        entries = [e for e in folder.iterdir() if not e.name.startswith(LOCK_FILE)]
    except (FileNotFoundError, NotADirectoryError):
        return None
    if not entries:
        return None
    manifest = read_manifest(folder)
    if manifest is not None:
        return str(manifest.get("kind")), bool(manifest.get("complete"))
    session = _json_file(folder / "session.json")
    if isinstance(session, dict) and session.get("kind") == "utsd-design-session":
        return "session", True
    vset = _json_file(folder / "validation_set.json")
    if isinstance(vset, dict) and "format" in vset and "thetas" in vset and "method" in vset:
        return "validation-set", True
    if any((folder / m).exists() for m in RUN_MARKERS):
        return "legacy", False
    return "user", False


def describe_contents(held: tuple[str, bool]) -> str:
    """``held`` (:func:`directory_contents`) in words: "a training (not finished)"."""
    kind, done = held
    if kind == "user":
        return "files utsd did not write"
    if kind == "legacy":
        return "an earlier run made before run manifests"
    label = KIND_LABELS.get(kind, "run")
    article = "an" if label[0] in "aeiou" else "a"
    if kind in ("session", "validation-set"):
        return f"{article} {label}"
    return f"{article} {label} ({'finished' if done else 'not finished'})"


def clear_own_entries(path: Path, kind: str) -> None:
    """Remove the entries utsd writes into a directory of ``kind`` (and nothing else)."""
    import shutil

    own = COMMON_ENTRIES | KIND_ENTRIES.get(kind, OWN_ENTRIES)
    for entry in path.iterdir():
        if entry.name in own:
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()


def claim_directory(
    path: str | os.PathLike,
    kind: str,
    *,
    overwrite: bool = False,
    retry: bool = False,
    resume: bool = False,
    flag: str = "--out",
    what: str = "output directory",
    wait: float = 0.0,
) -> tuple[Path, tuple[str, bool] | None]:
    """Create directory ``path`` if needed, take its lock (:mod:`utsd.runtime.lock`, held by
    this process until the run finishes) and check what it holds before anything is written
    there for a ``kind`` of output; return it with what it held (:func:`directory_contents`).

    - A new or empty directory is used as it is.
    - Files utsd did not write, and a run made before manifests, are refused (even with
      ``overwrite``: utsd never deletes what it did not write).
    - Output of ``kind`` that finished is refused unless ``overwrite``; one that did not finish
      too, unless ``retry`` (a command that simply starts again, ``utsd run``) or ``resume``.
    - Output of another kind is refused unless ``overwrite``.
    - ``overwrite`` removes only the entries utsd writes for the kind the directory holds
      (:data:`KIND_ENTRIES`); anything else in it stays.
    - ``resume``: the directory must hold output of ``kind`` (or a run made before manifests,
      for ``train`` and ``compare``); nothing is removed.

    ``wait``: seconds to wait for another process's lock (else it is refused at once).
    """
    from utsd.runtime.lock import holds_lock, lock_directory, unlock_directory

    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise UTSDError(f"{what} {folder} exists and is not a directory")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UTSDError(f"cannot create {what} {folder}: {exc.strerror}") from None
    if not os.access(folder, os.W_OK):
        raise UTSDError(f"{what} {folder} is not writable")
    had = holds_lock(folder)
    lock_directory(folder, what, wait=wait)
    try:
        held = directory_contents(folder)
        _check_claim(folder, kind, held, overwrite, retry, resume, flag, what)
        if held is not None and not resume:
            clear_own_entries(folder, held[0])
    except BaseException:
        if not had:
            unlock_directory(folder)
        raise
    return folder, held


def _check_claim(
    folder: Path,
    kind: str,
    held: tuple[str, bool] | None,
    overwrite: bool,
    retry: bool,
    resume: bool,
    flag: str,
    what: str,
) -> None:
    if held is None:
        return
    found, done = held
    label = KIND_LABELS.get(kind, "run")
    if found == "user":
        raise UTSDError(
            f"{what} {folder} holds files utsd did not write; choose a new or empty {flag}"
        )
    if found == "legacy":
        if resume and kind in RESUMABLE:
            return
        legacy = ", ".join(m for m in RUN_MARKERS if (folder / m).exists())
        raise UTSDError(
            f"{what} {folder} holds an earlier run made before run manifests ({legacy}); remove "
            f"it yourself or choose another {flag}"
        )
    if found != kind:
        if overwrite and not resume:
            return
        raise UTSDError(
            f"{what} {folder} holds {describe_contents(held)}, not a {label}; choose another "
            f"{flag}" + ("" if resume else ", or pass --overwrite to replace it")
        )
    if resume or overwrite or (retry and not done):
        return
    if done:
        hint = "pass --overwrite"
    elif kind in RESUMABLE:
        hint = "pass --resume to continue it, or --overwrite"
    else:
        hint = "pass --overwrite"
    state = (
        ""
        if found in ("session", "validation-set")
        else (" (finished)" if done else " (not finished)")
    )
    raise UTSDError(
        f"{what} {folder} holds an earlier {KIND_LABELS.get(found, 'run')}{state}; choose "
        f"another {flag} or {hint}"
    )


def prepare_run_dir(
    path: str | os.PathLike, overwrite: bool = False, kind: str = "run", retry: bool = False
) -> Path:
    """Create ``path`` for a new run of ``kind``, take its lock and write its manifest (not
    complete yet): :func:`claim_directory`'s checks, then the manifest. The lock is held until
    :func:`finish_run_dir` (or the process ends)."""
    folder, _ = claim_directory(path, kind, overwrite=overwrite, retry=retry)
    write_manifest(folder, kind, complete=False)
    return folder


def write_manifest(path: str | os.PathLike, kind: str, complete: bool) -> None:
    import time

    write_json_atomic(
        Path(path) / MANIFEST,
        {
            "utsd": "run directory",
            "kind": kind,
            "complete": bool(complete),
            "updated": time.strftime("%Y-%m-%dT%H:%M:%S"),
        },
    )


def finish_run_dir(path: str | os.PathLike, kind: str = "run") -> None:
    """Mark a run directory's run as finished and give up its lock. A directory without a
    manifest (a run made before manifests existed, resumed) is left as it is, and so is one
    already marked finished as this kind (a ``--resume`` with nothing left to do leaves the
    record byte for byte as it was, its ``MANIFEST.sha256`` included)."""
    from utsd.runtime.lock import unlock_directory

    manifest = read_manifest(path)
    if manifest is not None and not (
        manifest.get("kind") == kind and manifest.get("complete") is True
    ):
        write_manifest(path, kind, complete=True)
    unlock_directory(path)
