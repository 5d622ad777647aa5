"""Where one Lunar-Lander teacher step's time goes: training vs validation vs test evaluation.

A population of ``--population`` batched students of one spec follows the human sequence for
``--steps`` teacher steps. Before the first step and after each, every member is measured on
the family's validation set and on its test set (``--eval-episodes`` greedy episodes per θ,
the family's default 20); the benchmark times the training (B = ``--budget`` student steps per
member) and the two measurements separately, and counts the env steps each measurement took
(episodes last up to 1,000 steps, so a student that hovers costs more to measure than one that
crashes), and reports the test set's landing (``is_success``) and crash fractions beside the
normalized score. It prints one row per teacher step and the totals, as JSON with ``--json``.

    python benchmarks/lunar_step_cost.py                 # 4 PPO students, 3 steps of 25k
    python benchmarks/lunar_step_cost.py --steps 1 --population 2
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from utsd.domains import make_family
from utsd.runtime import setup_process
from utsd.students import parse_spec
from utsd.students.batched import make_population

EVAL_SEED = 12345
FAMILY = "utsd.domains.lunar:LunarFamily"


def measure(population, family, thetas, episodes: int) -> tuple[float, int, float, float, float]:
    """(seconds, env steps, mean score, success fraction, crash fraction) of measuring every
    member on ``thetas``; success is the env's ``is_success`` (landed between the flags)."""
    start = time.perf_counter()
    steps, scores, success, crashed = 0, [], [], []
    for i in range(population.size):
        result = population.member(i).rollout(thetas, episodes, EVAL_SEED)
        steps += int(result.lengths.sum())
        scores.append(family.score(result).mean())
        success.append(result.successes.mean())
        crashed.append(result.extras["crashed"].mean())
    seconds = time.perf_counter() - start
    return seconds, steps, float(np.mean(scores)), float(np.mean(success)), float(np.mean(crashed))


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--population", type=int, default=4, help="students (default 4)")
    ap.add_argument("--steps", type=int, default=3, help="teacher steps (default 3)")
    ap.add_argument("--budget", type=int, default=25_000, help="B per step (default 25000)")
    ap.add_argument("--eval-episodes", type=int, default=None, help="default: the family's")
    ap.add_argument("--student", default="ppo", help="student spec (default ppo)")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = ap.parse_args(argv)
    setup_process()
    family = make_family(FAMILY)
    episodes = args.eval_episodes or int(family.defaults().mdp["eval_episodes"])
    spec = parse_spec(args.student, family.student_defaults)
    population = make_population(family, spec, list(range(args.population)))
    validation, test = family.default_validation_set(), family.test_set()
    rows = []
    for t in range(args.steps + 1):
        train_s = 0.0
        if t:
            theta = family.human_sequence()[t - 1]
            start = time.perf_counter()
            population.learn([theta] * args.population, args.budget)
            train_s = time.perf_counter() - start
        val_s, val_steps, val_score, _, _ = measure(population, family, validation, episodes)
        test_s, test_steps, test_score, success, crashed = measure(
            population, family, test, episodes
        )
        rows.append(
            {
                "step": t,
                "train_s": round(train_s, 1),
                "validation_s": round(val_s, 1),
                "validation_env_steps": val_steps,
                "test_s": round(test_s, 1),
                "test_env_steps": test_steps,
                "validation_score": round(val_score, 3),
                "test_score": round(test_score, 3),
                "test_success": round(success, 3),
                "test_crashed": round(crashed, 3),
            }
        )
        if not args.json:
            print(rows[-1], flush=True)
    totals = {k: round(sum(r[k] for r in rows), 1) for k in ("train_s", "validation_s", "test_s")}
    if args.json:
        print(json.dumps({"rows": rows, "totals": totals}, indent=1))
    else:
        print(
            "totals:",
            totals,
            f"({args.population} students, {len(validation)} validation "
            f"and {len(test)} test θ, {episodes} episodes each)",
        )
    return rows


if __name__ == "__main__":
    main()
