"""``utsd report DIR``: results.json, report.md and figures/*.png from run directories alone."""

from __future__ import annotations

import json
import os
import platform
from typing import Any

import yaml

from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.report import figures
from utsd.report.aggregate import aggregate, load_runs, rliable_intervals
from utsd.report.paired import format_interval, paired_tables
from utsd.report.past_competence import past_competence, past_competence_lines
from utsd.report.per_student import per_student, per_student_lines
from utsd.report.stops import validation_stops, validation_stops_lines
from utsd.report.training import training_summary
from utsd.runtime.config import load_yaml_mapping
from utsd.runtime.lock import directory_lock
from utsd.runtime.rundir import (
    describe_contents,
    directory_contents,
    write_json_atomic,
    write_text_atomic,
)
from utsd.runtime.seeding import recorded_seeding, using_seeding


def paper_numbers(config: dict[str, Any]) -> dict[str, str]:
    """The paper's sequence length per teacher for the comparison's domain, printed beside
    ours (``paper`` in the domain's ``family.yaml``); none for a domain that cannot be built."""
    from utsd.domains import make_family
    from utsd.errors import UTSDError

    try:
        family = make_family(config.get("domain") or "", **(config.get("domain_options") or {}))
    except UTSDError:
        return {}
    return dict(family.defaults().paper)


def machine_description() -> dict[str, Any]:
    import torch

    return {
        "platform": platform.platform(),
        "processor": platform.processor() or "unknown",
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "torch": torch.__version__,
    }


def _fingerprint(stats: Any) -> str:
    """What identifies the runs behind per-teacher statistics (not the report's format)."""
    keys = ("seeds", "runs", "score_matrix", "sequence_length_mean", "students")
    if not isinstance(stats, dict):
        return ""
    return json.dumps(
        {t: {k: s.get(k) for k in keys} for t, s in stats.items() if isinstance(s, dict)},
        sort_keys=True,
    )


def runs_machine(root: str, stats: dict[str, Any], n_runs: int) -> dict[str, Any]:
    """The machine the runs were made on: this one, unless ``root/results.json`` already
    describes exactly these runs (same count, same per-teacher statistics), in which case its
    machine is kept, so a report rebuilt elsewhere stays as it was."""
    try:
        with open(os.path.join(root, "results.json")) as fh:
            previous = json.load(fh)
    except (OSError, ValueError):
        previous = None
    if (
        isinstance(previous, dict)
        and isinstance(previous.get("machine"), dict)
        and previous.get("runs") == n_runs
        and _fingerprint(previous.get("teachers")) == _fingerprint(json.loads(json.dumps(stats)))
    ):
        return previous["machine"]
    return machine_description()


def _order(stats: dict[str, Any], preferred: list[str] | None) -> dict[str, Any]:
    names = [n for n in (preferred or []) if n in stats] + sorted(set(stats) - set(preferred or []))
    return {n: stats[n] for n in names}


def drawing_family(domain: str, config: dict[str, Any]) -> Any:
    """The comparison's family where it can draw its environments, else None (a family that
    cannot be built here, e.g. a user's module not on the path, only loses the picture)."""
    try:
        family = make_family(domain, **(config.get("domain_options") or {}))
    except (UTSDError, ImportError):  # the report's other parts do not need the family
        return None
    return family if family.can_draw else None


def validation_thetas(config: dict[str, Any]) -> list[Any] | None:
    """θ of the comparison's validation set where its config names a list or a file."""
    value = config.get("validation")
    if isinstance(value, list):
        return value
    if isinstance(value, str) and os.path.isfile(value):
        with open(value) as fh:
            return list(json.load(fh).get("thetas") or []) or None
    return None


def mdp_epsilon(config: dict[str, Any], domain: str | None = None) -> float:
    """The comparison's ε (competence: every validation score ≥ 1 − ε): its config's, else
    its family's default (Lunar-Lander's is 0.1), else the teacher MDP's."""
    from utsd.teacher_mdp import TeacherMDPConfig

    given = (config.get("mdp") or {}).get("epsilon")
    if given is not None:
        return float(given)
    if domain is not None:
        try:
            family = make_family(domain, **(config.get("domain_options") or {}))
            default = family.defaults().mdp.get("epsilon")
        except (UTSDError, ImportError):  # a family that cannot be built here
            default = None
        if default is not None:
            return float(default)
    return float(TeacherMDPConfig.epsilon)


def missing_runs(root: str) -> tuple[int, dict[str, list[str]]]:
    """(runs the comparison in ``root`` plans, its runs without a ``summary.json`` per
    teacher, as ``seedK/I-LABEL``): a run not made yet, or one still running. A directory of
    runs without a comparison config plans none (nothing is known missing)."""
    from utsd.experiments.compare import plan_runs
    from utsd.experiments.compare_config import CompareConfig

    cfg_path = os.path.join(root, "config.yaml")
    if not os.path.isfile(cfg_path):
        return 0, {}
    jobs = plan_runs(CompareConfig.from_yaml(cfg_path), root, {}, [])
    missing: dict[str, list[str]] = {}
    for job in jobs:
        if not os.path.isfile(os.path.join(job["out"], "summary.json")):
            name = os.path.relpath(job["out"], os.path.join(root, "runs", job["teacher"]))
            missing.setdefault(job["teacher"], []).append(name)
    return len(jobs), missing


def describe_missing(expected: int, missing: dict[str, list[str]]) -> str:
    """``3 of 24 runs missing (dr: seed1/0-ppo, seed1/2-ppo; meta: 1 run)``: at most three
    runs named per teacher."""
    parts = []
    for teacher, names in missing.items():
        shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        parts.append(f"{teacher}: {shown}")
    n = sum(len(v) for v in missing.values())
    return f"{n} of {expected} runs missing ({'; '.join(parts)})"


def build_report(root: str, reps: int = 2000, partial: bool = False) -> dict[str, Any]:
    """Aggregate every run under ``root`` and write the report files; return results.json.
    ``root`` must be a comparison (or a directory of runs without a manifest), and no other
    process may be writing it (its lock is taken while the report is built).

    A comparison with runs missing (not made yet, or still running) is refused, naming them,
    unless ``partial``: its report is then built from the runs there and says it is partial
    (a line at the top of report.md, ``partial`` in results.json)."""
    held = directory_contents(root)
    if held is not None and held[0] not in ("compare", "legacy", "user"):
        raise UTSDError(
            f"{root} holds {describe_contents(held)}, not a comparison: utsd report builds a "
            "comparison's report (utsd compare --out DIR)"
        )
    with directory_lock(root, "comparison", wait=60.0):
        expected, missing = missing_runs(root)
        if missing and not partial:
            raise UTSDError(
                f"{root}: the comparison is incomplete, {describe_missing(expected, missing)}; "
                "finish it (utsd compare --resume, or wait for the one running), or give "
                "--partial for a report of the runs there"
            )
        note = None
        if missing:
            note = {
                "expected_runs": expected,
                "missing_runs": sum(len(v) for v in missing.values()),
                "missing": missing,
            }
        return _build_report(root, reps, note)


def _build_report(root: str, reps: int, partial: dict[str, Any] | None = None) -> dict[str, Any]:
    config: dict[str, Any] = {}
    cfg_path = os.path.join(root, "config.yaml")
    if os.path.isfile(cfg_path):
        config = load_yaml_mapping(cfg_path, "comparison config")
    runs = load_runs(root)
    domain = runs[0]["domain"]
    horizon = int(
        config.get("mdp", {}).get("horizon")
        or max(r.get("horizon", 0) or r["sequence_length"] for r in runs)
    )
    # the bootstrap's seeds derive by the comparison's scheme (none recorded: the legacy one)
    with using_seeding(recorded_seeding(config, cfg_path)):
        stats = _order(aggregate(runs, horizon), config.get("teachers"))
        intervals = rliable_intervals(stats, reps=reps)
    fig_dir = os.path.join(root, "figures")
    paths = {
        "generalization": figures.generalization_bars(
            stats, os.path.join(fig_dir, "generalization.png"), domain, horizon
        ),
        "sequence_length": figures.sequence_length_bars(
            stats, os.path.join(fig_dir, "sequence_length.png"), domain, horizon
        ),
    }
    if any(s["curve_mean"] is not None for s in stats.values()):  # runs with test per step
        paths["adaptation"] = figures.adaptation_curves(
            stats, os.path.join(fig_dir, "adaptation.png"), domain
        )
    paths["aggregate"] = figures.aggregate_intervals(
        intervals, os.path.join(fig_dir, "aggregate.png"), domain
    )
    training = training_summary(root)
    if figures.drawable_trainings(training):  # a figure with no curve would be empty
        paths["training"] = figures.training_curves(
            training, os.path.join(fig_dir, "training.png"), domain
        )
    past = past_competence(runs, list(stats))
    if past:
        paths["past_competence"] = figures.past_competence_bars(
            past, os.path.join(fig_dir, "past_competence.png"), domain, horizon
        )
    family = drawing_family(domain, config)
    if family is not None:
        paths["environments"] = figures.environment_pictures(
            family, validation_thetas(config), os.path.join(fig_dir, "environments.png"), domain
        )
        paths["sequences"] = figures.sequence_pictures(
            stats, family, os.path.join(fig_dir, "sequences.png"), domain
        )
    paired = paired_tables(runs, list(stats))
    reference = paired[0]["reference"]
    stops = validation_stops(runs, list(stats), mdp_epsilon(config, domain))
    results = {
        "domain": domain,
        "horizon": horizon,
        "teachers": stats,
        "rliable": intervals,
        "config": config,
        "machine": runs_machine(root, stats, len(runs)),
        "figures": {k: os.path.relpath(v, root) for k, v in paths.items()},
        "runs": len(runs),
        "training": training,
        "paired": paired[0],
        **({"paired_human": paired[1]} if len(paired) > 1 else {}),
        "per_student": per_student(runs, list(stats), reference),
        **({"past_competence": past} if past else {}),
        **({"validation_stops": stops} if stops else {}),
        **({"partial": partial} if partial else {}),
    }
    write_json_atomic(os.path.join(root, "results.json"), results)
    write_text_atomic(os.path.join(root, "report.md"), render_markdown(results))
    return results


def _spread(stats: dict[str, Any], key: str, digits: int, seeds: int) -> str:
    """Mean ± sd over seeds (one seed has no sd)."""
    mean = f"{stats[key + '_mean']:.{digits}f}"
    return mean if seeds < 2 else f"{mean} ± {stats[key + '_sd']:.{digits}f}"


def _bootstrap(iv: dict[str, float], key: str, seeds: int) -> str:
    """An rliable estimate with its interval; one seed has no spread to resample."""
    if seeds < 2:
        return f"{iv[key]:.3f} (one seed)"
    return f"{iv[key]:.3f} [{iv[key + '_low']:.3f}, {iv[key + '_high']:.3f}]"


def paired_lines(paired: dict[str, Any] | None) -> list[str]:
    """The table of paired differences against the reference teacher."""
    if not paired or not paired.get("against"):
        return []
    ref = paired["reference"]
    lines = [
        "",
        f"Paired differences against {ref} (runs pair by seed and held-out student: per seed "
        f"the mean over students of teacher − {ref}, then the mean over seeds with a 95% "
        "Student-t interval; an interval that spans zero is no difference detected):",
        "",
        f"| teacher − {ref} | sequence length [95% CI] | final test score [95% CI] | seeds |",
        "| --- | --- | --- | --- |",
    ]
    for name, d in paired["against"].items():
        n = (d.get("sequence_length") or {}).get("n", 0)
        lines.append(
            f"| {name} | {format_interval(d.get('sequence_length'), 2)} | "
            f"{format_interval(d.get('final_test_score'), 3)} | {n} |"
        )
    return lines


def _per_seed(training: dict[str, Any]) -> str:
    """Episodes per seed: one number where every training has the same, else each one's."""
    counts = training.get("episodes_per_seed") or []
    return str(counts[0]) if len(set(counts)) == 1 else ", ".join(map(str, counts))


def _training_minutes(training: dict[str, Any]) -> str:
    """A training's cost: wall minutes summed over its trainings, and the process minutes
    beside them where its rows kept process time (wall time grows on a busy machine)."""
    text = f"{training['wall_seconds'] / 60:.1f} min wall"
    if training.get("process_seconds") is not None:
        text += f" ({training['process_seconds'] / 60:.1f} process-min)"
    return text + " summed over trainings"


def render_markdown(results: dict[str, Any]) -> str:
    domain, horizon = results["domain"], results["horizon"]
    paper = paper_numbers(results.get("config") or {})
    lines = [f"# utsd comparison — {domain}", ""]
    partial = results.get("partial")
    if partial:
        lines += [
            f"**Partial report: {describe_missing(partial['expected_runs'], partial['missing'])}; "
            "every number below is over the runs there only.**",
            "",
        ]
    lines += [
        f"{results['runs']} runs; horizon H = {horizon}. Per seed the held-out students are "
        "averaged; ± is the sd over seeds. Sequence length = environments until the student "
        "is competent on every validation env (H if never).",
        "",
        "| teacher | seeds | sequence length | final normalized test score | competent runs "
        "| length of competent runs | IQM [95% CI] | optimality gap [95% CI] | paper's length |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, s in results["teachers"].items():
        iv = results["rliable"][name]
        n = len(s["seeds"])
        competent = s.get("sequence_length_competent_mean")
        lines.append(
            f"| {name} | {n} | {_spread(s, 'sequence_length', 2, n)} | "
            f"{_spread(s, 'final_test', 3, n)} | {s.get('competent_runs', '?')}/{s['runs']} "
            f"({100 * s['competent_fraction']:.0f}%) | "
            f"{'—' if competent is None else f'{competent:.2f}'} | "
            f"{_bootstrap(iv, 'iqm', n)} | {_bootstrap(iv, 'optimality_gap', n)} | "
            f"{paper.get(name, '—')} |"
        )
    lines += paired_lines(results.get("paired"))
    lines += paired_lines(results.get("paired_human"))
    lines += per_student_lines(results.get("per_student"))
    lines += ["", "Typical sequences (the run with the median length):", ""]
    for name, s in results["teachers"].items():
        lines.append(f"- {name}: {s['typical_sequence']}")
    lines += past_competence_lines(results.get("past_competence"), horizon)
    lines += validation_stops_lines(
        results.get("validation_stops"),
        mdp_epsilon(results.get("config") or {}, results.get("domain")),
    )
    lines += ["", "## Figures", ""]
    titles = {
        "generalization": "Generalization after ≤ H environments (Figure 4)",
        "sequence_length": "Sequence length",
        "adaptation": "Adaptation on held-out students (Figure 5)",
        "aggregate": "IQM and optimality gap (Figure 9)",
        "past_competence": "Training past competence (Figure 7's question)",
        "environments": "Environments: human sequence, validation set, test set",
        "sequences": "A typical sequence of each teacher",
        "training": "Teacher training on its training students",
    }
    for key, rel in results["figures"].items():
        lines += [f"### {titles.get(key, key)}", "", f"![{key}]({rel})", ""]
    m = results["machine"]
    lines += [
        "## Configuration and machine",
        "",
        f"- machine: {m['platform']}, {m['cpus']} CPUs, Python {m['python']}, torch {m['torch']}",
        f"- student process time summed over runs (a lockstep batch's shared among its runs): "
        f"{sum(s['wall_seconds'] for s in results['teachers'].values()) / 60:.1f} min",
    ]
    for name, t in results.get("training", {}).items():
        lines.append(
            f"- teacher training, {name}: {len(t['seeds'])} seed(s), {t['episodes']} "
            f"episodes in all ({_per_seed(t)} per seed), {_training_minutes(t)}"
            + (
                f"; on its training students over each training's last "
                f"{t['end']['window']} episodes: sequence length "
                f"{t['end']['sequence_length']:.2f}, competent "
                f"{t['end']['competent']:.0%}, final test "
                f"{t['end']['final_test_score']:.3f}"
                if "end" in t
                else ""
            )
            + (
                f"; {t['simulated_episodes']} of the episodes on simulated students, real "
                f"student-environments consumed per seed (the simulator's data counted in each): "
                f"{', '.join(str(n) for n in t['real_student_environments'])}"
                if "simulated_episodes" in t
                else ""
            )
        )
    lines += ["", "```yaml", yaml.safe_dump(results["config"], sort_keys=False).rstrip(), "```", ""]
    return "\n".join(lines)
