"""One writer per directory: a lock file that names the process holding it.

Every command and API call that writes a run, a training, a comparison, a transfer, an
ask/tell session or a validation set takes the lock of its directory first
(:func:`lock_directory`), and a second writer is refused with one line naming the holder.
The lock is the file ``DIR/.utsd-lock``, created with ``O_EXCL`` (so exactly one process can
create it), holding the holder's pid, host, process start time and command. It is removed
when the run finishes (:func:`~utsd.runtime.rundir.finish_run_dir`), when the call that took
it ends (:func:`releasing_locks`), and when the process exits. A process killed outright
leaves it behind: a lock whose process is gone (on this host: no such pid, a zombie, or a pid
reused by a later process) is stale, and the next writer takes it over with a note on stderr.
A lock held on another host cannot be checked from here and is never taken over.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import json
import os
import socket
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from utsd.errors import UTSDError

#: The lock file inside a locked directory.
LOCK_FILE = ".utsd-lock"
#: A lock file that holds nothing readable yet is being written by its creator; older than
#: this, its creator died between creating and writing it.
UNWRITTEN_GRACE_SECONDS = 10.0

F = TypeVar("F", bound=Callable[..., Any])

#: Locks this process holds: (resolved directory, lock file name) -> the token in the file.
_held: dict[tuple[Path, str], str] = {}


class DirectoryBusy(UTSDError):
    """Another live process holds the directory's lock."""


def _start_time(pid: int) -> str | None:
    """The start time of process ``pid`` in clock ticks since boot (Linux), else None."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def _zombie(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except (OSError, IndexError):
        return False


def process_alive(pid: int, started: str | None = None) -> bool:
    """Whether process ``pid`` of this host is running (and, where ``started`` is known, is
    the process that started then, not a later one given the same pid)."""
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # another user's process: it exists
    if _zombie(pid):
        return False
    now = _start_time(pid)
    return started is None or now is None or now == started


def _holder_record(token: str) -> dict[str, Any]:
    prog = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else "python"
    if prog in ("__main__.py", "-m", "-c"):  # python -m utsd.cli, or a script given inline
        prog = "utsd" if prog == "__main__.py" else "python"
    argv = [prog, *sys.argv[1:3]] if sys.argv else []
    return {
        "utsd": "directory lock",
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "started": _start_time(os.getpid()),
        "command": " ".join(argv),
        "since": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "token": token,
    }


def _describe(holder: dict[str, Any]) -> str:
    what = f"pid {holder.get('pid')} on {holder.get('host')}"
    if holder.get("command"):
        what += f" ({holder['command']})"
    if holder.get("since"):
        what += f", since {holder['since']}"
    return what


def _read(lock: Path) -> tuple[str, dict[str, Any] | None]:
    """(the lock file's text, its record or None where it is unreadable or not written yet)."""
    try:
        text = lock.read_text()
    except FileNotFoundError:
        return "", {}
    except OSError:
        return "", None
    try:
        data = json.loads(text)
    except ValueError:
        return text, None
    return text, data if isinstance(data, dict) else None


def _stale(lock: Path, holder: dict[str, Any] | None) -> bool:
    """Whether the lock's holder is gone (a lock of another host is never stale here)."""
    if holder is None:  # created, never written: its creator died in between, or is writing
        try:
            return time.time() - lock.stat().st_mtime > UNWRITTEN_GRACE_SECONDS
        except OSError:
            return False
    if holder.get("host") != socket.gethostname():
        return False
    pid = holder.get("pid")
    return not process_alive(pid if isinstance(pid, int) else -1, holder.get("started"))


def _take_over(lock: Path, seen: str) -> bool:
    """Remove the stale lock whose text was ``seen``; False where another process replaced it
    first (then it is that process's, and is left in place)."""
    grave = lock.with_name(f"{LOCK_FILE}.stale-{os.getpid()}-{uuid.uuid4().hex[:8]}")
    try:
        os.rename(lock, grave)
    except FileNotFoundError:
        return True  # gone already: try to create it again
    try:
        if grave.read_text() != seen:  # a live lock created since: put it back
            with contextlib.suppress(FileExistsError):
                os.link(grave, lock)
            return False
        return True
    finally:
        grave.unlink(missing_ok=True)


def lock_directory(
    path: str | os.PathLike,
    what: str = "output directory",
    *,
    name: str = LOCK_FILE,
    wait: float = 0.0,
) -> Path:
    """Take the lock of directory ``path`` (which must exist) for this process, or raise
    :class:`DirectoryBusy` naming the process that holds it. Taking a lock this process holds
    already is a no-op. ``name``: the lock file (a part of the directory locked on its own,
    e.g. one teacher's runs of a comparison); ``wait``: seconds to wait for a busy lock (for
    short critical sections), else refuse at once. Returns the lock file."""
    folder = Path(path)
    key = (folder.resolve(), name)
    lock = folder / name
    if key in _held:
        _, holder = _read(lock)
        if holder and holder.get("token") == _held[key]:
            return lock
        del _held[key]  # removed or replaced behind our back: take it again
    token = uuid.uuid4().hex
    record = json.dumps(_holder_record(token)) + "\n"
    deadline = time.monotonic() + wait
    attempts = 0
    while True:
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            seen, holder = _read(lock)
            attempts += 1
            if attempts > 50:
                raise DirectoryBusy(
                    f"{what} {folder}: its lock keeps changing hands; try again"
                ) from None
            if holder == {}:
                continue  # removed in between: try again
            if not _stale(lock, holder):
                if time.monotonic() < deadline:
                    attempts -= 1  # waiting for a live holder is not a change of hands
                    time.sleep(0.1)
                    continue
                who = _describe(holder) if holder else "a process that is taking it now"
                raise DirectoryBusy(
                    f"{what} {folder} is in use by another utsd command: {who}; wait for it to "
                    f"finish (or, if that process is gone, remove {lock})"
                ) from None
            if _take_over(lock, seen):
                gone = _describe(holder) if holder else "a lock never written"
                print(
                    f"note: {what} {folder}: took over the lock of {gone}, whose process is gone",
                    file=sys.stderr,
                )
            continue
        except FileNotFoundError:
            raise UTSDError(f"{what} {folder} does not exist") from None
        except PermissionError:
            raise UTSDError(f"{what} {folder} is not writable") from None
        except OSError as exc:
            raise UTSDError(f"cannot lock {what} {folder}: {exc.strerror}") from None
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(record)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            lock.unlink(missing_ok=True)
            raise UTSDError(f"cannot lock {what} {folder}: {exc.strerror}") from None
        _held[key] = token
        return lock


def unlock_directory(path: str | os.PathLike, name: str = LOCK_FILE) -> None:
    """Give up this process's lock of ``path`` (nothing if it holds none)."""
    folder = Path(path)
    token = _held.pop((folder.resolve(), name), None)
    if token is None:
        return
    lock = folder / name
    _, holder = _read(lock)
    if holder and holder.get("token") == token:
        lock.unlink(missing_ok=True)


def holds_lock(path: str | os.PathLike, name: str = LOCK_FILE) -> bool:
    """Whether this process holds the lock ``name`` of ``path``."""
    return (Path(path).resolve(), name) in _held


@contextlib.contextmanager
def directory_lock(
    path: str | os.PathLike,
    what: str = "output directory",
    *,
    name: str = LOCK_FILE,
    wait: float = 0.0,
) -> Iterator[Path]:
    """Hold the lock of ``path`` inside the block (one this process held before stays held)."""
    had = holds_lock(path, name)
    lock = lock_directory(path, what, name=name, wait=wait)
    try:
        yield lock
    finally:
        if not had:
            unlock_directory(path, name)


def releasing_locks(fn: F) -> F:
    """Release, when ``fn`` returns or raises, every lock it took and did not give up (a run
    that failed half-way): a caller in the same process may retry, another process may
    take over."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        before = set(_held)
        try:
            return fn(*args, **kwargs)
        finally:
            for folder, name in set(_held) - before:
                unlock_directory(folder, name)

    return wrapper  # type: ignore[return-value]


@atexit.register
def _release_all() -> None:
    for folder, name in list(_held):
        with contextlib.suppress(OSError):
            unlock_directory(folder, name)
