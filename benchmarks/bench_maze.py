"""How fast the Minigrid maze domain steps and trains, in one run, as ratios.

Raw env steps/s (random actions, episodes reset when they end):

- ``minigrid``: the real ``minigrid`` package's env (``MazeFamily.make_minigrid_env``: a
  ``MiniGridEnv`` and our observation wrapper), one env stepped in Python;
- ``numpy``: the natively batched numpy maze (``MazeFamily.make_vec``, SB3 ``VecEnv`` with
  auto-reset) with ``--envs`` sub-envs, counting every sub-env's steps.

Student steps/s (PPO with the family's defaults, ``configs/minigrid/family.yaml``, learning one
maze for ``--steps`` steps):

- ``sb3-minigrid``: stable-baselines3's PPO on a ``DummyVecEnv`` of minigrid-package envs (the
  loop a Minigrid user writes);
- ``sb3-numpy``: SB3's PPO on the numpy ``MazeVecEnv`` (utsd's ``SB3Student``);
- ``batched``: ``--population`` PPO students of utsd's population-batched backend, all steps of
  all members counted.

All on one process with one torch thread. ``--quick`` is a ~1-minute smoke run.

    python benchmarks/bench_maze.py --quick
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from utsd.domains import make_family
from utsd.runtime import setup_process
from utsd.students import SB3Student, parse_spec
from utsd.students.batched import make_population

DOMAIN = "utsd.domains.maze:MazeFamily"


def env_steps_minigrid(family, thetas, steps: int, seed: int) -> float:
    """Steps/s of one minigrid-package env, moved through ``thetas`` round-robin."""
    rng = np.random.default_rng(seed)
    envs = [family.make_minigrid_env(t) for t in thetas]
    actions = rng.integers(0, 3, size=steps)
    start = time.perf_counter()
    k = 0
    env = envs[0]
    env.reset()
    for a in actions:
        _, _, term, trunc, _ = env.step(int(a))
        if term or trunc:
            k = (k + 1) % len(envs)
            env = envs[k]
            env.reset()
    return steps / (time.perf_counter() - start)


def env_steps_numpy(family, thetas, n_envs: int, steps: int, seed: int) -> float:
    """Sub-env steps/s of one numpy ``MazeVecEnv`` of ``n_envs`` mazes."""
    rng = np.random.default_rng(seed)
    vec = family.make_vec([thetas[i % len(thetas)] for i in range(n_envs)], seed=seed)
    vec.reset()
    rounds = max(1, steps // n_envs)
    actions = rng.integers(0, 3, size=(rounds, n_envs))
    start = time.perf_counter()
    for a in actions:
        vec.step(a)
    return rounds * n_envs / (time.perf_counter() - start)


def student_sb3_minigrid(family, spec, theta, steps: int) -> float:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    keys = spec.to_dict()
    vec = DummyVecEnv([lambda: family.make_minigrid_env(theta)] * int(keys.get("n_envs", 8)))
    model = PPO(
        "MlpPolicy",
        vec,
        learning_rate=keys.get("lr", 3e-4),
        n_steps=keys["n_steps"],
        batch_size=keys["batch_size"],
        n_epochs=keys["n_epochs"],
        ent_coef=keys.get("ent_coef", 0.0),
        policy_kwargs={"net_arch": list(keys.get("net", [64, 64]))},
        seed=0,
        device="cpu",
    )
    start = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - start)


def student_sb3_numpy(family, spec, theta, steps: int) -> float:
    student = SB3Student(family, spec.with_seed(0))
    start = time.perf_counter()
    done = student.learn(theta, steps)
    return done / (time.perf_counter() - start)


def student_batched(family, spec, theta, steps: int, population: int) -> float:
    pop = make_population(family, spec, list(range(population)))
    start = time.perf_counter()
    done = pop.learn([theta] * population, steps)
    return float(np.sum(done)) / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a ~1-minute smoke run")
    parser.add_argument("--env-steps", type=int, default=50_000)
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=16_384, help="student steps per pipeline")
    parser.add_argument("--population", type=int, default=16)
    parser.add_argument("--json", default=None, help="also write the results here")
    args = parser.parse_args(argv)
    if args.quick:
        args.env_steps, args.steps, args.population = 5_000, 4_096, 8
    setup_process(1)
    family = make_family(DOMAIN)
    thetas = [np.array([float(k)]) for k in range(0, family.n_train, 7)]
    theta = family.human_sequence()[len(family.human_sequence()) // 2]
    spec = parse_spec("ppo", family.student_defaults)

    env = {
        "minigrid": env_steps_minigrid(family, thetas, args.env_steps, 0),
        "numpy": env_steps_numpy(family, thetas, args.envs, args.env_steps * 4, 0),
    }
    students = {
        "sb3-minigrid": student_sb3_minigrid(family, spec, theta, args.steps),
        "sb3-numpy": student_sb3_numpy(family, spec, theta, args.steps),
        "batched": student_batched(family, spec, theta, args.steps, args.population),
    }
    result = {
        "settings": vars(args),
        "env_steps_per_s": env,
        "env_ratio_numpy_over_minigrid": env["numpy"] / env["minigrid"],
        "student_steps_per_s": students,
        "student_ratio_over_sb3_minigrid": {
            k: v / students["sb3-minigrid"] for k, v in students.items()
        },
    }
    print(
        f"raw env steps/s: minigrid {env['minigrid']:,.0f}, numpy ({args.envs} envs) "
        f"{env['numpy']:,.0f}: x{result['env_ratio_numpy_over_minigrid']:.1f}"
    )
    base = students["sb3-minigrid"]
    for name, value in students.items():
        extra = f" ({args.population} students)" if name == "batched" else ""
        print(f"student steps/s {name}{extra}: {value:,.0f} (x{value / base:.2f})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)
    return result


if __name__ == "__main__":
    main()
