"""``utsd simulator check``: how faithful a simulator is on real sequences it did not see.

On the real transitions under ``--against`` (other seeds, other teachers' sequences):

- **one step**: the ensemble's mean prediction of the next scores against the real ones, mean
  absolute error per validation θ (and over the test set), beside the error of "no change"
  (the scores before), the baseline any model has to beat;
- **many steps**: from each real sequence's initial scores, ``rollouts`` simulated students
  follow the real θ sequence; the mean validation score per step against the real one;
- **distributions**: the human, dr, direct and fixed-best teachers teach simulated students of
  the real runs' specs; sequence length, competent fraction and final validation score against
  the real runs, with the 1-Wasserstein distance of the two length distributions;
- **support**: θ the real sequences trained on that the fitting data never did (the
  simulator's predictions there are extrapolation).

Writes ``fidelity.json``, ``report.md`` and ``fidelity.png`` into the output directory.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from utsd.errors import UTSDError
from utsd.runtime.rundir import write_json_atomic, write_text_atomic
from utsd.runtime.seeding import derive_seed
from utsd.simulator.features import parse_any_spec
from utsd.simulator.fit import select
from utsd.simulator.records import json_digest, load_transitions
from utsd.simulator.simulator import Simulator, load_simulator

SIMULATED_TEACHERS = ("human", "dr", "direct", "fixed-best")


def wasserstein1(a: list[float], b: list[float]) -> float:
    """1-Wasserstein distance of two samples (the area between their empirical CDFs)."""
    if not a or not b:
        return float("nan")
    qs = np.linspace(0.0, 1.0, 201)
    return float(np.mean(np.abs(np.quantile(a, qs) - np.quantile(b, qs))))


def one_step(sim: Simulator, sequences) -> dict[str, Any]:
    rows = [tr for seq in sequences.values() for tr in seq]
    before = np.stack([np.concatenate([tr.validation_before, np.zeros(sim.t_size)]) for tr in rows])
    specs = [sim.spec_vec(parse_any_spec(tr.student, sim.family)) for tr in rows]
    pred = sim.mean_step(before, [tr.theta for tr in rows], [tr.step for tr in rows], specs)
    real = np.stack([tr.validation_after for tr in rows])
    prev = np.stack([tr.validation_before for tr in rows])
    out = {
        "transitions": len(rows),
        "validation_mae": np.abs(pred[:, : sim.k] - real).mean(axis=0).tolist(),
        "no_change_mae": np.abs(prev - real).mean(axis=0).tolist(),
    }
    with_test = [i for i, tr in enumerate(rows) if tr.test_after is not None]
    if sim.t_size and with_test:
        real_t = np.stack([rows[i].test_after for i in with_test])
        out["test_mean_mae"] = float(np.abs(pred[with_test, sim.k :] - real_t).mean())
    return out


def many_steps(sim: Simulator, sequences, rollouts: int, seed: int) -> dict[str, Any]:
    """Mean validation score per step, simulated along each real θ sequence vs real."""
    errors: dict[int, list[float]] = {}
    curves = []
    for n, (name, seq) in enumerate(sorted(sequences.items())):
        if seq[0].step != 1:
            continue
        svec = sim.spec_vec(parse_any_spec(seq[0].student, sim.family))
        rngs = [
            np.random.default_rng(derive_seed(seed, "check-rollout", n, j)) for j in range(rollouts)
        ]
        members = np.array([int(r.integers(sim.members)) for r in rngs])
        state = np.repeat(
            np.concatenate([seq[0].validation_before, np.zeros(sim.t_size)])[None], rollouts, 0
        )
        sim_curve, real_curve = [], []
        for tr in seq:
            state = sim.step(
                state,
                [tr.theta] * rollouts,
                [tr.step] * rollouts,
                np.repeat(svec[None], rollouts, 0),
                members,
                rngs,
            )
            sim_curve.append(float(state[:, : sim.k].mean()))
            real_curve.append(float(tr.validation_after.mean()))
            errors.setdefault(tr.step, []).append(abs(sim_curve[-1] - real_curve[-1]))
        curves.append(
            {
                "sequence": name,
                "teacher": seq[0].teacher,
                "real": real_curve,
                "simulated": sim_curve,
            }
        )
    per_step = {str(t): float(np.mean(v)) for t, v in sorted(errors.items())}
    flat = [e for v in errors.values() for e in v]
    return {
        "mae": float(np.mean(flat)) if flat else None,
        "mae_per_step": per_step,
        "curves": curves,
    }


def simulated_runs(sim: Simulator, specs: list[str], teacher: str, per_spec: int, seed: int):
    """Summaries of ``teacher`` teaching ``per_spec`` simulated students of each spec."""
    from utsd.experiments.run import run_sequence
    from utsd.students import make_student, parse_spec
    from utsd.teacher_mdp import TeacherMDPConfig
    from utsd.teachers import make_teacher

    family = sim.family
    overrides = {"budget": sim.budget, "horizon": sim.horizon, "track_test": bool(sim.t_size)}
    mdp = TeacherMDPConfig.for_family(family, overrides)
    backend = f"simulator:{sim.info['path']}"
    out = []
    for i, text in enumerate(specs):
        spec = parse_spec(text, family.student_defaults)
        for j in range(per_spec):
            s = spec.with_seed(derive_seed(seed, "check-student", i, j))
            summary = run_sequence(
                family,
                make_teacher(teacher, family),
                make_student(family, s, backend),
                mdp,
                derive_seed(seed, "check-run", i, j),
                validation_set=sim.validation_set,
            )
            out.append(summary)
    return out


def distributions(sim: Simulator, sequences, per_spec: int, seed: int, epsilon: float):
    by_teacher: dict[str, list] = {}
    for seq in sequences.values():
        by_teacher.setdefault(seq[0].teacher, []).append(seq)
    out = {}
    for teacher in SIMULATED_TEACHERS:
        real = by_teacher.get(teacher)
        if not real or any(seq[0].step != 1 for seq in real):
            continue
        real_len = [len(seq) for seq in real]
        real_ok = [bool(np.all(seq[-1].validation_after >= 1 - epsilon)) for seq in real]
        real_final = [float(seq[-1].validation_after.mean()) for seq in real]
        sims = simulated_runs(sim, [seq[0].student for seq in real], teacher, per_spec, seed)
        sim_len = [s["sequence_length"] for s in sims]
        sim_final = [s["validation_scores"][-1] for s in sims]
        out[teacher] = {
            "real": {
                "runs": len(real),
                "length_mean": float(np.mean(real_len)),
                "length_sd": float(np.std(real_len)),
                "competent": float(np.mean(real_ok)),
                "final_validation": float(np.mean(real_final)),
            },
            "simulated": {
                "runs": len(sims),
                "length_mean": float(np.mean(sim_len)),
                "length_sd": float(np.std(sim_len)),
                "competent": float(np.mean([s["terminated"] for s in sims])),
                "final_validation": float(np.mean(sim_final)),
            },
            "length_wasserstein1": wasserstein1(real_len, sim_len),
            "real_lengths": real_len,
            "simulated_lengths": sim_len,
        }
    return out


def outside_support(sim: Simulator, data) -> list[Any]:
    """θ the real sequences used that the fitting data never trained on."""
    support = sim.info.get("support") or {}
    family, out = sim.family, []
    for tr in data.transitions:
        action = np.asarray(family.encode(family.validate(tr.theta, bounds="any")), dtype=float)
        if "actions" in support:
            outside = int(action.item()) not in set(support["actions"])
        else:
            lo, hi = np.asarray(support.get("low")), np.asarray(support.get("high"))
            outside = bool(np.any(action.ravel() < lo - 1e-9) or np.any(action.ravel() > hi + 1e-9))
        if outside and tr.theta not in out:
            out.append(tr.theta)
    return out


def check_simulator(
    sim_path: str,
    against: list[str],
    out: str | None = None,
    *,
    rollouts: int = 20,
    per_spec: int = 5,
    seed: int = 0,
) -> dict[str, Any]:
    """The fidelity report of the simulator at ``sim_path`` on the records under ``against``."""
    sim = load_simulator(sim_path)
    sim.info["path"] = str(sim_path)
    family = sim.family
    data = load_transitions(against)
    data, val_sha, _ = select(family, data, sim.budget)
    if not data.transitions:
        raise UTSDError(
            f"no transitions of B = {sim.budget} under {', '.join(against)} to check against"
        )
    if val_sha != json_digest(sim.validation_set):
        k = len(data.validation_sets.get(val_sha, []))
        raise UTSDError(
            f"the records under {', '.join(against)} measure another validation set (K = {k}, "
            f"digest {val_sha}) than the simulator's (K = {sim.k}); check it on records of its own"
        )
    used = set((sim.info.get("provenance") or {}).get("sources", []))
    overlap = [a for a in against if str(Path(a)) in used]
    sequences = data.sequences()
    epsilon = float(family.defaults().mdp.get("epsilon", 0.05))
    report = {
        "simulator": str(sim_path),
        "against": against,
        "sequences": len(sequences),
        "fitted_on_these_records": overlap,
        "validation_set": sim.validation_set,
        "one_step": one_step(sim, sequences),
        "many_steps": many_steps(sim, sequences, rollouts, seed),
        "distributions": distributions(sim, sequences, per_spec, seed, epsilon),
        "outside_support": outside_support(sim, data),
    }
    target = Path(out) if out else Path(sim_path) / "check"
    target.mkdir(parents=True, exist_ok=True)
    write_json_atomic(target / "fidelity.json", report)
    write_text_atomic(target / "report.md", format_report(report))
    figure(report, target / "fidelity.png")
    return report


def format_report(r: dict[str, Any]) -> str:
    lines = [
        f"# Simulator fidelity: {r['simulator']}",
        "",
        f"Against {', '.join(r['against'])}: {r['sequences']} real sequences, "
        f"{r['one_step']['transitions']} transitions.",
        "",
    ]
    if r["fitted_on_these_records"]:
        lines += [
            f"**Warning**: the simulator was fitted on {', '.join(r['fitted_on_these_records'])}; "
            "this is no check on unseen data.",
            "",
        ]
    if r["outside_support"]:
        shown = ", ".join(json.dumps(t) for t in r["outside_support"][:8])
        lines += [
            f"**Warning**: {len(r['outside_support'])} θ outside the fitting data's "
            f"support (extrapolated): {shown}",
            "",
        ]
    o = r["one_step"]
    lines += [
        "## One step: mean absolute error per validation θ",
        "",
        "| θ | simulator | no change |",
        "| --- | --- | --- |",
    ]
    for theta, a, b in zip(r["validation_set"], o["validation_mae"], o["no_change_mae"]):
        lines.append(f"| {json.dumps(theta)} | {a:.3f} | {b:.3f} |")
    lines.append(
        f"| mean | {np.mean(o['validation_mae']):.3f} | {np.mean(o['no_change_mae']):.3f} |"
    )
    if "test_mean_mae" in o:
        lines += ["", f"Test scores, one step: mean absolute error {o['test_mean_mae']:.3f}."]
    m = r["many_steps"]
    if m["mae"] is not None:
        lines += [
            "",
            "## Many steps along the real θ sequences",
            "",
            f"Mean validation score, simulated (mean of rollouts) against real: mean "
            f"absolute error {m['mae']:.3f} over all steps; per step: "
            + ", ".join(f"{t}: {e:.3f}" for t, e in m["mae_per_step"].items())
            + ".",
        ]
    if r["distributions"]:
        lines += [
            "",
            "## Teachers on simulated against real students",
            "",
            "| teacher | runs real / sim | length real | length sim | W1 | competent real "
            "| competent sim | final val. real | final val. sim |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for name, d in r["distributions"].items():
            a, b = d["real"], d["simulated"]
            lines.append(
                f"| {name} | {a['runs']} / {b['runs']} | {a['length_mean']:.2f} ± "
                f"{a['length_sd']:.2f} | {b['length_mean']:.2f} ± {b['length_sd']:.2f} | "
                f"{d['length_wasserstein1']:.2f} | {a['competent']:.2f} | {b['competent']:.2f} | "
                f"{a['final_validation']:.3f} | {b['final_validation']:.3f} |"
            )
    return "\n".join(lines) + "\n"


def figure(r: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = r["many_steps"]["curves"]
    teachers = sorted({c["teacher"] for c in curves})[:6]
    if not teachers:
        return
    fig, axes = plt.subplots(1, len(teachers), figsize=(3.2 * len(teachers), 3), squeeze=False)
    for ax, teacher in zip(axes[0], teachers):
        mine = [c for c in curves if c["teacher"] == teacher]
        for c in mine[:12]:
            steps = np.arange(1, len(c["real"]) + 1)
            ax.plot(steps, c["real"], color="k", alpha=0.4, lw=1)
            ax.plot(steps, c["simulated"], color="tab:orange", alpha=0.6, lw=1)
        ax.set_title(f"{teacher} ({len(mine)} seq.)")
        ax.set_xlabel("teacher step")
        ax.set_ylim(0, 1.02)
    axes[0][0].set_ylabel("mean validation score")
    axes[0][0].plot([], [], color="k", label="real")
    axes[0][0].plot([], [], color="tab:orange", label="simulated")
    axes[0][0].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
