"""``utsd fixed-search``: the best fixed sequence for the training population (``fixed-best``)."""

from __future__ import annotations

import os

import click

from utsd.cli.common import DOMAIN_DEFAULT, DOMAIN_HELP, mdp_options
from utsd.domains import DEFAULT_DOMAIN
from utsd.errors import UTSDError


@click.command("fixed-search")
@click.option("--domain", default=DEFAULT_DOMAIN, help=DOMAIN_HELP)
@click.option(
    "--population",
    default=None,
    help="Population whose train split is searched on: a name in the domain's config folder "
    "or a YAML path [default: default].",
)
@click.option("--seeds", type=int, default=3, help="Students per training member and candidate.")
@click.option("--seed", type=int, default=0, help="Seed of the students.")
@click.option(
    "--validation",
    default="default",
    help="Validation set of the teacher MDP: default, qd, uniform, all, or a file.",
)
@mdp_options(DOMAIN_DEFAULT)
@click.option(
    "--step-cost", type=float, help="Reward cost per environment [default: the domain's, 0.2]."
)
@click.option(
    "--out",
    required=True,
    type=click.Path(dir_okay=False),
    help="JSON file for the settings and every candidate's results, best first.",
)
@click.option("--overwrite", is_flag=True, help="Replace an existing --out file.")
@click.option("--progress/--no-progress", default=True, help="Show a progress bar.")
def fixed_search(
    domain,
    population,
    seeds,
    seed,
    validation,
    budget,
    horizon,
    epsilon,
    eval_episodes,
    step_cost,
    out,
    overwrite,
    progress,
):
    """Find the best fixed sequence for the training population, for the fixed-best teacher.

    Every candidate (increasing runs through the domain's human sequence that end at the target
    task; docs/architecture.md, "fixed-best") teaches --seeds students of every training member
    in lockstep with the batched backend; the best mean teacher-MDP return wins. Freeze it as
    `fixed_best:` in configs/<domain>/family.yaml. Finished members are kept in OUT.partial:
    the same command after an interruption continues from there.
    """
    import dataclasses

    from utsd.domains import make_family
    from utsd.experiments.fixed_search import (
        candidate_sequences,
        evaluate_candidates,
        fitting_candidates,
    )
    from utsd.experiments.train import batchable
    from utsd.runtime import setup_process, write_json_atomic
    from utsd.runtime.seeding import seeding_scheme
    from utsd.students.population import load_population
    from utsd.teacher_mdp import TeacherMDPConfig
    from utsd.validation.store import resolve_validation

    if os.path.exists(out) and not overwrite:
        raise UTSDError(f"{out} exists; give --overwrite to replace it, or another --out")
    setup_process()
    family = make_family(domain)
    pop = batchable(family, load_population(family, "train", population))
    mdp_keys = {
        "budget": budget,
        "horizon": horizon,
        "epsilon": epsilon,
        "eval_episodes": eval_episodes,
        "step_cost": step_cost,
    }
    mdp = TeacherMDPConfig.for_family(family, {k: v for k, v in mdp_keys.items() if v is not None})
    candidates, left_out = fitting_candidates(candidate_sequences(family), mdp.horizon)
    if not candidates:
        raise UTSDError(
            f"every candidate sequence of {family.name} is longer than the horizon "
            f"H = {mdp.horizon}: give a larger --horizon"
        )
    if left_out:
        click.echo(f"left out {left_out} candidate(s) longer than the horizon H = {mdp.horizon}")
    results = evaluate_candidates(
        family,
        pop,
        candidates,
        seeds,
        mdp,
        resolve_validation(family, validation),
        seed=seed,
        progress=progress,
        partial=out + ".partial",
    )
    ranked = sorted(results, key=lambda r: -r.mean_return)
    write_json_atomic(
        out,
        {
            "domain": family.name,
            "population": pop.name,
            "members": [spec.to_string() for spec in pop.members],
            "seeds": seeds,
            "seed": seed,
            "seeding": seeding_scheme(),
            "validation": validation,
            "mdp": dataclasses.asdict(mdp),
            "best": ranked[0].sequence,
            "left_out_longer_than_horizon": left_out,
            "candidates": [dataclasses.asdict(r) for r in ranked],
        },
    )
    click.echo(f"{'return':>7} {'length':>6} {'competent':>9} {'final test':>10}  sequence")
    for r in ranked[:10]:
        final = "-" if r.final_test_mean is None else f"{r.final_test_mean:.3f}"
        click.echo(
            f"{r.mean_return:>7.2f} {r.mean_length:>6.2f} {r.competent_fraction:>9.2f} "
            f"{final:>10}  {r.sequence}"
        )
    if os.path.exists(out + ".partial"):
        os.remove(out + ".partial")
    click.echo(f"best: {ranked[0].sequence}; wrote {out}")
