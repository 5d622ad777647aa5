"""Peak memory and process time of a small teacher training, with glibc's heap left alone and
with utsd's heap setting (runtime/memory.py: a fixed mmap threshold), measured in the same run.

Each mode runs ``utsd train-teacher`` in a fresh process on Lunar-Lander: ``--episodes``
episodes of ``--teacher`` in one lockstep round of batched ``--student`` students, ``--budget``
steps per environment, ``--horizon`` environments at most, ``--eval-episodes`` per validation
θ. ``UTSD_MALLOC_MMAP_THRESHOLD=0`` turns utsd's settings off. It prints each mode's peak
resident set (the child's ``ru_maxrss``), its resident set over time, its process time summed
over the training's metric rows, whether both modes trained the same (every episode's final
validation score equal), and the ratios of the utsd mode to glibc's.

    python benchmarks/training_memory.py                  # 16 episodes, DQN 128x128
    python benchmarks/training_memory.py --episodes 4 --budget 1000 --horizon 2 --json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

STUDENT = "{algo: dqn, net: [128, 128], lr: 1.0e-3, gradient_steps: 1}"


def _rss_mib(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS"):
                    return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def measure(mode: str, args: argparse.Namespace, work: Path) -> dict:
    """Train once in a fresh process; its peak and traced resident set, and its metric rows."""
    out = work / mode
    population = work / "population.yaml"
    population.write_text(f"train:\n  - {args.student}\nheldout:\n  - {args.student}\n")
    env = dict(os.environ)
    env.pop("UTSD_MALLOC_MMAP_THRESHOLD", None)
    if mode == "glibc":
        env["UTSD_MALLOC_MMAP_THRESHOLD"] = "0"
    cmd = [
        sys.executable,
        "-m",
        "utsd.cli",
        "train-teacher",
        "--domain",
        "lunar",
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
        "peak_rss_mib": round(usage.ru_maxrss / 1024),
        "rss_trace_mib": trace,
        "process_s": round(sum(r["process_seconds"] for r in rows), 1),
        "wall_s": round(wall, 1),
        "final_validation": [r["final_validation_score"] for r in rows],
    }


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--teacher", default="meta", help="teacher (default meta)")
    ap.add_argument("--student", default=STUDENT, help=f"student spec as YAML (default {STUDENT})")
    ap.add_argument("--episodes", type=int, default=16, help="teacher episodes (default 16)")
    ap.add_argument("--budget", type=int, default=4000, help="steps per env (default 4000)")
    ap.add_argument("--horizon", type=int, default=3, help="environments at most (default 3)")
    ap.add_argument("--eval-episodes", type=int, default=8, help="per validation θ (default 8)")
    ap.add_argument("--seed", type=int, default=3, help="training seed (default 3)")
    ap.add_argument("--every", type=float, default=10.0, help="seconds between samples (10)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        rows = [measure(mode, args, Path(tmp)) for mode in ("glibc", "utsd")]
    glibc, utsd = rows
    result = {
        "teacher": args.teacher,
        "student": args.student,
        "episodes": args.episodes,
        "budget": args.budget,
        "horizon": args.horizon,
        "eval_episodes": args.eval_episodes,
        "modes": rows,
        "same_training": glibc["final_validation"] == utsd["final_validation"],
        "peak_ratio": round(utsd["peak_rss_mib"] / glibc["peak_rss_mib"], 3),
        "time_ratio": round(utsd["process_s"] / glibc["process_s"], 3),
    }
    if args.json:
        print(json.dumps(result, indent=1))
        return result
    for row in rows:
        trace = " ".join(
            str(x) for x in row["rss_trace_mib"][:: max(1, len(row["rss_trace_mib"]) // 12)]
        )
        print(
            f"{row['mode']:5}: peak {row['peak_rss_mib']} MiB, {row['process_s']} process-s "
            f"({row['wall_s']} wall); RSS MiB over time {trace}"
        )
    print(
        f"utsd / glibc: peak {result['peak_ratio']}, process time {result['time_ratio']}; "
        f"same training: {result['same_training']} ({args.episodes} episodes of {args.teacher}, "
        f"{args.student}, budget {args.budget}, horizon {args.horizon})"
    )
    return result


if __name__ == "__main__":
    main()
