"""Checksum manifests of records: ``MANIFEST.sha256`` in a record directory lists the SHA-256 of
every file in it, one ``<hex digest>  <path>`` line per file (the format of ``sha256sum``, so
``sha256sum -c MANIFEST.sha256`` in the directory checks it too), sorted by path. Paths are
relative to the directory, with ``/`` between folders. The manifest itself and lock files are
not listed. ``utsd status --write-manifest DIR`` writes it, ``utsd status --verify DIR``
checks it (:func:`verify_checksums`).
"""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path

from utsd.errors import UTSDError
from utsd.runtime.lock import LOCK_FILE, directory_lock
from utsd.runtime.rundir import read_manifest, write_text_atomic

#: The checksum manifest's file name in a record directory.
CHECKSUM_FILE = "MANIFEST.sha256"
_LINE = re.compile(r"^([0-9a-f]{64})  (.+)$")


def record_files(root: str | os.PathLike) -> list[str]:
    """The files a manifest of ``root`` lists: every regular file under it (symbolic links
    are not followed), as sorted ``/``-separated relative paths, without the manifest itself
    and lock files."""
    root = Path(root)
    out = []
    for folder, dirs, files in os.walk(root):
        dirs.sort()
        for name in files:
            path = Path(folder) / name
            rel = path.relative_to(root).as_posix()
            if rel == CHECKSUM_FILE or name.startswith(LOCK_FILE) or not path.is_file():
                continue
            if path.is_symlink():
                continue
            if "\n" in rel or "\r" in rel:
                raise UTSDError(f"{path}: a file name with a line break cannot be listed")
            out.append(rel)
    return sorted(out)


def file_sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes, as 64 hex digits."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def checksums_text(root: str | os.PathLike) -> str:
    """The ``MANIFEST.sha256`` text of ``root`` as it is now."""
    root = Path(root)
    return "".join(f"{file_sha256(root / rel)}  {rel}\n" for rel in record_files(root))


def write_checksums(root: str | os.PathLike) -> Path:
    """Write ``root/MANIFEST.sha256`` for the files ``root`` holds now; its path. A directory
    whose run manifest says its run has not finished is refused (a record still being written
    gets its manifest once it is done), and the directory is locked while it is read, so no
    utsd command writes there meanwhile."""
    root = Path(root)
    if not root.is_dir():
        raise UTSDError(f"{root} is not a directory")
    run = read_manifest(root)
    if run is not None and not run.get("complete"):
        raise UTSDError(
            f"{root} holds a {run.get('kind', 'run')} that has not finished; write its "
            f"{CHECKSUM_FILE} once it is complete"
        )
    with directory_lock(root, "record"):
        text = checksums_text(root)
        if not text:
            raise UTSDError(f"{root} holds no files to list")
        write_text_atomic(root / CHECKSUM_FILE, text)
    return root / CHECKSUM_FILE


def read_checksums(root: str | os.PathLike) -> tuple[dict[str, str], list[str]]:
    """(digest by path, problems) of ``root/MANIFEST.sha256``; a malformed or repeated line is a
    problem. A directory without the file raises :class:`UTSDError`."""
    path = Path(root) / CHECKSUM_FILE
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise UTSDError(f"{root} has no {CHECKSUM_FILE} (utsd status --write-manifest)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UTSDError(f"{path} cannot be read: {exc}") from None
    digests: dict[str, str] = {}
    problems = []
    for number, line in enumerate(lines, start=1):
        match = _LINE.match(line)
        if match is None:
            problems.append(f"{CHECKSUM_FILE} line {number}: not '<sha256>  <path>'")
        elif match.group(2) in digests:
            problems.append(f"{CHECKSUM_FILE} line {number}: {match.group(2)} listed twice")
        else:
            digests[match.group(2)] = match.group(1)
    return digests, problems


def verify_checksums(root: str | os.PathLike) -> list[str]:
    """Everything in ``root`` that disagrees with its ``MANIFEST.sha256``, one line each
    (``PATH: changed``, ``PATH: missing``, ``PATH: not in MANIFEST.sha256``, or a malformed
    line of the manifest), sorted by path; empty when the record is as listed."""
    root = Path(root)
    digests, problems = read_checksums(root)
    present = set(record_files(root))
    rows = []
    for rel in sorted(present | set(digests)):
        if rel not in digests:
            rows.append(f"{rel}: not in {CHECKSUM_FILE}")
        elif rel not in present:
            rows.append(f"{rel}: missing")
        elif file_sha256(root / rel) != digests[rel]:
            rows.append(f"{rel}: changed")
    return problems + rows


def records_under(root: str | os.PathLike) -> list[Path]:
    """The directories a ``--verify`` of ``root`` checks: ``root`` itself where it has a
    ``MANIFEST.sha256``, else each directory right under it that has one (e.g. ``results/``)."""
    root = Path(root)
    if (root / CHECKSUM_FILE).is_file():
        return [root]
    if not root.is_dir():
        raise UTSDError(f"{root} is not a directory")
    found = sorted(p for p in root.iterdir() if p.is_dir() and (p / CHECKSUM_FILE).is_file())
    if not found:
        raise UTSDError(
            f"{root} has no {CHECKSUM_FILE}, and no directory right under it has one "
            "(utsd status --write-manifest DIR writes it)"
        )
    return found
