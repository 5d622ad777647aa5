"""Checkpoints: tensors in safetensors, everything else in JSON, written atomically.

A checkpoint directory holds ``tensors.safetensors`` (network weights, optimizer moments, replay
buffers: named numpy arrays) and ``meta.json`` (hyper-parameters, counters, the format version
and the names and shapes of the tensors, and the SHA-256 of the tensor file). Nothing is ever
pickled, so loading a checkpoint cannot run code. Both files are written to temporary siblings
and renamed into place, ``meta.json`` last, so an interrupted save leaves the previous checkpoint
readable. Loading verifies the checksum (a checkpoint written before checksums existed has none)
and refuses non-finite weights, so a damaged file is detected, not run.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from safetensors import SafetensorError
from safetensors.numpy import load_file, save_file

from utsd.errors import UTSDError
from utsd.runtime.rundir import read_json, umask_mode, write_json_atomic

TENSORS = "tensors.safetensors"
META = "meta.json"
FORMAT = 1


def save_checkpoint(
    directory: str | os.PathLike, tensors: Mapping[str, np.ndarray], meta: Mapping[str, Any]
) -> None:
    """Write ``tensors`` and JSON-able ``meta`` into ``directory`` (created if missing)."""
    path = Path(directory)
    path.mkdir(parents=True, exist_ok=True)
    arrays = {k: np.asarray(v, order="C") for k, v in tensors.items()}  # keeps 0-d shapes
    fd, tmp = tempfile.mkstemp(dir=path, prefix=f".{TENSORS}.", suffix=".tmp")
    os.close(fd)
    try:
        save_file(arrays, tmp)
        os.chmod(tmp, umask_mode())
        digest = file_sha256(tmp)
        os.replace(tmp, path / TENSORS)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    shapes = {k: list(v.shape) for k, v in arrays.items()}
    write_json_atomic(path / META, {"format": FORMAT, "shapes": shapes, "sha256": digest, **meta})


def file_sha256(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes (hex)."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_checkpoint(
    directory: str | os.PathLike, kind: str | None = None
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a checkpoint; a missing, corrupt or mismatched one raises :class:`UTSDError`.

    ``kind``, when given, must equal ``meta["kind"]`` (e.g. the teacher's registry name), so a
    single-task checkpoint is never loaded into a meta-teacher.
    """
    path = Path(directory)
    if not (path / META).is_file() or not (path / TENSORS).is_file():
        raise UTSDError(f"{path} is not a checkpoint (needs {META} and {TENSORS})")
    meta = read_json(path / META)
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise UTSDError(
            f"{path / META}: unknown checkpoint format "
            f"{meta.get('format') if isinstance(meta, dict) else meta!r}"
        )
    if kind is not None and meta.get("kind") != kind:
        raise UTSDError(f"{path} holds a {meta.get('kind')!r} checkpoint, not {kind!r}")
    digest = meta.get("sha256")
    if digest is not None and file_sha256(path / TENSORS) != digest:
        raise UTSDError(f"{path / TENSORS} is damaged: its SHA-256 does not match {META}")
    try:
        tensors = load_file(str(path / TENSORS))
    except (SafetensorError, OSError, ValueError) as exc:
        raise UTSDError(f"{path / TENSORS} is corrupt: {exc}") from None
    bad = sorted(
        k
        for k, v in tensors.items()
        if np.issubdtype(v.dtype, np.floating) and not np.all(np.isfinite(v))
    )
    if bad:
        raise UTSDError(
            f"{path / TENSORS} holds non-finite values in {', '.join(bad[:5])}"
            + (f" and {len(bad) - 5} more" if len(bad) > 5 else "")
        )
    shapes = meta.get("shapes", {})
    if set(shapes) != set(tensors) or any(
        list(tensors[k].shape) != list(s) for k, s in shapes.items()
    ):
        raise UTSDError(f"{path}: {TENSORS} does not match {META} (an interrupted or mixed save)")
    return tensors, meta


#: Inside a training directory: ``checkpoints/<name>/`` and a pointer to the newest one.
CHECKPOINTS = "checkpoints"
LATEST = "latest.json"


def policy_checkpoint_name(name: str) -> str:
    """The folder name ``utsd compact`` gives the policy-only copy of checkpoint ``name``."""
    return f"{name}-policy"


def resolve_checkpoint(path: str | os.PathLike) -> Path:
    """A checkpoint directory from itself, its ``checkpoints/`` folder, or the training
    directory that holds it (``utsd train-teacher --out DIR``): the newest one."""
    path = Path(path)
    if (path / META).is_file():
        return path
    for folder in (path / CHECKPOINTS, path):
        if (folder / LATEST).is_file():
            pointer = read_json(folder / LATEST)
            name = pointer.get("checkpoint") if isinstance(pointer, dict) else None
            if not isinstance(name, str) or not (folder / name / META).is_file():
                raise UTSDError(f"{folder / LATEST} points to a missing checkpoint {name!r}")
            return folder / name
    raise UTSDError(
        f"no teacher checkpoint in {path} (expected {META} or "
        f"{CHECKPOINTS}/{LATEST}; train one with utsd train-teacher)"
    )


def checkpoint_kind(path: str | os.PathLike) -> str:
    """The teacher registry name a checkpoint was saved by."""
    meta = read_json(resolve_checkpoint(path) / META)
    kind = meta.get("kind") if isinstance(meta, dict) else None
    if not isinstance(kind, str):
        raise UTSDError(f"{path}: checkpoint metadata names no teacher kind")
    return kind
