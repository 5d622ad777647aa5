"""Executors: run independent jobs (one student's training sequence each) serially or in
parallel worker processes.

The interface is one method, ``map(fn, jobs)``, yielding ``(index, result)`` as jobs finish, so
the Ray backend (:mod:`utsd.runtime.ray_executor`, ``executor="ray"``) plugs in without touching
teachers or experiments. ``fn`` and the jobs must be picklable (module-level functions, plain
data).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol


class Executor(Protocol):
    workers: int

    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Run ``fn(job)`` for every job; yield ``(index, result)`` in completion order."""
        ...


class SerialExecutor:
    """Runs jobs one after another in this process."""

    workers = 1

    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        for i, job in enumerate(jobs):
            yield i, fn(job)

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc: Any) -> None:
        return None


def _exit_with_parent(parent: int, interval: float = 1.0) -> None:
    """Leave this worker process as soon as the process that started it is gone.

    A parent killed by a signal (SIGTERM, SIGKILL, a closed terminal) runs none of its
    clean-up, and its pool's workers would otherwise go on training and writing into the run
    directories that a resumed command is using again. The worker stops mid-job; what it was
    writing is rewritten from its start on resume (files are replaced atomically).
    """
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(interval)
        os._exit(1)

    threading.Thread(target=watch, name="utsd-parent-watch", daemon=True).start()


def _die_with_parent(parent: int) -> bool:
    """On Linux, have the kernel kill this worker (SIGKILL) the moment the thread that
    started it ends (``prctl(PR_SET_PDEATHSIG)``): the process that started it killed outright
    included, so the worker never holds its memory on as an orphan. True where that is set."""
    import ctypes
    import signal
    import sys

    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(1, int(signal.SIGKILL), 0, 0, 0) != 0:  # PR_SET_PDEATHSIG = 1
            return False
    except (OSError, AttributeError):
        return False
    if os.getppid() != parent:  # gone before the request took effect
        os._exit(1)
    return True


def _worker_init(parent: int | None = None, die_with_parent: bool = False) -> None:
    import signal

    from utsd.runtime.seeding import setup_process

    # Ctrl-C reaches every process of the terminal's group: the parent stops the pool, so a
    # worker ignores it instead of printing a traceback of its own. It started with SIGINT
    # blocked (see ProcessExecutor._new_pool): one that came in the meantime is dropped here.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    setup_process(1)
    if parent is not None:
        if die_with_parent:
            _die_with_parent(parent)
        _exit_with_parent(parent)  # elsewhere (and as a second guard): a check every second


def _call(payload: tuple[Callable[[Any], Any], int, Any, int]) -> tuple[int, Any]:
    from utsd.runtime.seeding import using_seeding

    fn, index, job, scheme = payload
    with using_seeding(scheme):  # the parent's seeding scheme, whatever the worker ran before
        return index, fn(job)


class ProcessExecutor:
    """Runs jobs in ``workers`` spawned processes, each with one torch thread.

    One torch thread per process is what makes two processes scale on two cores; with more
    threads each they slow each other down many-fold.
    """

    def __init__(self, workers: int):
        self.workers = max(1, int(workers))
        self._pool: Any = None

    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        from utsd.runtime.seeding import seeding_scheme

        scheme = seeding_scheme()
        payload = [(fn, i, j, scheme) for i, j in enumerate(jobs)]
        if self._pool is not None:
            yield from self._pool.imap_unordered(_call, payload)
            return
        with self._new_pool() as pool:
            yield from pool.imap_unordered(_call, payload)

    def __enter__(self) -> ProcessExecutor:
        """Keep one pool for every ``map`` inside the ``with`` block: a loop that maps small
        batches (a teacher's training batches) pays the workers' start-up once."""
        self._pool = self._new_pool()
        return self

    def _new_pool(self) -> Any:
        import signal
        import threading

        def start(main: bool) -> Any:
            # the kernel's parent-death signal follows the thread that started a worker, so it
            # is asked for only where that is the main thread (it lives as long as the process)
            return mp.get_context("spawn").Pool(
                self.workers, initializer=_worker_init, initargs=(os.getpid(), main)
            )

        if threading.current_thread() is not threading.main_thread():
            return start(False)
        # A Ctrl-C while the workers are being started waits until they are: interrupted
        # half-way, a worker would read its start-up data from a closed pipe and print a
        # traceback. The workers start with SIGINT blocked (a signal mask survives fork and
        # exec), so one sent to the whole process group meanwhile cannot reach them either.
        pending: list[int] = []
        handler = signal.signal(signal.SIGINT, lambda signum, frame: pending.append(signum))
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            pool = start(True)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
            signal.signal(signal.SIGINT, handler)
        if pending:
            pool.terminate()
            pool.join()
            if callable(handler):
                handler(signal.SIGINT, None)  # the process's own handler (it raises)
            raise KeyboardInterrupt
        return pool

    def __exit__(self, *exc: Any) -> None:
        self._pool.terminate()
        self._pool.join()
        self._pool = None


def default_workers() -> int:
    return max(
        1,
        len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1),
    )


#: Memory a worker process needs: about 250 MB once torch and utsd are imported, and a
#: student's training on top (measured on Bit-Flipping; larger students need more).
WORKER_MEMORY = 512 * 2**20
#: Worker processes per CPU at most. More workers than CPUs only slow each other down, but
#: a training's results depend on its worker count, so a count above the CPUs is allowed (to
#: redo a training made on a larger machine), up to this many per CPU.
WORKERS_PER_CPU = 4


def available_memory() -> int | None:
    """Bytes of memory this process's workers could use: what the kernel reports available
    (``MemAvailable``), within the cgroup's limit where there is one; None where unknown."""
    sizes = []
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    sizes.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    try:
        with open("/sys/fs/cgroup/memory.max") as fh:
            limit = fh.read().strip()
        with open("/sys/fs/cgroup/memory.current") as fh:
            current = int(fh.read().strip())
        if limit != "max":
            sizes.append(max(0, int(limit) - current))
    except (OSError, ValueError):
        pass
    return min(sizes) if sizes else None


def worker_limit() -> tuple[int, str]:
    """(most worker processes this machine can hold, why, in words): :data:`WORKERS_PER_CPU`
    per CPU, and no more than the available memory holds at :data:`WORKER_MEMORY` each."""
    cpus = default_workers()
    limit, why = cpus * WORKERS_PER_CPU, f"{cpus} CPUs, at most {WORKERS_PER_CPU} workers each"
    memory = available_memory()
    if memory is not None:
        by_memory = max(1, memory // WORKER_MEMORY)
        if by_memory < limit:
            limit = by_memory
            why = (
                f"{memory / 2**30:.1f} GiB of memory available, about "
                f"{WORKER_MEMORY / 2**30:.1f} GiB per worker"
            )
    return int(limit), why


def check_capacity(
    workers: int | None, executor: str = "process", address: str | None = None
) -> None:
    """Refuse more local worker processes than this machine can hold (:func:`worker_limit`),
    in one line, before any is started: hundreds of them used up its memory for minutes.
    Ray's workers (``executor="ray"``) are the cluster's to place."""
    if workers is None or executor != "process":
        return
    limit, why = worker_limit()
    if int(workers) > limit:
        from utsd.errors import UTSDError

        raise UTSDError(
            f"workers={workers}: this machine can hold at most {limit} worker processes "
            f"({why}); give --workers {limit} or fewer"
        )


def check_workers(workers: int | None) -> None:
    """Refuse a worker count that is not a positive integer (None: one per core)."""
    from utsd.errors import UTSDError

    if workers is not None and (
        not isinstance(workers, int) or isinstance(workers, bool) or workers < 1
    ):
        raise UTSDError(f"workers={workers!r} must be a positive integer")


EXECUTORS = ("process", "ray")


def check_executor(executor: str, address: str | None = None) -> None:
    """Refuse an unknown executor, and an address for anything but Ray."""
    from utsd.errors import UTSDError

    if executor not in EXECUTORS:
        raise UTSDError(f"unknown executor {executor!r}; choose one of: {', '.join(EXECUTORS)}")
    if address is not None and executor != "ray":
        raise UTSDError("--address is the Ray cluster to join: give it with --executor ray")
    if address is not None and (not isinstance(address, str) or not address):
        raise UTSDError(f"address={address!r} must be 'auto' or HOST:PORT")


def executor_workers(
    workers: int | None, executor: str = "process", address: str | None = None
) -> int:
    """The number of workers: ``workers``, or one per core (of the Ray cluster when joining
    one)."""
    check_workers(workers)
    check_executor(executor, address)
    if workers is not None:
        check_capacity(workers, executor, address)
        return int(workers)
    if executor == "ray" and address is not None:
        from utsd.runtime.ray_executor import cluster_workers

        return cluster_workers(address)
    # one per core, within what the memory holds
    return min(default_workers(), worker_limit()[0])


def make_executor(
    workers: int | None = None, executor: str = "process", address: str | None = None
) -> Executor:
    """A serial executor for one worker, local processes for more (default: one per core);
    with ``executor="ray"``, Ray tasks on a local Ray or the cluster at ``address``."""
    n = executor_workers(workers, executor, address)
    if executor == "ray":
        from utsd.runtime.ray_executor import RayExecutor, import_ray

        import_ray()
        return RayExecutor(n, address)
    return SerialExecutor() if n <= 1 else ProcessExecutor(n)
