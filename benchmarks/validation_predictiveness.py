"""How well does the mean validation score predict the mean test score? QD vs uniform vs all.

1. Train the reference students once and build, under them, the QD validation set (default
   builder config unless flags change it), a uniform grid over θ of the same size, and the set
   of all θ; print each set's θ, size, coverage and QD-score in the same behaviour grid, and
   the QD archive's coverage and QD-score per iteration.
2. Train ``--students`` (default 4: two PPO and two DQN seeds) along the domain's human
   sequence with ``--budget`` steps per task, and snapshot each after the tasks in
   ``--stages`` (0 = untrained): by default 4 × 6 = 24 snapshots.
3. Evaluate every snapshot greedily on the test set and on each validation set, on
   independent fixed episodes, and print Pearson r and Spearman ρ between the mean validation
   score and the mean test score over the snapshots, and the mean absolute gap between them.
4. Print how each set's termination rule (competent: every score ≥ 1 − ε, the domain's ε)
   agrees with competence on the test set: false stops (competent on the set, not on the
   test set: a teacher would end the sequence too early) and late stops (the reverse).

On Bit-Flipping (the default) the test set is m = 1..12 and the defaults are budget 1,500, stages
0,2,4,6,9,12 and 100 episodes; on another domain they are its own budget and evaluation
episodes (configs/<domain>/family.yaml), six stages evenly spaced along its human sequence, and
"all" (every θ of the teacher range) only where θ is integer.

    python benchmarks/validation_predictiveness.py
    python benchmarks/validation_predictiveness.py --domain minigrid --size 10
    python benchmarks/validation_predictiveness.py --budget 1000 --stages 0,4,8,12 --out p.json
    python benchmarks/validation_predictiveness.py --reference ppo@0 --reference dqn@24000 ...
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from types import SimpleNamespace

import numpy as np
from scipy import stats

from utsd.domains import make_family
from utsd.runtime import setup_process
from utsd.students import make_student, parse_spec
from utsd.validation.qd import QDConfig
from utsd.validation.references import parse_references, train_references
from utsd.validation.sets import build_validation_set

TEST_SEED, VALIDATION_SEED = 12345, 54321  # independent fixed episodes for test and validation


def snapshot_scores(family, specs, budget, stages, episodes, sets, log, epsilon):
    """Mean test score and mean score on each validation set for every (student, stage), and
    whether the snapshot is competent (every score ≥ 1 − ε) on each."""
    rows = []
    human = family.human_sequence()
    for text, seed in specs:
        student = make_student(family, parse_spec(text, family.student_defaults).with_seed(seed))
        for done in range(max(stages) + 1):
            if done in stages:
                test = student.evaluate(family.test_set(), episodes, TEST_SEED)
                row = {
                    "student": f"{text}#{seed}",
                    "tasks": done,
                    "steps": student.steps_trained,
                    "test": float(test.mean()),
                    "test_competent": bool(test.min() >= 1.0 - epsilon),
                }
                for name, vset in sets.items():
                    val = student.evaluate(vset.thetas, episodes, VALIDATION_SEED)
                    row[name] = float(val.mean())
                    row[f"{name}_competent"] = bool(val.min() >= 1.0 - epsilon)
                rows.append(row)
                log(
                    f"  {row['student']:>8} after {done:>2} tasks: test {row['test']:.3f}  "
                    + "  ".join(f"{n} {row[n]:.3f}" for n in sets)
                )
            if done < len(human) and done < max(stages):
                student.learn(human[done], budget)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domain", default="bitflip", help="environment family (default bitflip)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the validation-set build")
    ap.add_argument(
        "--students",
        default="ppo#0,ppo#1,dqn#0,dqn#1",
        help="comma-separated SPEC#SEED students (SPEC without commas)",
    )
    ap.add_argument("--budget", type=int, help="student steps per task (default: see above)")
    ap.add_argument(
        "--stages", help="snapshot after this many tasks of the human sequence (default: above)"
    )
    ap.add_argument("--episodes", type=int, help="evaluation episodes per θ (default: above)")
    ap.add_argument("--size", type=int, default=QDConfig.size, help="K of the QD set")
    ap.add_argument("--iterations", type=int, default=QDConfig.iterations, help="MAP-Elites rounds")
    ap.add_argument(
        "--reference",
        action="append",
        metavar="SPEC@STEPS",
        help="reference student (repeatable; default: the builder's)",
    )
    ap.add_argument(
        "--difficulty",
        action=argparse.BooleanOptionalAction,
        help="QD measures add the best reference score (default: the domain's)",
    )
    ap.add_argument(
        "--default-set",
        action=argparse.BooleanOptionalAction,
        help="also score the family's default validation set (default: on, except Bit-Flipping)",
    )
    ap.add_argument("--out", help="write the sets, snapshots and correlations as JSON")
    args = ap.parse_args(argv)
    sys.stdout.reconfigure(line_buffering=True)  # show progress when piped to a file
    setup_process()
    start = time.perf_counter()
    family = make_family(args.domain)
    mdp = family.defaults().mdp
    n_human = len(family.human_sequence())
    bitflip = args.domain == "bitflip"
    if args.budget is None:
        args.budget = 1500 if bitflip else int(mdp["budget"])
    if args.episodes is None:
        args.episodes = 100 if bitflip else int(mdp.get("eval_episodes", 100))
    if args.stages is None:
        evenly = np.unique(np.round(np.linspace(0, n_human, 6)).astype(int))
        args.stages = "0,2,4,6,9,12" if bitflip else ",".join(str(k) for k in evenly)
    refs = {"references": tuple(args.reference)} if args.reference else {}
    config = QDConfig(
        size=args.size,
        iterations=args.iterations,
        episodes=min(30, args.episodes),
        difficulty=args.difficulty,
        **refs,
    ).for_family(family)
    policies = train_references(
        family, parse_references(config.references), args.seed, config.chunk
    )
    sets = {"qd": build_validation_set(family, "qd", config, args.seed, policies=policies)}
    uniform_config = QDConfig(
        size=len(sets["qd"].thetas), references=config.references, difficulty=args.difficulty
    )
    sets["uniform"] = build_validation_set(
        family, "uniform", uniform_config, args.seed, policies=policies
    )
    if family.integer_theta:
        sets["all"] = build_validation_set(family, "all", config, args.seed, policies=policies)
    if args.default_set if args.default_set is not None else not bitflip:
        # the family's own default (e.g. Lunar-Lander's 3 x 2 cell-centre grid, a uniform grid
        # of the QD set's size where `uniform` rounds to 2 x 2); not placed in the QD grid
        sets["default"] = SimpleNamespace(
            thetas=family.default_validation_set(), coverage=float("nan"), qd_score=float("nan")
        )
    print(
        f"validation sets ({args.domain}, seed {args.seed}, references "
        f"{' '.join(config.references)}, {time.perf_counter() - start:.0f} s):"
    )
    print(f"{'method':>8} {'size':>4} {'coverage':>8} {'QD-score':>8}  θ")
    for name, vset in sets.items():
        print(
            f"{name:>8} {len(vset.thetas):>4} {vset.coverage:>8.3f} {vset.qd_score:>8.3f}  "
            f"{[family.theta_to_json(t) for t in vset.thetas]}"
        )
    arc = sets["qd"].archive
    print(
        f"QD archive: {len(arc['thetas'])} elites {arc['thetas']}, coverage "
        f"{arc['coverage']:.3f}, QD-score {arc['qd_score']:.3f}, "
        f"{arc['unique_evaluations']} distinct θ evaluated"
    )
    print(
        "per iteration (coverage / QD-score): "
        + ", ".join(
            f"{h['iteration']}: {h['coverage']:.2f}/{h['qd_score']:.2f}"
            for h in arc["history"]
            if h["iteration"] in (1, 2, 3, 5, 10, 20, len(arc["history"]))
        )
    )

    specs = []
    for item in args.students.split(","):
        text, _, seed = item.partition("#")
        specs.append((text, int(seed or 0)))
    stages = sorted({int(s) for s in args.stages.split(",")})
    print(
        f"\nsnapshots: {len(specs)} students × {len(stages)} stages {stages} along the human "
        f"sequence, budget {args.budget}"
    )
    epsilon = float(mdp.get("epsilon", 0.05))
    rows = snapshot_scores(family, specs, args.budget, stages, args.episodes, sets, print, epsilon)
    test = np.array([r["test"] for r in rows])
    print(
        f"\npredicting the mean test score over {len(rows)} snapshots "
        f"(test range {test.min():.3f}..{test.max():.3f}):"
    )
    print(f"{'method':>8} {'size':>4} {'Pearson r':>9} {'Spearman ρ':>10} {'mean |val−test|':>15}")
    table = {}
    for name, vset in sets.items():
        val = np.array([r[name] for r in rows])
        pearson = float(stats.pearsonr(val, test)[0])
        spearman = float(stats.spearmanr(val, test)[0])
        gap = float(np.abs(val - test).mean())
        table[name] = {
            "size": len(vset.thetas),
            "pearson": pearson,
            "spearman": spearman,
            "mean_abs_gap": gap,
            "false_stops": sum(r[f"{name}_competent"] and not r["test_competent"] for r in rows),
            "late_stops": sum(r["test_competent"] and not r[f"{name}_competent"] for r in rows),
        }
        print(f"{name:>8} {len(vset.thetas):>4} {pearson:>9.3f} {spearman:>10.3f} {gap:>15.3f}")
    print(
        f"\ntermination (competent: every score >= {1 - epsilon:.2f}); "
        f"{sum(r['test_competent'] for r in rows)} of {len(rows)} snapshots are test-competent:"
    )
    for name, row in table.items():
        print(
            f"{name:>8}: {row['false_stops']} false stops (competent here, not on the test "
            f"set), {row['late_stops']} late stops"
        )
    print(f"total {time.perf_counter() - start:.0f} s")
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(
                {
                    "sets": {
                        n: v.to_json(family)
                        if hasattr(v, "to_json")
                        else {"thetas": [family.theta_to_json(t) for t in v.thetas]}
                        for n, v in sets.items()
                    },
                    "snapshots": rows,
                    "correlations": table,
                    "args": vars(args),
                },
                fh,
                indent=2,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
