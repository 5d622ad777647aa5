"""Check the Bit-Flipping premise: direct m = 12 fails, the human sequence and shorter
hand-made sequences master every m.

For each named training sequence and each seed, a fresh student (the family's calibrated
defaults unless ``--student`` overrides them) trains ``--budget`` steps on every task of the
sequence; after every task it is evaluated greedily on the test set (m = 1..12,
``--episodes`` fixed episodes each). The table reports, after the whole sequence: the per-seed
minimum over m of the normalized score, the mean score and success on m = 12, the mean score
over all m, the fraction of seeds that mastered every m (score ≥ ``--threshold`` on every m),
the first task after which a seed had mastered every m, and the wall time per run.

    python benchmarks/calibrate_bitflip.py --seeds 5 --student ppo
    python benchmarks/calibrate_bitflip.py --seeds 0,1 --sequences human,direct \\
        --student ppo:lr=3e-4 --family-opt rest_bits=random --out calib.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from typing import Any

import numpy as np
import yaml

#: Named sequences of m (free bits). ``dr`` is drawn per seed: 12 tasks with m uniform in 1..12.
SEQUENCES: dict[str, list[int] | None] = {
    "direct": [12] * 12,
    "human": list(range(1, 13)),
    "paper9": [2, 3, 3, 6, 6, 6, 8, 10, 12],
    "evens7": [1, 2, 4, 6, 8, 10, 12],
    "short9": [1, 2, 3, 4, 6, 8, 10, 12, 12],
    "short8": [1, 2, 3, 5, 7, 9, 11, 12],
    "short10": [1, 2, 3, 4, 5, 6, 8, 10, 12, 12],
    "dr": None,
}
DEFAULT_SEQUENCES = "direct,human,short9,evens7,paper9,dr"
EVAL_SEED = 12345  # the same fixed test episodes for every seed and sequence


def _parse_value(raw: str) -> Any:
    """A --family-opt value as YAML reads it: 12 → int, 0.5 → float, false → bool, else str."""
    return yaml.safe_load(raw)


def parse_seeds(text: str) -> list[int]:
    """``5`` → seeds 0..4; ``3,7,9`` → those seeds (``7,`` → seed 7 alone)."""
    if "," in text:
        return [int(s) for s in text.split(",") if s.strip()]
    n = int(text)
    if n < 1:
        raise argparse.ArgumentTypeError("--seeds must be ≥ 1")
    return list(range(n))


def parse_sequences(text: str, extra: list[str]) -> dict[str, list[int] | None]:
    out: dict[str, list[int] | None] = {}
    for name in filter(None, (s.strip() for s in text.split(","))):
        if name not in SEQUENCES:
            sys.exit(
                f"error: unknown sequence {name!r}; known: {', '.join(SEQUENCES)} "
                "(or add one with --sequence NAME=m1-m2-...)"
            )
        out[name] = SEQUENCES[name]
    for item in extra:
        name, _, ms = item.partition("=")
        try:
            out[name.strip()] = [int(m) for m in ms.replace(",", "-").split("-")]
        except ValueError:
            sys.exit(f"error: --sequence {item!r} must look like NAME=2-3-6-12")
    return out


def run_one(job: dict[str, Any]) -> dict[str, Any]:
    """Train one fresh student on one sequence; evaluate after every task."""
    import torch

    torch.set_num_threads(1)
    from utsd.domains import make_family
    from utsd.students import make_student, parse_spec

    family = make_family("bitflip", **job["family_opts"])
    spec = parse_spec(job["student"], family.student_defaults).with_seed(job["seed"])
    seq = job["sequence"]
    if seq is None:  # Domain Randomization: m uniform per task, drawn per seed
        rng = np.random.default_rng(1_000_003 + job["seed"])
        seq = [int(family.sample(rng)[0]) for _ in range(job["horizon"])]
    tests = family.test_set()
    t0 = time.perf_counter()
    student = make_student(family, spec)
    scores, successes = [], []
    for m in seq:
        student.learn(family.validate([m]), job["budget"])
        res = student.rollout(tests, job["episodes"], EVAL_SEED)
        scores.append(family.score(res).tolist())
        successes.append(res.successes.mean(axis=1).tolist())
    return {
        "name": job["name"],
        "seed": job["seed"],
        "sequence": seq,
        "spec": spec.to_string(),
        "scores": scores,
        "successes": successes,
        "wall_s": time.perf_counter() - t0,
    }


def summarize(runs: list[dict[str, Any]], threshold: float) -> dict[str, Any]:
    final = np.array([r["scores"][-1] for r in runs])  # seeds × m
    final_succ = np.array([r["successes"][-1] for r in runs])
    first = []
    for r in runs:
        hit = [i + 1 for i, s in enumerate(r["scores"]) if min(s) >= threshold]
        first.append(hit[0] if hit else None)
    return {
        "tasks": len(runs[0]["sequence"]),
        "min_over_m": final.min(axis=1).round(3).tolist(),
        "score_m12": float(final[:, -1].mean()),
        "success_m12": float(final_succ[:, -1].mean()),
        "mean_all_m": float(final.mean()),
        "mastered": float((final.min(axis=1) >= threshold).mean()),
        "first_mastered_task": first,
        "wall_s_per_run": float(np.mean([r["wall_s"] for r in runs])),
    }


def print_table(summary: dict[str, dict[str, Any]], threshold: float) -> None:
    head = (
        f"| sequence | tasks | min over m, per seed | score m=12 | success m=12 | "
        f"mean all m | mastered (≥{threshold:g}) | first mastered at task | s/run |"
    )
    print(head)
    print("|" + "---|" * 9)
    for name, s in summary.items():
        mins = " ".join(f"{v:.2f}" for v in s["min_over_m"])
        first = " ".join("-" if f is None else str(f) for f in s["first_mastered_task"])
        print(
            f"| {name} | {s['tasks']} | {mins} | {s['score_m12']:.2f} | "
            f"{s['success_m12']:.2f} | {s['mean_all_m']:.2f} | {s['mastered']:.2f} | "
            f"{first} | {s['wall_s_per_run']:.1f} |"
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--seeds",
        type=parse_seeds,
        default=parse_seeds("5"),
        help="number of seeds (0..N-1) or a comma list such as 3,7 or 7, (default 5)",
    )
    ap.add_argument(
        "--student",
        "--algo",
        dest="student",
        default="ppo",
        help="student spec, e.g. ppo or dqn or ppo:lr=3e-4 (default ppo; the "
        "family's calibrated defaults fill in the rest)",
    )
    ap.add_argument(
        "--sequences",
        default=DEFAULT_SEQUENCES,
        help=f"comma list of named sequences (default {DEFAULT_SEQUENCES}); "
        f"known: {', '.join(SEQUENCES)}",
    )
    ap.add_argument(
        "--sequence",
        action="append",
        default=[],
        metavar="NAME=m1-m2-...",
        help="add a custom sequence (repeatable)",
    )
    ap.add_argument("--episodes", type=int, default=100, help="test episodes per m (100)")
    ap.add_argument("--budget", type=int, default=5000, help="student steps per task (5000)")
    ap.add_argument("--horizon", type=int, default=12, help="tasks in the DR sequence (12)")
    ap.add_argument(
        "--threshold",
        type=float,
        default=0.95,
        help="'mastered' = normalized score ≥ this on every m (0.95)",
    )
    ap.add_argument(
        "--family-opt",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="BitFlipFamily option, e.g. rest_bits=random (repeatable)",
    )
    ap.add_argument("--workers", type=int, default=1, help="parallel processes (1)")
    ap.add_argument("--out", help="write all per-task scores and the summary as JSON here")
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.budget < 0:
        ap.error("--episodes must be ≥ 1 and --budget ≥ 0")

    family_opts = {}
    for item in args.family_opt:
        key, sep, raw = item.partition("=")
        if not sep:
            ap.error(f"--family-opt {item!r} must look like KEY=VALUE")
        family_opts[key.strip()] = _parse_value(raw.strip())
    sequences = parse_sequences(args.sequences, args.sequence)

    # Fail fast on a bad spec or family option, before any training.
    from utsd.domains import make_family
    from utsd.errors import UTSDError
    from utsd.students import parse_spec

    try:
        fam = make_family("bitflip", **family_opts)
        spec_str = parse_spec(args.student, fam.student_defaults).to_string()
    except UTSDError as exc:
        sys.exit(f"error: {exc}")
    print(
        f"student: {spec_str}\nfamily options: {family_opts or 'defaults'}; "
        f"budget {args.budget}/task; {args.episodes} test episodes per m; "
        f"seeds {args.seeds}",
        flush=True,
    )

    jobs = [
        {
            "name": name,
            "sequence": seq,
            "seed": seed,
            "student": args.student,
            "family_opts": family_opts,
            "budget": args.budget,
            "episodes": args.episodes,
            "horizon": args.horizon,
        }
        for name, seq in sequences.items()
        for seed in args.seeds
    ]
    t0 = time.perf_counter()
    runs: list[dict[str, Any]] = []
    if args.workers > 1:
        with mp.get_context("spawn").Pool(args.workers) as pool:
            for r in pool.imap(run_one, jobs):
                runs.append(r)
                print(
                    f"  {r['name']:>8} seed {r['seed']}: min over m "
                    f"{min(r['scores'][-1]):.2f} ({r['wall_s']:.0f}s)",
                    flush=True,
                )
    else:
        for job in jobs:
            r = run_one(job)
            runs.append(r)
            print(
                f"  {r['name']:>8} seed {r['seed']}: min over m "
                f"{min(r['scores'][-1]):.2f} ({r['wall_s']:.0f}s)",
                flush=True,
            )
    summary = {
        name: summarize([r for r in runs if r["name"] == name], args.threshold)
        for name in sequences
    }
    print()
    print_table(summary, args.threshold)
    print(f"\ntotal wall time {time.perf_counter() - t0:.0f}s")
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(
                {
                    "args": {k: v for k, v in vars(args).items()},
                    "student": spec_str,
                    "summary": summary,
                    "runs": runs,
                },
                fh,
                indent=1,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
