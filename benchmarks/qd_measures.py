"""What the QD archive sees of each θ: objective, behaviour measures and every reference's score.

Trains the reference students once (the domain's, or ``--reference`` ones) and evaluates every
θ of an integer family's teacher range (or the θ given with ``--theta``) as the MAP-Elites
builder does (:class:`utsd.validation.qd.ReferenceEvaluator`), so one can see which θ share a
cell of the behaviour grid and why.

    python benchmarks/qd_measures.py --domain bitflip --reference ppo@0 --reference ppo@4000 \\
        --reference ppo@16000 --reference ppo@60000 --reference dqn@8000
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from utsd.domains import make_family
from utsd.runtime import setup_process
from utsd.validation.qd import QDConfig, ReferenceEvaluator, measure_space
from utsd.validation.references import parse_references, train_references
from utsd.validation.sets import all_thetas


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", default="bitflip", help="environment family (default bitflip)")
    ap.add_argument("--reference", action="append", metavar="SPEC@STEPS", help="repeatable")
    ap.add_argument("--theta", action="append", type=float, help="a 1-D θ (repeatable)")
    ap.add_argument("--episodes", type=int, default=QDConfig.episodes, help="per θ and policy")
    ap.add_argument("--seed", type=int, default=0, help="seed of the reference students")
    ap.add_argument(
        "--difficulty",
        action=argparse.BooleanOptionalAction,
        help="add the best reference score as a measure (default: the domain's)",
    )
    args = ap.parse_args(argv)
    setup_process()
    family = make_family(args.domain)
    refs = {"references": tuple(args.reference)} if args.reference else {}
    config = QDConfig(episodes=args.episodes, difficulty=args.difficulty, **refs).for_family(family)
    policies = train_references(
        family, parse_references(config.references), args.seed, config.chunk
    )
    thetas = (
        np.array(args.theta, float).reshape(-1, 1)
        if args.theta
        else np.stack([np.asarray(t, float) for t in all_thetas(family)])
    )
    objective, measures, scores = ReferenceEvaluator(
        family, policies, config.episodes, config.eval_seed, config.difficulty
    )(thetas)
    names = ", ".join(measure_space(family, config)[0])
    print(f"references: {' '.join(config.references)}; measures: {names}")
    print(f"{'θ':>8} {'objective':>9}  measures          scores per reference")
    for i, theta in enumerate(thetas):
        print(
            f"{str(family.theta_to_json(theta)):>8} {objective[i]:>9.3f}  "
            f"{np.array2string(measures[i], precision=3):<17} "
            f"{np.array2string(scores[:, i], precision=2)}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
