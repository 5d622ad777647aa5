"""Ctrl-C in the utsd program: one line, never a traceback, wherever it lands.

- While the program starts (its imports take seconds), SIGINT ends it at once with one line:
  nothing has been written yet.
- While a command runs, the first SIGINT stops it (``KeyboardInterrupt``: the command prints
  ``interrupted; finished files are kept``); later ones — a second Ctrl-C, or the copy that
  ``timeout`` and ``kill -INT -PGID`` send to every process of the group — are ignored, so
  the clean-up is not interrupted in turn.
- Once the command is done, SIGINT is ignored: the interpreter's exit (atexit handlers such as
  tqdm's monitor) is never interrupted.

Worker processes start with SIGINT blocked and ignore it (:mod:`utsd.runtime.executor`).
A program that imports ``utsd.cli`` (tests, a notebook) keeps its own SIGINT handling.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator


def running_as_program() -> bool:
    """Whether this process is the utsd command (the console script, or ``python -m
    utsd.cli``), not a program that imports ``utsd.cli``."""
    argv0 = sys.argv[0] if sys.argv else ""
    # "-m" while ``python -m utsd.cli`` imports the package, then the path of its __main__
    return os.path.basename(argv0) in ("utsd", "-m") or argv0.endswith(
        os.path.join("utsd", "cli", "__main__.py")
    )


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _while_starting(signum: int, frame: object) -> None:
    os.write(2, b"interrupted\n")
    os._exit(130)


def guard_startup() -> None:
    """Until the command starts, SIGINT ends the utsd program with one line (no traceback
    from inside an import)."""
    if running_as_program() and _main_thread():
        signal.signal(signal.SIGINT, _while_starting)


def _first_interrupt(signum: int, frame: object) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the clean-up must not be interrupted
    raise KeyboardInterrupt


@contextlib.contextmanager
def command_signals() -> Iterator[None]:
    """SIGINT while a command runs (see the module docstring)."""
    if not _main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, _first_interrupt)
    try:
        yield
    finally:
        if running_as_program():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        elif previous is not None:
            signal.signal(signal.SIGINT, previous)
