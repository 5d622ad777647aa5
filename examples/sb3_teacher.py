"""Any stable-baselines3 algorithm taught by a utsd teacher: ``TeacherCallback``.

The model trains on ``TeacherSB3VecEnv``, whose envs are the teacher's current θ; the callback
measures the validation set between rollouts once B steps are trained on θ, tells the teacher,
switches θ, and stops learning when the sequence ends (competent, or H environments).

    python examples/sb3_teacher.py --domain bitflip --teacher dr --seed 0
    python examples/sb3_teacher.py --algo a2c --tiny        # seconds (or UTSD_TINY=1)
"""

from __future__ import annotations

import argparse
import os

from stable_baselines3 import A2C, DQN, PPO

from utsd.integrations.sb3 import TeacherCallback, TeacherSB3VecEnv

ALGOS = {"ppo": PPO, "a2c": A2C, "dqn": DQN}


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--domain", default="bitflip", help="environment family [bitflip]")
    p.add_argument("--teacher", default="dr", help="teacher name or checkpoint [dr]")
    p.add_argument("--algo", default="ppo", choices=sorted(ALGOS))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--n-envs", type=int, default=8)
    p.add_argument("--tiny", action="store_true", help="tiny settings (tests); or UTSD_TINY=1")
    args = p.parse_args(argv)
    tiny = args.tiny or bool(os.environ.get("UTSD_TINY"))
    mdp = {"budget": 64, "horizon": 2, "eval_episodes": 4} if tiny else None
    n_envs = 1 if args.algo == "dqn" else (2 if tiny else args.n_envs)
    kwargs = {"n_steps": 16} if tiny and args.algo != "dqn" else {}

    env = TeacherSB3VecEnv(args.domain, n_envs, seed=args.seed)
    model = ALGOS[args.algo]("MlpPolicy", env, seed=env.student_seed, device="cpu", **kwargs)
    callback = TeacherCallback(args.teacher, args.domain, mdp=mdp)
    model.learn(
        10 * (mdp["horizon"] * mdp["budget"] if mdp else env.max_timesteps), callback=callback
    )

    summary = callback.summary()
    state = "competent" if summary["terminated"] else "not competent"
    print(
        f"{summary['teacher']} + {args.algo} on {summary['domain']}: sequence "
        f"{summary['sequence']}, validation {[round(v, 3) for v in summary['validation_scores']]}"
        f" ({state} after {summary['sequence_length']} environments, "
        f"{model.num_timesteps} student steps)"
    )
    return summary


if __name__ == "__main__":
    main()
