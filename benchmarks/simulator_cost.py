"""What a protocol with simulator-trained teachers cost, per stage, from its directories alone.

Stages: the collection (each run's process seconds, a lockstep block's shared among its runs),
the fit (``meta.json``'s ``fit.process_seconds`` where kept, else given with ``--fit-seconds``),
each training's simulated and real episodes (``metrics.jsonl``'s per-episode process seconds,
split by ``simulated``), and the held-out runs. Also the real student-environments each
learning teacher consumed over its seeds, the collection counted once.

    python benchmarks/simulator_cost.py --collect results/simulator-bitflip/collect \\
        --sim results/simulator-bitflip/sim --compare results/compare-bitflip-simulator
"""

from __future__ import annotations

import argparse
import glob
import json
import os
from collections import defaultdict

from utsd.report.aggregate import cost_seconds


def run_rows(root: str) -> list[dict]:
    out = []
    for path in sorted(glob.glob(os.path.join(root, "runs", "*", "seed*", "*", "summary.json"))):
        with open(path) as fh:
            out.append(json.load(fh))
    return out


def share(summary: dict) -> float:
    return cost_seconds(summary) / int(summary.get("lockstep_members", 1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--collect", required=True)
    ap.add_argument("--sim", required=True)
    ap.add_argument("--compare", required=True)
    ap.add_argument("--fit-seconds", type=float, default=None)
    args = ap.parse_args()
    collected = run_rows(args.collect)
    with open(os.path.join(args.sim, "meta.json")) as fh:
        meta = json.load(fh)
    fit = args.fit_seconds if args.fit_seconds is not None else meta["fit"].get("process_seconds")
    stages = {"collection": sum(share(s) for s in collected)}
    if fit is not None:
        stages["fit"] = float(fit)
    envs: dict[str, int] = defaultdict(int)
    data = int(meta["provenance"]["transitions"])
    for path in sorted(
        glob.glob(os.path.join(args.compare, "train", "*", "seed*", "metrics.jsonl"))
    ):
        teacher = path.split(os.sep)[-3]
        with open(path) as fh:
            rows = [json.loads(line) for line in fh if line.strip()]
        for kind, simulated in (("simulated", True), ("real", False)):
            key = f"train {teacher}: {kind} episodes"
            part = [r for r in rows if bool(r.get("simulated")) is simulated]
            stages[key] = stages.get(key, 0.0) + sum(cost_seconds(r) for r in part)
        envs[teacher] += sum(r["sequence_length"] for r in rows if not r.get("simulated"))
    stages["held-out runs"] = sum(share(s) for s in run_rows(args.compare))
    for name, seconds in stages.items():
        print(f"{name:40s} {seconds / 60:8.1f} process-minutes")
    print(f"{'total':40s} {sum(stages.values()) / 60:8.1f} process-minutes")
    print(
        f"collection: {len(collected)} runs, {data} real student-environments "
        "(the simulator's data)"
    )
    for teacher, n in envs.items():
        print(
            f"{teacher}: {n} real student-environments in its trainings, {data + n} with the data"
        )


if __name__ == "__main__":
    main()
