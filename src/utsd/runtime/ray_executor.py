"""A Ray backend of the executor: the same jobs as the process pool, as Ray tasks, on one machine
or a cluster (``--executor ray``; ``pip install -e ".[ray]"``).

A job becomes one task of one CPU that runs ``fn(job)`` with one torch thread
(``setup_process(1)``), so the same jobs give the same results as in worker processes. At most
``workers`` tasks are in flight at once, so ``--workers`` means the same as with the process
pool. A task whose worker process dies (killed, out of memory, a node lost) is run again by Ray,
up to ``max_retries`` times; an exception raised by the job itself is not retried and reaches
the caller as it would from a local process. Jobs write their own run directories into the
paths they are given (atomically), so on a cluster ``--out`` must be a path that every node
sees (a shared file system).

Ray is started once per process and kept until the process exits: without ``address`` a local
Ray with one CPU per core of this machine, with ``address="auto"`` (or ``HOST:PORT``) the
running cluster is joined. A Ray already initialized by the caller is used as it is.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

from utsd.errors import UTSDError

#: How often a task whose worker died is run again.
MAX_RETRIES = 3


def import_ray() -> Any:
    """``ray``, or a one-line error naming the extra that installs it."""
    try:
        import ray
    except ImportError:
        raise UTSDError(
            'the ray executor needs Ray: pip install -e ".[ray]" (or pip install "ray>=2.6")'
        ) from None
    return ray


def ensure_ray(address: str | None = None, num_cpus: int | None = None) -> Any:
    """Connect to Ray once per process: a local Ray with ``num_cpus`` CPUs (default: this
    machine's cores), or the cluster at ``address`` (``auto``: the one running here)."""
    ray = import_ray()
    if ray.is_initialized():
        return ray
    from utsd.runtime.executor import default_workers

    try:
        if address is None:  # a Ray of its own, even where a cluster runs on this node
            ray.init(
                address="local",
                num_cpus=num_cpus or default_workers(),
                include_dashboard=False,
                logging_level="warning",
                log_to_driver=True,
            )
        else:
            ray.init(address=address, logging_level="warning")
    except ConnectionError as exc:
        raise UTSDError(f"cannot join the Ray cluster at {address!r}: {exc}") from None
    return ray


def cluster_workers(address: str | None = None) -> int:
    """One worker per CPU of the Ray cluster (a local Ray: one per core of this machine)."""
    ray = ensure_ray(address)
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def _ray_call(fn: Callable[[Any], Any], job: Any, scheme: int | None = None) -> Any:
    from utsd.runtime.seeding import setup_process, using_seeding

    setup_process(1)
    with using_seeding(scheme):  # the caller's seeding scheme
        return fn(job)


class RayExecutor:
    """Runs jobs as Ray tasks of one CPU each, at most ``workers`` at a time."""

    def __init__(self, workers: int, address: str | None = None, max_retries: int = MAX_RETRIES):
        self.workers = max(1, int(workers))
        self.address = address
        self.max_retries = max_retries

    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        from utsd.runtime.seeding import seeding_scheme

        ray = ensure_ray(self.address)
        task = ray.remote(num_cpus=1, max_retries=self.max_retries)(_ray_call)
        fn_ref = ray.put(fn)
        scheme = seeding_scheme()
        pending: dict[Any, int] = {}
        queue = iter(enumerate(jobs))
        try:
            for i, job in queue:
                pending[task.remote(fn_ref, job, scheme)] = i
                if len(pending) >= self.workers:
                    break
            while pending:
                (ref,), _ = ray.wait(list(pending), num_returns=1)
                i = pending.pop(ref)
                result = self._get(ray, ref)
                for j, job in queue:
                    pending[task.remote(fn_ref, job, scheme)] = j
                    break
                yield i, result
        finally:
            for ref in pending:  # stopped early (an error, Ctrl-C): leave nothing running
                ray.cancel(ref, force=True)

    @staticmethod
    def _get(ray: Any, ref: Any) -> Any:
        try:
            return ray.get(ref)
        except ray.exceptions.RayTaskError as exc:
            cause = getattr(exc, "cause", None)
            if isinstance(cause, Exception):  # the job's own error, as a local one would be
                raise cause from None
            raise

    def __enter__(self) -> RayExecutor:
        ensure_ray(self.address)
        return self

    def __exit__(self, *exc: Any) -> None:
        return None
