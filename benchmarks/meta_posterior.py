"""What the meta-teacher's latent context does on a comparison's students: posterior width, how
far apart the students' posteriors are, and how much z changes the action.

Reruns the meta-teacher's runs of a tracked comparison record exactly (same trained teachers,
students, seeds; the rerun's sequence is checked against the record) and logs, before every
teacher step, the posterior q_φ(z|c) = N(μ, σ²) and the actor's distribution π(·|s, z) for the
sampled z that acted, for z = μ and for the prior mean z = 0. ``--students train`` runs the
same teachers on members of the training population instead (fresh seeds; nothing to check).

    python benchmarks/meta_posterior.py results/compare-bitflip-full
    python benchmarks/meta_posterior.py results/compare-bitflip-full --students train --seeds 2
    python benchmarks/meta_posterior.py - --config configs/bitflip/compare_headline.yaml \
        --checkpoint runs/adapt-kl0.01-s{seed} --seeds 1

Reported per student (mean over the runs' steps):
- σ²: mean posterior variance per latent dimension (1 = the prior: the context says nothing);
- KL: KL(q_φ(z|c) ‖ N(0, I)) in nats;
- TV(μ, 0): total-variation distance between π(·|s, μ) and π(·|s, 0) — how much the latent moves
  the policy; "mode μ≠0": fraction of steps whose greedy action differs between z = μ and z = 0;
- "modes/32 z": distinct greedy actions over 32 posterior samples (1 = sampling cannot change
  the choice);
- stalls: steps after which the mean validation score moved by < 0.01, and the share of them
  where the teacher then repeated its θ.
And across students: the spread of the final posterior means between students against the
posterior's own width (a ratio ≫ 1 means the latent tells students apart).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch
import yaml

from utsd.experiments.compare import CompareConfig, checkpoint_for, plan_runs, run_job
from utsd.teachers.context import kl_to_standard_normal
from utsd.teachers.pearl import PEARLTeacher


def _probs(teacher: PEARLTeacher, obs: np.ndarray, z: np.ndarray) -> np.ndarray:
    x = torch.as_tensor(np.concatenate([np.ravel(obs), np.ravel(z)])[None], dtype=torch.float32)
    with torch.no_grad():
        return torch.softmax(teacher.sac.head.actor(x), dim=-1)[0].numpy()


def instrument(log: list[dict]) -> None:
    """Replace PEARLTeacher.act by one that logs the posterior and the policy, then acts as
    before (the same z, drawn from the same generator)."""
    original = PEARLTeacher.act

    def act(self, obs, info):
        mu, var = self.posterior()
        state = self._eval_rng.bit_generator.state
        z = self._latent()
        self._eval_rng.bit_generator.state = state  # the original act draws this z again
        probe = np.random.default_rng(len(log))
        samples = mu + np.sqrt(var) * probe.standard_normal((32, mu.size))
        modes = {int(np.argmax(_probs(self, obs, s))) for s in samples}
        p_z, p_mu = _probs(self, obs, z), _probs(self, obs, mu)
        p_0 = _probs(self, obs, np.zeros_like(mu))
        action = original(self, obs, info)
        log.append(
            {
                "task": self._task,
                "var": float(np.mean(var)),
                "kl": float(kl_to_standard_normal(torch.as_tensor(mu), torch.as_tensor(var))),
                "mu": mu.tolist(),
                "tv_mu_0": float(0.5 * np.abs(p_mu - p_0).sum()),
                "mode_mu_ne_0": int(np.argmax(p_mu) != np.argmax(p_0)),
                "modes": len(modes),
                "p_act": float(p_z[int(np.argmax(p_z))]),
                "val": float(np.mean(obs)),
            }
        )
        return action

    PEARLTeacher.act = act


def _jobs(args, config: CompareConfig, root: str) -> list[dict]:
    family = config.make_family()
    validation_set = [family.theta_to_json(t) for t in config.validation_set(family)]
    pattern = args.checkpoint or str(Path(args.record) / "train" / "meta" / "seed{seed}")
    seeds = [k for k in config.seed_range if k < args.seeds]
    checkpoints = {("meta", k): checkpoint_for(pattern, k) for k in seeds}
    config.teacher_options = {"meta": dict(o.split("=", 1) for o in args.teacher_option)}
    for key, value in config.teacher_options["meta"].items():
        config.teacher_options["meta"][key] = yaml.safe_load(value)
    if args.students == "train":
        config.students = "train"  # the population's training members, as held-out runs
    config.teachers = ["meta"]
    jobs = plan_runs(config, root, checkpoints, validation_set)
    return [j for j in jobs if int(Path(j["out"]).parent.name.removeprefix("seed")) < args.seeds]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("record", help="a comparison record with train/meta/seed<k>/ and runs/meta/")
    ap.add_argument(
        "--config",
        default="",
        help="run this comparison config instead of the record's (no record to check against)",
    )
    ap.add_argument(
        "--checkpoint",
        default="",
        help="trained meta-teachers to use, {seed} = k (default: the record's train/meta/seed{k})",
    )
    ap.add_argument("--teacher-option", action="append", default=[], help="KEY=VALUE (YAML)")
    ap.add_argument("--students", choices=["heldout", "train"], default="heldout")
    ap.add_argument("--seeds", type=int, default=5, help="comparison seeds 0..N-1")
    ap.add_argument("--json", default="", help="write per-step logs here")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    config = CompareConfig.from_yaml(args.config or os.path.join(args.record, "config.yaml"))
    check = args.students == "heldout" and not args.config and not args.checkpoint
    log: list[dict] = []
    instrument(log)
    per_student, finals, final_vars, mismatches = defaultdict(list), defaultdict(list), [], 0
    with tempfile.TemporaryDirectory() as root:
        for job in _jobs(args, config, root):
            start = len(log)
            summary = run_job(job)
            new = json.loads((Path(job["out"]) / "summary.json").read_text())
            rel = Path(job["out"]).relative_to(root)
            recorded = Path(args.record) / rel / "summary.json"
            if check:
                old = json.loads(recorded.read_text())
                if old["sequence"] != new["sequence"]:
                    mismatches += 1
            label = new["student_label"]
            steps = log[start:]
            vals = [s["val"] for s in steps] + [float(np.mean(new["validation_scores"][-1:]))]
            for j, s in enumerate(steps):
                s["seed"], s["student"], s["theta"] = rel.parts[1], label, new["sequence"][j]
                if j + 1 < len(steps):
                    s["stall"] = int(abs(vals[j + 1] - vals[j]) < 0.01)
                    s["repeat_after_stall"] = int(
                        s["stall"] and new["sequence"][j + 1] == new["sequence"][j]
                    )
            per_student[label].extend(steps)
            finals[label].append(np.asarray(steps[-1]["mu"]))
            final_vars.append(steps[-1]["var"])
            print(f"{rel}: {new['sequence']} final test {summary['final_test_score']:.3f}")
    if check:
        print(f"\nreruns whose sequence differs from the record: {mismatches}")
    head = f"{'student':28s} {'steps':>5s} {'σ²':>6s} {'KL':>6s} {'TV(μ,0)':>8s}"
    print(head + f" {'mode μ≠0':>9s} {'modes/32 z':>10s} {'stalls':>6s} {'repeat':>6s}")
    for label, steps in per_student.items():
        stalls = [s for s in steps if s.get("stall")]
        rep = np.mean([s["repeat_after_stall"] for s in stalls]) if stalls else float("nan")
        print(
            f"{label:28s} {len(steps):5d} {np.mean([s['var'] for s in steps]):6.3f} "
            f"{np.mean([s['kl'] for s in steps]):6.2f} "
            f"{np.mean([s['tv_mu_0'] for s in steps]):8.3f} "
            f"{np.mean([s['mode_mu_ne_0'] for s in steps]):9.2f} "
            f"{np.mean([s['modes'] for s in steps]):10.2f} {len(stalls):6d} {rep:6.2f}"
        )
    # between-student spread of the final posterior means against the posterior's width
    means = np.stack([np.mean(v, axis=0) for v in finals.values()])
    within = float(np.mean(final_vars))
    between = float(np.mean(np.var(means, axis=0)))
    print(
        f"\nfinal posterior means: between-student variance {between:.3f} against the mean "
        f"posterior variance {within:.3f} (ratio {between / within:.2f})"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(log))
    return 0


if __name__ == "__main__":
    sys.exit(main())
