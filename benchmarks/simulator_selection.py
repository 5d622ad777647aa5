"""Choose the student simulator's model by measured fidelity on data it did not see.

Fits each candidate on ``--fit`` records and checks it (``utsd simulator check``) against
``--against`` records (other seeds, other teachers' sequences), then prints one line per
candidate: one-step error against "no change", the multi-step error of the mean validation
curve, and, per simulated teacher, the 1-Wasserstein distance of sequence lengths and the
competent fraction (simulated against real).

    C=results/simulator-bitflip/collect/runs
    python benchmarks/simulator_selection.py --domain bitflip \\
        --fit $C/*/seed100 $C/*/seed101 --against $C/*/seed102 --out runs/simulator-selection
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from utsd.domains import make_family
from utsd.runtime import setup_process
from utsd.simulator.check import check_simulator
from utsd.simulator.fit import fit_simulator
from utsd.simulator.model import ModelConfig

CANDIDATES = {
    "logit-normal, 5 members": ModelConfig(head="logit-normal", members=5),
    "logit-normal residual, 5 members": ModelConfig(head="logit-normal", members=5, residual=True),
    "beta, 5 members": ModelConfig(head="beta", members=5),
    "logit-normal, 1 member": ModelConfig(head="logit-normal", members=1),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", default="bitflip")
    ap.add_argument("--fit", nargs="+", required=True, help="Record directories to fit on")
    ap.add_argument("--against", nargs="+", required=True, help="Record directories to check on")
    ap.add_argument("--out", required=True, help="Where each candidate and its check go")
    ap.add_argument("--per-spec", type=int, default=5)
    ap.add_argument("--rollouts", type=int, default=20)
    ap.add_argument("--only", nargs="*", help="Candidates to run (names as listed)")
    args = ap.parse_args()
    setup_process(1)
    family = make_family(args.domain)
    out = Path(args.out)
    rows = {}
    for i, (name, config) in enumerate(CANDIDATES.items()):
        if args.only and name not in args.only:
            continue
        start = time.process_time()
        sim = fit_simulator(family, args.fit, config=config, seed=0)
        where = out / f"candidate{i}"
        sim.save(where)
        fit_seconds = time.process_time() - start
        report = check_simulator(
            str(where),
            args.against,
            str(where / "check"),
            rollouts=args.rollouts,
            per_spec=args.per_spec,
        )
        one = report["one_step"]
        rows[name] = {
            "fit_process_seconds": fit_seconds,
            "holdout_nll": sim.info["fit"]["holdout_nll"],
            "one_step_mae": float(np.mean(one["validation_mae"])),
            "no_change_mae": float(np.mean(one["no_change_mae"])),
            "test_one_step_mae": one.get("test_mean_mae"),
            "many_steps_mae": report["many_steps"]["mae"],
            "teachers": {
                t: {
                    "length_w1": d["length_wasserstein1"],
                    "length_real": d["real"]["length_mean"],
                    "length_sim": d["simulated"]["length_mean"],
                    "competent_real": d["real"]["competent"],
                    "competent_sim": d["simulated"]["competent"],
                }
                for t, d in report["distributions"].items()
            },
        }
        r = rows[name]
        teachers = "; ".join(
            f"{t} W1 {d['length_w1']:.2f}, competent {d['competent_sim']:.2f} vs "
            f"{d['competent_real']:.2f}"
            for t, d in r["teachers"].items()
        )
        print(
            f"{name}: one step {r['one_step_mae']:.3f} (no change {r['no_change_mae']:.3f}), "
            f"many steps {r['many_steps_mae']:.3f}, hold-out NLL {r['holdout_nll']:.3f}; "
            f"{teachers}",
            flush=True,
        )
    out.mkdir(parents=True, exist_ok=True)
    (out / "selection.json").write_text(
        json.dumps({"fit": args.fit, "against": args.against, "candidates": rows}, indent=2)
    )


if __name__ == "__main__":
    main()
