"""Teacher episodes per CPU-second on simulated against real students, in one run.

The same teacher (the human sequence, or a learning teacher's untrained acting policy, which
takes no gradient steps here) designs ``--episodes`` sequences for students of the same spec
drawn from the training population, taught in lockstep batches of ``--batch`` students:

- ``real``: utsd's population-batched backend (the one teacher training uses on Bit-Flipping);
- ``simulated``: the ``simulator:SIM`` backend of a fitted simulator.

Both run in this process on one torch thread, alternating batch by batch so both see the same
machine load; the figure is process seconds per teacher episode and the ratio of the two.

    python benchmarks/simulator_speed.py --sim results/simulator-bitflip/sim
"""

from __future__ import annotations

import argparse
import json
import time

from utsd.domains import make_family
from utsd.experiments.lockstep import teach_lockstep
from utsd.runtime import derive_seed, setup_process
from utsd.students.population import load_population
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import make_teacher


def batch_seconds(family, spec, backend, teacher, batch, seed, mdp, validation_set) -> float:
    start = time.process_time()
    teach_lockstep(
        family,
        spec,
        [derive_seed(seed, "bench-student", i) for i in range(batch)],
        lambda i: make_teacher(teacher, family),
        [derive_seed(seed, "bench-run", i) for i in range(batch)],
        mdp,
        validation_set,
        backend=backend,
    )
    return time.process_time() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sim", required=True, help="A fitted simulator (utsd simulator fit --out)")
    ap.add_argument("--teacher", default="human", help="A teacher that needs no checkpoint")
    ap.add_argument("--episodes", type=int, default=32, help="Teacher episodes per backend")
    ap.add_argument("--batch", type=int, default=8, help="Students per lockstep batch")
    ap.add_argument("--json", action="store_true", help="Print the result as JSON")
    args = ap.parse_args()
    setup_process(1)
    from utsd.students.simulated import simulator_at

    sim = simulator_at(args.sim)
    family = make_family(sim.family.name)
    mdp = TeacherMDPConfig.for_family(
        family, {"budget": sim.budget, "horizon": sim.horizon, "track_test": bool(sim.t_size)}
    )
    population = load_population(family, "train")
    seconds = {"real": 0.0, "simulated": 0.0}
    episodes = 0
    for b in range(max(1, args.episodes // args.batch)):
        _, spec = population.sample(0, b)
        spec = spec.with_seed(0)
        for name, backend in (("real", "batched"), ("simulated", f"simulator:{args.sim}")):
            seconds[name] += batch_seconds(
                family, spec, backend, args.teacher, args.batch, b, mdp, sim.validation_set
            )
        episodes += args.batch
    per = {k: v / episodes for k, v in seconds.items()}
    result = {
        "teacher": args.teacher,
        "episodes_each": episodes,
        "process_seconds_per_episode": per,
        "episodes_per_cpu_second": {k: 1.0 / v for k, v in per.items()},
        "episodes_per_cpu_minute_simulated": 60.0 / per["simulated"],
        "speedup": per["real"] / per["simulated"],
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"{args.teacher}, {episodes} teacher episodes on each backend (lockstep {args.batch}):")
    for k in ("real", "simulated"):
        print(f"  {k:9s} {per[k]:8.4f} process-s per episode ({1 / per[k]:8.2f} per CPU-s)")
    print(
        f"  simulated: {60 / per['simulated']:,.0f} teacher episodes per CPU-minute, "
        f"{per['real'] / per['simulated']:,.0f}x the real students' rate"
    )


if __name__ == "__main__":
    main()
