"""Where one teacher-training round's time goes: a cProfile of one lockstep round of 16
students of one sampled spec, sorted by cumulative time. On Bit-Flipping it is the full
protocol's training (budget 5,000, H = 12, validation ``all``, 100 evaluation episodes); on
another domain, the domain's own settings (configs/<domain>/family.yaml) and validation set.

    python benchmarks/profile_training_round.py --teacher meta
    python benchmarks/profile_training_round.py --domain minigrid --validation qd
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time

from utsd.experiments.train import TrainConfig, train_teacher

MDP = {"budget": 5000, "horizon": 12, "epsilon": 0.05, "eval_episodes": 100, "step_cost": 0.2}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--teacher", default="meta", help="a trainable teacher (default meta)")
    ap.add_argument("--domain", default="bitflip", help="environment family (default bitflip)")
    ap.add_argument("--validation", default=None, help="validation set (default: see above)")
    ap.add_argument("--rows", type=int, default=35, help="profile rows to print (default 35)")
    args = ap.parse_args(argv)
    bitflip = args.domain == "bitflip"
    config = TrainConfig(
        teacher=args.teacher,
        episodes=16,
        checkpoint_every=16,
        student_backend="batched",
        batch_students=16,
        workers=1,
        domain=args.domain,
        validation=args.validation or ("all" if bitflip else "default"),
        seed=0,
        mdp=MDP if bitflip else {},
    )
    with tempfile.TemporaryDirectory() as tmp:
        profile = cProfile.Profile()
        start = time.perf_counter()
        profile.runcall(train_teacher, config, f"{tmp}/train", progress=False, tensorboard=False)
        print(f"one round of 16 episodes: {time.perf_counter() - start:.1f} s (under cProfile)")
    pstats.Stats(profile).sort_stats("cumulative").print_stats(args.rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
