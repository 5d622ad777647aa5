"""Held-out runs one job each against the same runs taught in lockstep (``lockstep_runs``).

Plans a comparison's runs for one teacher and one held-out student on the batched backend over
``--seeds`` seeds (the domain's protocol: its budget, horizon and evaluation episodes, unless
flags change them), runs them one job each (`sequence_job`) and then all together as one
lockstep population (`lockstep_runs_job`), in this process, one torch thread, and prints the
wall time of both, the ratio, and whether every run came out the same (sequence, student
steps, and test scores within 1e-6). They need not: a member differs from its run alone where
batched kernels round differently with more members, which a long sequence can amplify; the
exit status is 0 either way.

    python benchmarks/lockstep_runs.py --domain bitflip --student ppo:net=128x128 --seeds 5
    python benchmarks/lockstep_runs.py --domain minigrid --student ppo:net=256x256 --seeds 5
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from utsd.experiments.compare import CompareConfig, plan_runs
from utsd.experiments.jobs import lockstep_runs_job, sequence_job
from utsd.runtime import setup_process


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", default="bitflip", help="environment family (default bitflip)")
    ap.add_argument("--teacher", default="human", help="a teacher that needs no training")
    ap.add_argument("--student", default="ppo:net=128x128", help="held-out spec (batched)")
    ap.add_argument("--seeds", type=int, default=5, help="seeds taught together (default 5)")
    ap.add_argument("--budget", type=int, help="student steps per θ (default: the domain's)")
    ap.add_argument("--horizon", type=int, help="H (default: the domain's)")
    ap.add_argument("--eval-episodes", type=int, help="default: the domain's")
    args = ap.parse_args(argv)
    setup_process()
    mdp = {
        k: v
        for k, v in (
            ("budget", args.budget),
            ("horizon", args.horizon),
            ("eval_episodes", args.eval_episodes),
        )
        if v is not None
    }
    config = CompareConfig(
        domain=args.domain,
        teachers=[args.teacher],
        students=[args.student],
        seeds=args.seeds,
        mdp=mdp,
        student_backend="batched",
        lockstep_runs=args.seeds,
    )
    config.validate()
    family = config.make_family()
    validation = [family.theta_to_json(t) for t in config.validation_set(family)]
    jobs = [{**j, "out": None} for j in plan_runs(config, "unused", {}, validation)]
    start = time.perf_counter()
    alone = [sequence_job(job) for job in jobs]
    t_alone = time.perf_counter() - start
    start = time.perf_counter()
    together = lockstep_runs_job(jobs)
    t_together = time.perf_counter() - start
    same = all(
        a["sequence"] == b["sequence"]
        and a["student_steps"] == b["student_steps"]
        and np.allclose(a["test_scores"], b["test_scores"], atol=1e-6)
        for a, b in zip(alone, together)
    )
    steps = sum(a["student_steps"] for a in alone)
    print(
        f"{args.domain}, {args.teacher}, {args.student}, {args.seeds} seeds, "
        f"{steps:,} student steps in all"
    )
    print(f"  one job each: {t_alone:8.1f} s  ({steps / t_alone:,.0f} student steps/s)")
    print(f"  lockstep:     {t_together:8.1f} s  ({steps / t_together:,.0f} student steps/s)")
    print(f"  ratio {t_alone / t_together:.2f}x; every run the same: {same}")
    print(
        "  final test per seed (alone / lockstep): "
        + ", ".join(
            f"{a['final_test_score']:.3f}/{b['final_test_score']:.3f}"
            for a, b in zip(alone, together)
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
