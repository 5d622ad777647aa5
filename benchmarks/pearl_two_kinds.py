"""Does the meta-teacher adapt? Two synthetic kinds of student that need different θ.

Kind A learns only on easy θ (m ∈ {1, 2, 3}), kind B only on hard θ (m ∈ {10, 11, 12}); each
good environment adds 0.34 to a skill that every validation θ reports, so three good
environments make a student competent, and both kinds look the same (skill 0) until the
teacher has tried something. A teacher that adapts learns from the first transitions which
kind it faces and then gives that kind's θ; one without memory of the transitions cannot tell
the kinds apart by their (identical) scores after a wasted environment. No RL student is
trained, so this isolates the teacher: the meta-teacher (PEARL, latent context) and its
single-task ablation are trained on alternating kinds, then teach fresh students of each kind
(new spec keys, so no stored context: only this sequence's transitions inform the posterior).

Reported per teacher and kind: the fraction of θ after the first one that are the kind's good
θ, the mean sequence length (H = 6; 3 is the best possible, about 3.5 with one exploratory
step), and for the meta-teacher the posterior means at the end of the sequences.

    python benchmarks/pearl_two_kinds.py --episodes 200 --updates 20
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from utsd.domains import make_family
from utsd.experiments.run import run_sequence
from utsd.runtime import setup_process
from utsd.students import parse_spec
from utsd.students.base import Student
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import make_teacher

GOOD = {"A": (1, 2, 3), "B": (10, 11, 12)}


class KindStudent(Student):
    """A synthetic student: skill grows only on its kind's good θ; scores = skill everywhere."""

    def __init__(self, spec, good):
        self.spec, self.good, self.skill, self._steps = spec, set(good), 0.0, 0

    def learn(self, theta, steps):
        if int(np.asarray(theta).reshape(-1)[0]) in self.good:
            self.skill = min(1.0, self.skill + 0.34)
        self._steps += steps
        return steps

    def act(self, obs):
        raise NotImplementedError("a synthetic student has no policy")

    @property
    def steps_trained(self):
        return self._steps

    def save(self, path):
        pass

    def evaluate(self, thetas, episodes, seed):
        return np.full(len(thetas), self.skill)


def spec(family, kind: str, tag: int):
    """A spec key per (kind, tag): the teacher's task identity (lr is never used)."""
    lr = (1 if kind == "A" else 2) * 10.0**-tag
    return parse_spec(f"ppo:lr={lr}", family.student_defaults)


def train_and_test(
    name: str, episodes: int, updates: int, students: int, seed: int
) -> dict[str, dict]:
    """Train ``name`` on alternating kinds, then teach ``students`` fresh students per kind;
    per kind: good-θ fraction after the first θ, lengths, posterior means (meta only)."""
    setup_process()
    family = make_family("bitflip")
    mdp = TeacherMDPConfig(budget=1, horizon=6, eval_episodes=1, track_test=False)
    validation = [np.array([1.0]), np.array([6.0]), np.array([12.0])]
    options = dict(hidden=[64, 64], updates_per_episode=updates, batch_size=64)
    extra = {"encoder_hidden": [64, 64], "latent_dim": 2} if name == "meta" else {}
    teacher = make_teacher(name, family, seed=seed, **options, **extra)
    teacher.training = True
    torch.manual_seed(seed)
    start = time.perf_counter()
    for e in range(episodes):
        kind = "AB"[e % 2]
        student = KindStudent(spec(family, kind, 3), GOOD[kind])
        run_sequence(family, teacher, student, mdp, seed * 100_000 + e, validation_set=validation)
    out: dict[str, dict] = {"wall_seconds": time.perf_counter() - start}
    teacher.training = False
    for kind in "AB":
        good = total = 0
        lengths, means = [], []
        for k in range(students):
            student = KindStudent(spec(family, kind, 5 + k), GOOD[kind])
            s = run_sequence(family, teacher, student, mdp, 10**6 + k, validation_set=validation)
            rest = [int(m) for m in s["sequence"][1:]]
            good += sum(m in GOOD[kind] for m in rest)
            total += len(rest)
            lengths.append(s["sequence_length"])
            if name == "meta":
                means.append(teacher.posterior()[0])
        out[kind] = {
            "good_fraction": good / max(total, 1),
            "lengths": lengths,
            "posterior_means": [m.tolist() for m in means],
        }
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=200, help="training episodes (default 200)")
    ap.add_argument("--updates", type=int, default=20, help="updates per episode (default 20)")
    ap.add_argument("--students", type=int, default=8, help="test students per kind (default 8)")
    ap.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    ap.add_argument("--teachers", default="meta,single-task", help="(default meta,single-task)")
    args = ap.parse_args(argv)
    for name in args.teachers.split(","):
        res = train_and_test(name, args.episodes, args.updates, args.students, args.seed)
        print(f"{name}: trained {args.episodes} episodes in {res['wall_seconds']:.1f} s")
        for kind in "AB":
            r = res[kind]
            line = (
                f"  kind {kind}: good θ after the first {r['good_fraction']:.2f}, "
                f"length {np.mean(r['lengths']):.2f} ± {np.std(r['lengths'], ddof=1):.2f}"
            )
            if r["posterior_means"]:
                mean = np.mean(r["posterior_means"], axis=0)
                sd = np.std(r["posterior_means"], axis=0)
                line += f", posterior mean [{', '.join(f'{v:+.2f}' for v in mean)}]"
                line += f" (sd [{', '.join(f'{v:.2f}' for v in sd)}])"
            print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
