"""Memory and speed of a batched DQN population's training, with and without reused buffers.

A population of ``--population`` students of ``--student`` (default: Lunar-Lander's DQN,
256x256, one gradient step per env step) trains ``--steps`` env steps on the human sequence's
first θ, once with the gradient step writing into buffers made once (``reuse_buffers``, the
default) and once allocating fresh tensors, each in a fresh process (the allocator's state is a
process's history). Every ``--every`` steps it records the resident set (VmRSS) and glibc's heap
size and free bytes (``mallinfo2``); it prints one row per mode and the ratios of the reused
mode to the fresh one, measured in the same run.

    python benchmarks/batched_dqn_memory.py                   # 16 students, 3,000 steps
    python benchmarks/batched_dqn_memory.py --steps 1500 --population 4 --student dqn:net=64x64
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time

from utsd.runtime.memory import heap_info, proc_status_mib

FAMILY = "utsd.domains.lunar:LunarFamily"


def heap_mib() -> tuple[float, float] | None:
    """(heap size, free bytes in it) in MiB from glibc's ``mallinfo2``; None off glibc."""
    info = heap_info()
    return None if info is None else (info["arena"] / 2**20, info["free"] / 2**20)


def rss_mib() -> float:
    status = proc_status_mib("VmRSS")
    return status["VmRSS"] if status else float("nan")


def measure(reuse: bool, student: str, population: int, steps: int, every: int) -> dict:
    """One mode's trace, in this (fresh) process."""
    from utsd.domains import make_family
    from utsd.runtime import setup_process
    from utsd.students import parse_spec
    from utsd.students.batched import make_population

    setup_process()
    family = make_family(FAMILY)
    spec = parse_spec(student, family.student_defaults)
    pop = make_population(family, spec, list(range(population)))
    pop.reuse_buffers = reuse
    theta = family.human_sequence()[0]
    trace, start, done = [], time.process_time(), 0
    while done < steps:
        n = min(every, steps - done)
        pop.learn([theta] * population, n)
        done += n
        heap = heap_mib()
        trace.append(
            {
                "steps": done,
                "rss_mib": round(rss_mib()),
                "heap_mib": None if heap is None else round(heap[0]),
                "heap_free_mib": None if heap is None else round(heap[1]),
            }
        )
    seconds = time.process_time() - start
    return {"reuse_buffers": reuse, "process_s": round(seconds, 1), "trace": trace}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--population", type=int, default=16, help="students (default 16)")
    ap.add_argument("--steps", type=int, default=3000, help="env steps each (default 3000)")
    ap.add_argument("--every", type=int, default=500, help="steps between samples (default 500)")
    ap.add_argument("--student", default="dqn", help="student spec (default dqn)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    args = ap.parse_args(argv)
    ctx = mp.get_context("spawn")
    rows = []
    for reuse in (True, False):
        with ctx.Pool(1) as pool:
            rows.append(
                pool.apply(measure, (reuse, args.student, args.population, args.steps, args.every))
            )
    reused, fresh = rows
    last_r, last_f = reused["trace"][-1], fresh["trace"][-1]
    result = {
        "student": args.student,
        "population": args.population,
        "steps": args.steps,
        "modes": rows,
        "rss_ratio": round(last_r["rss_mib"] / last_f["rss_mib"], 3),
        "time_ratio": round(reused["process_s"] / fresh["process_s"], 3),
    }
    if args.json:
        print(json.dumps(result, indent=1))
        return result
    for row in rows:
        mode = "reused buffers" if row["reuse_buffers"] else "fresh tensors "
        rss = " ".join(str(t["rss_mib"]) for t in row["trace"])
        heap = " ".join(str(t["heap_mib"]) for t in row["trace"])
        print(f"{mode}: {row['process_s']:7.1f} process-s; RSS MiB {rss}; heap MiB {heap}")
    print(
        f"reused / fresh: resident {result['rss_ratio']}, process time {result['time_ratio']} "
        f"({args.population} x {args.student}, {args.steps} steps, samples every {args.every})"
    )
    return result


if __name__ == "__main__":
    main()
