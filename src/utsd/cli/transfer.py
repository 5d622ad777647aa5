"""``utsd transfer``: adaptation curves of a teacher on unseen (held-out) students."""

from __future__ import annotations

import click

from utsd.cli.common import (
    DOMAIN_DEFAULT,
    DOMAIN_HELP,
    mdp_options,
    teacher_option_flag,
    teacher_options_from,
)
from utsd.cli.compare import apply_executor, executor_options
from utsd.domains import DEFAULT_DOMAIN
from utsd.experiments.transfer import TransferConfig, run_transfer


@click.command("transfer")
@click.option("--domain", default=DEFAULT_DOMAIN, show_default=True, help=DOMAIN_HELP)
@click.option(
    "--teacher-checkpoint",
    type=click.Path(),
    help="A trained teacher: a train-teacher directory or a checkpoint directory "
    "[default: none: give --teacher].",
)
@click.option(
    "--teacher",
    default=None,
    help="Teacher name; for baselines without a checkpoint (human, dr) "
    "[default: the checkpoint's teacher].",
)
@click.option(
    "--students",
    default="heldout",
    show_default=True,
    help="Population split to transfer to: heldout, stress or train.",
)
@click.option(
    "--population",
    default=None,
    help="Population: a name in the domain's config folder "
    "(configs/<domain>/populations/NAME.yaml) or a YAML path [default: default].",
)
@click.option("--seeds", type=int, default=5, show_default=True, help="Runs per student.")
@click.option("--seed", type=int, default=0, show_default=True, help="Base seed.")
@mdp_options(DOMAIN_DEFAULT, epsilon=False)
@click.option("--workers", type=int, default=None, help="Worker processes [default: one per core].")
@executor_options
@teacher_option_flag
@click.option(
    "--out",
    required=True,
    type=click.Path(file_okay=False),
    help="Output directory for results.json and curves.csv.",
)
@click.option("--overwrite", is_flag=True, help="Replace earlier results in --out.")
@click.option("--progress/--no-progress", default=True, help="Show a progress bar.")
def transfer(
    domain,
    teacher_checkpoint,
    teacher,
    students,
    population,
    seeds,
    seed,
    budget,
    horizon,
    eval_episodes,
    workers,
    executor,
    address,
    teacher_option_items,
    out,
    overwrite,
    progress,
):
    """Let a teacher design sequences for unseen students; write adaptation curves to OUT."""
    mdp = {
        k: v
        for k, v in (("budget", budget), ("horizon", horizon), ("eval_episodes", eval_episodes))
        if v is not None
    }
    config = TransferConfig(
        domain=domain,
        teacher=teacher,
        teacher_checkpoint=teacher_checkpoint,
        population=population,
        students=students,
        seeds=seeds,
        seed=seed,
        mdp=mdp,
        workers=workers,
        teacher_options=teacher_options_from(teacher_option_items),
    )
    apply_executor(config, executor, address)
    results = run_transfer(config, out, overwrite=overwrite, progress=progress)
    click.echo(f"{'student':<28} {'length':>12} {'final test':>12} {'competent':>9}")
    for label, agg in results["per_student"].items():
        click.echo(
            f"{label:<28} {agg['sequence_length']['mean']:>6.2f} ± "
            f"{agg['sequence_length']['sd']:<4.2f} {agg['final_test_score']['mean']:>6.3f} ± "
            f"{agg['final_test_score']['sd']:<4.3f} {agg['competent_fraction']:>9.2f}"
        )
    o = results["overall"]
    click.echo(
        f"overall: sequence length {o['sequence_length']['mean']:.2f} ± "
        f"{o['sequence_length']['sd']:.2f}, final test score "
        f"{o['final_test_score']['mean']:.3f} ± {o['final_test_score']['sd']:.3f} "
        f"({o['runs']} runs, {results['wall_seconds']:.0f} s)"
    )
    click.echo(f"wrote {out}/results.json and {out}/curves.csv")
