"""Peak memory and process time of a small teacher training under each of utsd's heap modes,
measured in the same run.

Each mode runs ``utsd train-teacher`` in a fresh process on ``--domain``: ``--episodes``
episodes of ``--teacher`` in one lockstep round of batched ``--student`` students, ``--budget``
steps per environment, ``--horizon`` environments at most, ``--eval-episodes`` per validation
θ. The modes (runtime/memory.py) are set by environment variables:

- ``fixed``: glibc's mmap threshold fixed at 64 KiB, no trimming (utsd's setting for every
  domain until 2026-12-25: ``UTSD_MALLOC_MMAP_THRESHOLD=65536 UTSD_MALLOC_TRIM=0``);
- ``glibc``: glibc left alone (``UTSD_MALLOC_MMAP_THRESHOLD=0 UTSD_MALLOC_TRIM=0``);
- ``glibc+trim``: glibc's own threshold, the heap's free pages handed back after every teacher
  step (``UTSD_MALLOC_MMAP_THRESHOLD=0``);
- ``utsd``: no variable set: the domain's own setting (``heap`` in its ``family.yaml``) and
  the trim.

It prints each mode's peak resident set (the child's ``ru_maxrss``), its resident set over
time, its process time summed over the training's metric rows (user + system), whether every
mode trained the same (every episode's final validation score equal), and each mode's ratios
to the first (means over ``--repeats`` runs, the modes alternating).

    python benchmarks/training_memory.py                  # Lunar-Lander: 16 episodes, DQN 128x128
    python benchmarks/training_memory.py --domain bitflip --teacher paired --budget 5000 \
        --eval-episodes 100 --student "{algo: dqn, net: [128, 128], pretrain: 5000}"
    python benchmarks/training_memory.py --episodes 4 --budget 1000 --horizon 2 --json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from utsd.runtime.memory import proc_status_mib

STUDENT = "{algo: dqn, net: [128, 128], lr: 1.0e-3, gradient_steps: 1}"


def _rss_mib(pid: int) -> float | None:
    status = proc_status_mib("VmRSS", pid=pid)
    return status.get("VmRSS") if status else None


#: Each heap mode's environment variables (unset where absent).
MODES = {
    "fixed": {"UTSD_MALLOC_MMAP_THRESHOLD": "65536", "UTSD_MALLOC_TRIM": "0"},
    "glibc": {"UTSD_MALLOC_MMAP_THRESHOLD": "0", "UTSD_MALLOC_TRIM": "0"},
    "glibc+trim": {"UTSD_MALLOC_MMAP_THRESHOLD": "0"},
    "utsd": {},
}


def measure(mode: str, args: argparse.Namespace, work: Path, repeat: int = 0) -> dict:
    """Train once in a fresh process; its peak and traced resident set, and its metric rows."""
    out = work / f"{mode}-{repeat}"
    population = work / "population.yaml"
    population.write_text(f"train:\n  - {args.student}\nheldout:\n  - {args.student}\n")
    env = dict(os.environ)
    for name in ("UTSD_MALLOC_MMAP_THRESHOLD", "UTSD_MALLOC_TRIM"):
        env.pop(name, None)
    env.update(MODES[mode])
    cmd = [
        sys.executable,
        "-m",
        "utsd.cli",
        "train-teacher",
        "--domain",
        args.domain,
        "--teacher",
        args.teacher,
        "--population",
        str(population),
        "--out",
        str(out),
        "--episodes",
        str(args.episodes),
        "--batch-students",
        str(args.episodes),
        "--workers",
        "1",
        "--budget",
        str(args.budget),
        "--horizon",
        str(args.horizon),
        "--eval-episodes",
        str(args.eval_episodes),
        "--track-test",
        "none",
        "--seed",
        str(args.seed),
        "--no-progress",
        "--no-tensorboard",
    ]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    trace: list[float] = []
    stop = threading.Event()

    def sample() -> None:
        while not stop.wait(args.every):
            rss = _rss_mib(proc.pid)
            if rss is not None:
                trace.append(round(rss))

    sampler = threading.Thread(target=sample, daemon=True)
    start = time.perf_counter()
    sampler.start()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    stop.set()
    sampler.join()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        sys.exit(f"{mode}: utsd train-teacher failed: {proc.stderr.read().decode()[-2000:]}")
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    return {
        "mode": mode,
        "repeat": repeat,
        "peak_rss_mib": round(usage.ru_maxrss / 1024),
        "rss_trace_mib": trace,
        "process_s": round(sum(r["process_seconds"] for r in rows), 1),
        "wall_s": round(wall, 1),
        "final_validation": [r["final_validation_score"] for r in rows],
    }


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", default="lunar", help="domain (default lunar)")
    ap.add_argument(
        "--modes",
        default="fixed,glibc,utsd",
        help=f"heap modes, comma-separated, of {', '.join(MODES)} (default fixed,glibc,utsd)",
    )
    ap.add_argument("--teacher", default="meta", help="teacher (default meta)")
    ap.add_argument("--student", default=STUDENT, help=f"student spec as YAML (default {STUDENT})")
    ap.add_argument("--episodes", type=int, default=16, help="teacher episodes (default 16)")
    ap.add_argument("--budget", type=int, default=4000, help="steps per env (default 4000)")
    ap.add_argument("--horizon", type=int, default=3, help="environments at most (default 3)")
    ap.add_argument("--eval-episodes", type=int, default=8, help="per validation θ (default 8)")
    ap.add_argument("--seed", type=int, default=3, help="training seed (default 3)")
    ap.add_argument("--every", type=float, default=10.0, help="seconds between samples (10)")
    ap.add_argument("--repeats", type=int, default=1, help="runs of each mode (default 1)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    args = ap.parse_args(argv)
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    unknown = [m for m in modes if m not in MODES]
    if unknown or not modes:
        ap.error(f"--modes: unknown {unknown}; choose from {', '.join(MODES)}")
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    with tempfile.TemporaryDirectory() as tmp:  # the modes alternate over the repeats
        rows = [
            measure(mode, args, Path(tmp), rep) for rep in range(args.repeats) for mode in modes
        ]
    means = {
        mode: {
            key: statistics.mean(r[key] for r in rows if r["mode"] == mode)
            for key in ("peak_rss_mib", "process_s")
        }
        for mode in modes
    }
    first = means[modes[0]]
    result = {
        "domain": args.domain,
        "teacher": args.teacher,
        "student": args.student,
        "episodes": args.episodes,
        "budget": args.budget,
        "horizon": args.horizon,
        "eval_episodes": args.eval_episodes,
        "repeats": args.repeats,
        "modes": rows,
        "same_training": all(r["final_validation"] == rows[0]["final_validation"] for r in rows),
        "means": {m: {k: round(v, 1) for k, v in means[m].items()} for m in modes},
        "ratios_to_first": {
            mode: {
                "peak": round(means[mode]["peak_rss_mib"] / first["peak_rss_mib"], 3),
                "process_time": round(means[mode]["process_s"] / first["process_s"], 3),
            }
            for mode in modes
        },
    }
    if args.json:
        print(json.dumps(result, indent=1))
        return result
    for row in rows:
        trace = " ".join(
            str(x) for x in row["rss_trace_mib"][:: max(1, len(row["rss_trace_mib"]) // 12)]
        )
        print(
            f"{row['mode']:5} #{row['repeat']}: peak {row['peak_rss_mib']} MiB, "
            f"{row['process_s']} process-s ({row['wall_s']} wall); RSS MiB over time {trace}"
        )
    for mode, ratio in result["ratios_to_first"].items():
        mean = result["means"][mode]
        print(
            f"{mode:5} mean: peak {mean['peak_rss_mib']} MiB ({ratio['peak']}x), "
            f"{mean['process_s']} process-s ({ratio['process_time']}x)"
        )
    print(
        f"ratios to {modes[0]}; same training: {result['same_training']} "
        f"({args.episodes} episodes of {args.teacher} on {args.domain}, {args.student}, "
        f"budget {args.budget}, horizon {args.horizon})"
    )
    return result


if __name__ == "__main__":
    main()
