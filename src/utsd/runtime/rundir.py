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


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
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


def prepare_run_dir(path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Create ``path`` for a new run; refuse a directory that holds an earlier run.

    With ``overwrite`` the earlier run's files are replaced as the new run writes its own.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UTSDError(f"output path {path} exists and is not a directory")
    if path.is_dir() and not overwrite:
        found = [m for m in RUN_MARKERS if (path / m).exists()]
        if found:
            raise UTSDError(
                f"output directory {path} holds an earlier run ({', '.join(found)}); "
                "choose another --out or pass --overwrite"
            )
    path.mkdir(parents=True, exist_ok=True)
    return path
