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


#: How the kinds of run directory are named in messages.
KIND_LABELS = {"run": "run", "train": "training", "compare": "comparison", "transfer": "transfer"}
#: The manifest utsd writes into every directory it creates: what it is and whether it finished.
MANIFEST = ".utsd-run.json"
#: Entries of a run directory that utsd writes (``--overwrite`` removes these and nothing else).
OWN_ENTRIES = frozenset(
    {
        MANIFEST,
        "summary.json",
        "config.yaml",
        "metrics.jsonl",
        "results.json",
        "report.md",
        "steps.jsonl",
        "curves.csv",
        "runs",
        "train",
        "figures",
        "checkpoints",
        "tensorboard",
        "error.log",
    }
)


def read_manifest(path: str | os.PathLike) -> dict[str, Any] | None:
    """The manifest of a run directory, or None if utsd did not make it (or it is unreadable)."""
    try:
        with open(Path(path) / MANIFEST) as fh:
            data = json.load(fh)
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _clear_own_entries(path: Path) -> None:
    import shutil

    for entry in path.iterdir():
        if entry.name in OWN_ENTRIES:
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()


def prepare_run_dir(
    path: str | os.PathLike, overwrite: bool = False, kind: str = "run", retry: bool = False
) -> Path:
    """Create ``path`` for a new run of ``kind`` and write its manifest (not complete yet).

    - A new or empty directory is used as it is.
    - A directory utsd made (its manifest) for a run that finished is refused unless
      ``overwrite``; one whose run did not finish is refused too (resume it, or overwrite it),
      except with ``retry`` (a command that simply starts again, ``utsd run``).
    - ``overwrite`` removes only the entries utsd writes (:data:`OWN_ENTRIES`) of a directory
      with a manifest; anything else in it is left as it is.
    - A directory that holds files but no manifest is refused: utsd did not write it (a run
      made before manifests existed counts as utsd's for resuming, never for overwriting).
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UTSDError(f"output path {path} exists and is not a directory")
    if path.is_dir() and any(path.iterdir()):
        manifest = read_manifest(path)
        if manifest is None:
            legacy = [m for m in RUN_MARKERS if (path / m).exists()]
            what = (
                (
                    f"an earlier run made before run manifests ({', '.join(legacy)}); remove it "
                    "yourself or choose another --out"
                )
                if legacy
                else ("files utsd did not write; choose a new or empty --out")
            )
            raise UTSDError(f"output directory {path} holds {what}")
        done = bool(manifest.get("complete"))
        if not overwrite and not (retry and not done):
            state = "finished" if done else "not finished"
            hint = "pass --overwrite" if done else "pass --resume to continue it, or --overwrite"
            what = KIND_LABELS.get(str(manifest.get("kind")), "run")
            raise UTSDError(
                f"output directory {path} holds an earlier {what} ({state}); choose another "
                f"--out or {hint}"
            )
        _clear_own_entries(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UTSDError(f"cannot create output directory {path}: {exc.strerror}") from None
    if not os.access(path, os.W_OK):
        raise UTSDError(f"output directory {path} is not writable")
    write_manifest(path, kind, complete=False)
    return path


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
    """Mark a run directory's run as finished. A directory without a manifest (a run made
    before manifests existed, resumed) is left as it is."""
    if read_manifest(path) is not None:
        write_manifest(path, kind, complete=True)
