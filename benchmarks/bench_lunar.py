"""Student steps per second on Lunar-Lander: SB3 PPO vs the population-batched PPO backend.

Measured in one run, on one θ of the teacher range, with the family's calibrated PPO (8 envs x
256 steps, configs/lunar/family.yaml):

- ``env``: raw env steps/s of the family's envs under random actions: one
  ``ThetaLunarLander`` stepped directly, and the SB3 vector env ``family.make_vec`` of 8 envs;
- ``sb3``: one ``SB3Student`` (stable-baselines3 PPO) learning ``--steps`` steps;
- ``batched``: ``--population`` students of the same spec in one
  ``utsd.students.batched.make_population`` learning ``--steps`` steps each (their summed
  student steps per second of wall time), and ``batched_vec_api`` the same with each member's
  envs stepped through the SB3 ``VecEnv`` API (``step_async``/``step_wait``, an info dict per
  env and step) instead of directly: the baseline of ``batched_direct_over_vec_api``.

It prints each rate and the ratios batched / sb3 and sb3 / env (how much of a student step is
the simulator), as JSON with ``--json``. Unlike Bit-Flipping, Lunar-Lander has no natively
batched env: every student step is a Box2D step in Python, which bounds what batching the
networks can gain.

    python benchmarks/bench_lunar.py            # 25,000 steps per student (one environment)
    python benchmarks/bench_lunar.py --quick    # 4,096 steps per student (~1 minute)
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from utsd.domains import make_family
from utsd.domains.lunar_env import ThetaLunarLander
from utsd.runtime import setup_process
from utsd.students import make_student, parse_spec
from utsd.students.batched import make_population

FAMILY = "utsd.domains.lunar:LunarFamily"
THETA = np.array([14.0, 3.5])


def env_rates(family, steps: int) -> dict[str, float]:
    """Raw env steps/s: one env stepped directly, and an 8-env ``make_vec``."""
    rng = np.random.default_rng(0)
    env = ThetaLunarLander(*THETA)
    env.reset(seed=0)
    actions = rng.integers(0, 4, size=steps)
    start = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(int(a))
        if term or trunc:
            env.reset()
    single = steps / (time.perf_counter() - start)
    vec = family.make_vec([THETA] * 8, seed=0)
    vec.reset()
    batches = max(1, steps // 8)
    start = time.perf_counter()
    for _ in range(batches):
        vec.step(rng.integers(0, 4, size=8))
    vec8 = batches * 8 / (time.perf_counter() - start)
    vec.close()
    return {"env_single": single, "env_vec8": vec8}


def sb3_rate(family, spec, steps: int) -> float:
    student = make_student(family, spec.with_seed(0), "sb3")
    start = time.perf_counter()
    done = student.learn(THETA, steps)
    return done / (time.perf_counter() - start)


def batched_rate(family, spec, steps: int, size: int, direct: bool = True) -> float:
    population = make_population(family, spec, list(range(size)))
    population.envs.direct_step = direct
    start = time.perf_counter()
    done = population.learn([THETA] * size, steps)
    return float(np.sum(done)) / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="4,096 steps per student")
    parser.add_argument("--steps", type=int, default=None, help="steps per student")
    parser.add_argument("--population", type=int, default=8, help="batched students")
    parser.add_argument("--student", default="ppo", help="student spec (default: ppo)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    args = parser.parse_args(argv)
    setup_process()
    torch.set_num_threads(1)
    steps = args.steps or (4096 if args.quick else 25000)
    family = make_family(FAMILY)
    spec = parse_spec(args.student, family.student_defaults)
    out: dict[str, float] = {"steps_per_student": steps, "population": args.population}
    out.update(env_rates(family, max(steps, 4096)))
    out["sb3_student_steps_per_s"] = sb3_rate(family, spec, steps)
    out["batched_student_steps_per_s"] = batched_rate(family, spec, steps, args.population)
    out["batched_vec_api_student_steps_per_s"] = batched_rate(
        family, spec, steps, args.population, direct=False
    )
    out["batched_direct_over_vec_api"] = (
        out["batched_student_steps_per_s"] / out["batched_vec_api_student_steps_per_s"]
    )
    out["batched_over_sb3"] = out["batched_student_steps_per_s"] / out["sb3_student_steps_per_s"]
    out["sb3_over_env_vec8"] = out["sb3_student_steps_per_s"] / out["env_vec8"]
    out["batched_over_env_vec8"] = out["batched_student_steps_per_s"] / out["env_vec8"]
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        for key, val in out.items():
            print(f"{key:>30}: {val:,.3f}" if isinstance(val, float) else f"{key:>30}: {val}")
    return out


if __name__ == "__main__":
    main()
