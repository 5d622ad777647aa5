"""``utsd compare`` and ``utsd report``."""

from __future__ import annotations

import os

import click

from utsd.cli.common import (
    TEACHER_NAMES,
    config_default,
    mdp_options,
    per_teacher_options_from,
    tensorboard_flag,
)
from utsd.domains import DEFAULT_DOMAIN
from utsd.errors import UTSDError
from utsd.experiments.compare import CompareConfig, run_comparison
from utsd.students.population import SPLITS


def executor_options(f):
    """``--executor`` and ``--address``: where a command's jobs run (process pool or Ray)."""
    f = click.option(
        "--address",
        default=None,
        help="Ray cluster to join with --executor ray: auto (the cluster started on this node "
        "with `ray start`) or HOST:PORT [default: start a local Ray with this machine's cores].",
    )(f)
    return click.option(
        "--executor",
        default=None,
        metavar="process|ray",
        help="Where jobs run: process (local worker processes) or ray (Ray tasks on a local "
        'Ray or a cluster; pip install -e ".[ray]") [default: process].',
    )(f)


def apply_executor(config, executor: str | None, address: str | None) -> None:
    """Set ``config.executor``/``config.address`` from the flags given and check them."""
    from utsd.runtime.executor import check_executor

    if executor is not None:
        config.executor = executor
    if address is not None:
        config.address = address
    check_executor(config.executor, config.address)


def _table(results: dict) -> None:
    click.echo(f"{'teacher':<12} {'seeds':>5} {'length':>13} {'final test':>14} {'IQM':>6}")
    for name, s in results["teachers"].items():
        click.echo(
            f"{name:<12} {len(s['seeds']):>5} {s['sequence_length_mean']:>6.2f} ± "
            f"{s['sequence_length_sd']:<4.2f} {s['final_test_mean']:>7.3f} ± "
            f"{s['final_test_sd']:<5.3f} {results['rliable'][name]['iqm']:>6.3f}"
        )


@click.command("compare")
@click.option(
    "--config",
    "config_path",
    type=click.Path(dir_okay=False),
    help="YAML comparison config (e.g. configs/<domain>/compare.yaml); flags override "
    "[default: none: the defaults below].",
)
@click.option("--domain", help=f"Environment family {config_default(DEFAULT_DOMAIN)}.")
@click.option(
    "--teachers", help=f"Comma-separated teachers {config_default('all: ' + TEACHER_NAMES)}."
)
@click.option(
    "--only",
    metavar="TEACHERS",
    help="Comma-separated teachers of the comparison to train and run this time; the others "
    "keep their place in its config for a later --resume, and the report waits until every "
    "teacher's runs exist. TEACHER@K trains only seed K of a learning teacher (its runs wait "
    "for a later call), e.g. meta@4 [default: all its teachers].",
)
@click.option(
    "--students",
    help="Held-out students: a population split (heldout, stress, train) or specs separated by "
    "';' "
    f"{config_default('heldout')}.",
)
@click.option(
    "--population",
    help="Population file (name or YAML) for training and held-out students "
    f"{config_default('default')}.",
)
@click.option(
    "--validation",
    help=f"Validation set: default, qd, uniform, all, or a file {config_default('default')}.",
)
@click.option("--seeds", type=int, help=f"Independent seeds per teacher {config_default('5')}.")
@mdp_options(epsilon=False)
@click.option(
    "--train-episodes",
    type=int,
    help=f"Teacher-training episodes for learning teachers {config_default('320')}.",
)
@click.option("--workers", type=int, help="Parallel worker processes [default: one per core].")
@click.option(
    "--student-backend",
    type=click.Choice(["sb3", "batched", "auto"]),
    help="Backend of the held-out runs: sb3, batched (utsd's own PPO and DQN), or auto "
    f"(batched where it trains the spec, else sb3) {config_default('sb3')}.",
)
@click.option(
    "--lockstep-runs",
    type=int,
    metavar="N",
    help="Teach up to N seeds of one teacher and held-out student side by side in one batched "
    f"population (batched-backend runs; 0 = one run per job) {config_default('0')}.",
)
@executor_options
@click.option(
    "--teacher-checkpoint",
    "teacher_checkpoints",
    multiple=True,
    metavar="NAME=DIR",
    help="Use an already trained learning teacher instead of training it "
    "(repeatable): meta=runs/meta-s0 serves every seed; {seed} in the path gives "
    "each seed its own, e.g. meta=runs/meta-s{seed} [default: train each].",
)
@click.option(
    "--teacher-option",
    "teacher_option_items",
    multiple=True,
    metavar="NAME.KEY=VALUE",
    help="Option of one teacher (repeatable; VALUE as YAML), e.g. meta.eval_latent=mean "
    "[default: the config's, else the teacher's own].",
)
@click.option(
    "--teacher-step-cost",
    "teacher_step_costs",
    multiple=True,
    metavar="NAME=C",
    help="Reward step cost of one teacher's runs and training (repeatable), e.g. "
    "meta=0.2; the protocol stays the same for every teacher [default: the domain's].",
)
@click.option(
    "--out", required=True, type=click.Path(file_okay=False), help="Comparison directory."
)
@click.option("--resume", is_flag=True, help="Skip finished runs in --out and continue.")
@click.option("--overwrite", is_flag=True, help="Replace an earlier comparison in --out.")
@tensorboard_flag("each training's tensorboard/ under OUT/train/", auto=False)
@click.option("--progress/--no-progress", default=True, help="Show progress bars.")
def compare(
    config_path,
    domain,
    teachers,
    only,
    students,
    population,
    validation,
    seeds,
    budget,
    horizon,
    eval_episodes,
    train_episodes,
    workers,
    student_backend,
    lockstep_runs,
    executor,
    address,
    teacher_checkpoints,
    teacher_option_items,
    teacher_step_costs,
    out,
    resume,
    overwrite,
    tensorboard,
    progress,
):
    """Run every teacher on the same held-out students and seeds; write results and a report."""
    config = CompareConfig.from_yaml(config_path) if config_path else CompareConfig()
    if domain:
        config.domain = domain
    if teachers:
        config.teachers = [t.strip() for t in teachers.split(",") if t.strip()]
    if students:
        config.students = (
            students.strip()
            if students.strip() in SPLITS
            else [s.strip() for s in students.split(";") if s.strip()]
        )
    if population:
        config.population = population
    if validation:
        config.validation = validation
    if seeds is not None:
        config.seeds = seeds
    for key, val in (("budget", budget), ("horizon", horizon), ("eval_episodes", eval_episodes)):
        if val is not None:
            if val < 0:
                raise UTSDError(f"--{key.replace('_', '-')}={val} must not be negative")
            config.mdp[key] = val
    if train_episodes is not None:
        if train_episodes < 1:
            raise UTSDError(f"--train-episodes={train_episodes} must be positive")
        config.train["episodes"] = train_episodes
    for item in teacher_checkpoints:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise UTSDError(f"--teacher-checkpoint {item!r}: write NAME=DIR, e.g. meta=runs/meta")
        config.teacher_checkpoints[name.strip()] = path.strip()
    for name, options in per_teacher_options_from(teacher_option_items).items():
        config.teacher_options.setdefault(name, {}).update(options)
    for item in teacher_step_costs:
        name, sep, cost = item.partition("=")
        try:
            config.teacher_mdp.setdefault(name.strip(), {})["step_cost"] = float(cost)
        except ValueError:
            raise UTSDError(f"--teacher-step-cost {item!r}: write NAME=C, e.g. meta=0.2") from None
        if not sep:
            raise UTSDError(f"--teacher-step-cost {item!r}: write NAME=C, e.g. meta=0.2")
    if workers is not None:
        config.train.setdefault("workers", workers)
    if student_backend is not None:
        config.student_backend = student_backend
    if lockstep_runs is not None:
        config.lockstep_runs = lockstep_runs
    apply_executor(config, executor, address)
    results = run_comparison(
        config,
        out,
        workers=workers,
        resume=resume,
        overwrite=overwrite,
        progress=progress,
        tensorboard=tensorboard,
        only=[t.strip() for t in only.split(",") if t.strip()] if only else None,
    )
    if results is None:
        click.echo(
            f"done for {only or ','.join(config.teachers)} in {out}; other teachers' runs are "
            "left: resume without --only "
            "to finish them and build the report (utsd status shows what is left)"
        )
        return
    _table(results)
    click.echo(
        f"wrote {os.path.join(out, 'results.json')}, {os.path.join(out, 'report.md')} "
        f"and {os.path.join(out, 'figures')}/"
    )


@click.command("report")
@click.argument("directory", type=click.Path(exists=True, file_okay=False))
@click.option(
    "--reps",
    type=int,
    default=2000,
    show_default=True,
    help="Bootstrap resamples for the rliable confidence intervals.",
)
@click.option(
    "--partial",
    is_flag=True,
    help="Report a comparison with runs missing (not made yet, or still running) from the "
    "runs there; the report says it is partial [default: refuse, naming the runs missing].",
)
def report(directory, reps, partial):
    """Rebuild results.json, report.md and figures/ from the run directories in DIRECTORY."""
    from utsd.report.build import build_report, describe_missing

    if reps < 1:
        raise UTSDError(f"--reps {reps} must be a positive number of bootstrap resamples")
    results = build_report(directory, reps=reps, partial=partial)
    _table(results)
    if results.get("partial"):
        note = results["partial"]
        click.echo(f"partial report: {describe_missing(note['expected_runs'], note['missing'])}")
    click.echo(f"wrote {os.path.join(directory, 'report.md')}")
