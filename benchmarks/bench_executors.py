"""Process pool vs Ray on one machine: throughput with 1 and 2 workers, Ray's start-up, and peak
memory per worker process (docs/cluster.md).

The workload is a fixed set of ``--jobs`` teacher episodes, each one training sequence of the
human teacher for a fresh SB3 PPO student on Bit-Flipping (``--budget`` student steps on each
of ``--horizon`` tasks, ``--eval-episodes`` per validation and test env), run through the
public executor (``make_executor(workers, executor)``) with the job function utsd's own runs use
(``utsd.experiments.jobs.sequence_job``). Every configuration runs the same jobs (same seeds), so
their sequences are checked to be identical. Each configuration first starts its workers with
one tiny job each (its start-up, reported apart), then runs the workload (its throughput); Ray
keeps its worker processes between configurations, the pool does not. Ray itself is timed on
its own: ``ray.init`` of a local Ray plus one trivial task.

    python benchmarks/bench_executors.py             # about 3 minutes on 2 cores
    python benchmarks/bench_executors.py --jobs 2    # a quick smoke run
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from typing import Any

from utsd.experiments.compare import CompareConfig
from utsd.experiments.jobs import sequence_job
from utsd.runtime import derive_seed
from utsd.runtime.executor import make_executor
from utsd.runtime.memory import peak_rss_mib
from utsd.students import parse_spec


def timed_job(job: dict[str, Any]) -> dict[str, Any]:
    import os

    summary = sequence_job(job)
    return {
        "sequence": summary["sequence"],
        "student_steps": summary["sequence_length"] * job["mdp"]["budget"],
        "pid": os.getpid(),
        "peak_rss_mib": peak_rss_mib(),
    }


def _noop(x: int) -> int:
    return x


def make_jobs(n: int, budget: int, horizon: int, eval_episodes: int) -> list[dict[str, Any]]:
    config = CompareConfig(
        teachers=["human"],
        mdp={"budget": budget, "horizon": horizon, "eval_episodes": eval_episodes},
    )
    family = config.make_family()
    mdp = dataclasses.asdict(config.mdp_config(family))
    validation = [family.theta_to_json(t) for t in config.validation_set(family)]
    ppo = parse_spec("ppo", family.student_defaults)
    return [
        {
            "domain": config.domain,
            "teacher": "human",
            "student": ppo.with_seed(derive_seed(0, "bench-student", i)).to_dict(),
            "run_seed": derive_seed(0, "bench-run", i),
            "mdp": mdp,
            "validation_set": validation,
        }
        for i in range(n)
    ]


def run(
    executor: str, workers: int, jobs: list[dict[str, Any]], warm: list[dict[str, Any]]
) -> dict[str, Any]:
    """Start the workers with one tiny job each (start-up), then time the workload."""
    start = time.perf_counter()
    results: list[Any] = [None] * len(jobs)
    with make_executor(workers, executor) as ex:
        list(ex.map(timed_job, warm[:workers]))
        ready = time.perf_counter()
        for i, res in ex.map(timed_job, jobs):
            results[i] = res
    wall = time.perf_counter() - ready
    steps = sum(r["student_steps"] for r in results)
    by_pid: dict[int, float] = {}
    for r in results:
        by_pid[r["pid"]] = max(by_pid.get(r["pid"], 0.0), r["peak_rss_mib"])
    return {
        "executor": executor,
        "workers": workers,
        "startup_seconds": round(ready - start, 2),
        "wall_seconds": round(wall, 2),
        "student_steps_per_second": round(steps / wall, 1),
        "teacher_episodes_per_hour": round(len(jobs) / wall * 3600, 1),
        "peak_rss_mib_per_worker": round(max(by_pid.values()), 1),
        "worker_processes": len(by_pid),
        "sequences": [r["sequence"] for r in results],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=4, help="Teacher episodes per configuration.")
    parser.add_argument("--budget", type=int, default=2000)
    parser.add_argument("--horizon", type=int, default=4)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--out", help="Also write the results as JSON to this file.")
    args = parser.parse_args(argv)
    jobs = make_jobs(args.jobs, args.budget, args.horizon, args.eval_episodes)
    warm = make_jobs(2, 64, 1, 2)
    rows = []
    ray_startup = None
    # the process pool first, so that its rows (one worker: this process) carry no Ray client
    for executor, workers in (("process", 1), ("process", 2), ("ray", 1), ("ray", 2)):
        if executor == "ray" and ray_startup is None:
            import ray

            from utsd.runtime.ray_executor import ensure_ray

            start = time.perf_counter()
            ensure_ray()
            ray.get(ray.remote(_noop).remote(0))
            ray_startup = time.perf_counter() - start
        row = run(executor, workers, jobs, warm)
        rows.append(row)
        print(
            f"{executor:<8} workers={workers}  start {row['startup_seconds']:5.1f} s  "
            f"work {row['wall_seconds']:6.1f} s  "
            f"{row['student_steps_per_second']:8.1f} student steps/s  "
            f"{row['teacher_episodes_per_hour']:7.1f} teacher episodes/h  "
            f"peak {row['peak_rss_mib_per_worker']:6.1f} MiB/worker "
            f"({row['worker_processes']} processes)",
            flush=True,
        )
    same = all(r["sequences"] == rows[0]["sequences"] for r in rows)
    print(f"ray start-up (ray.init + first task): {ray_startup:.1f} s")
    print(f"same sequences under every executor: {same}")
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(
                {"ray_startup_seconds": ray_startup, "same": same, "rows": rows}, fh, indent=1
            )
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
