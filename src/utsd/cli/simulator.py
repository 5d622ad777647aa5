"""``utsd simulator collect | fit | check``: the student simulator from recorded transitions."""

from __future__ import annotations

import json

import click

from utsd.cli import UTSDGroup
from utsd.cli.common import DOMAIN_HELP


@click.group("simulator", cls=UTSDGroup)
def simulator():
    """Student simulator: collect real transitions, fit a model of them, check its fidelity.

    A fitted simulator SIM is a student backend (--student-backend simulator:SIM), and
    `utsd train-teacher --simulator SIM` pretrains a teacher on simulated students."""


@simulator.command("collect")
@click.option("--domain", default=None, help=DOMAIN_HELP)
@click.option("--out", required=True, type=click.Path(file_okay=False), help="Output directory.")
@click.option("--seeds", type=int, default=2, help="Seeds; each teaches every training member.")
@click.option(
    "--teachers",
    default="human,dr,direct,random",
    help="Cheap teachers, comma-separated: human, dr, direct, random (random fixed sequences).",
)
@click.option("--random-sequences", type=int, default=3, help="Sequences of the random teacher.")
@click.option("--seed", type=int, default=0, help="First seed (and the random sequences' seed).")
@click.option("--population", default=None, help="Population name or YAML [default: default].")
@click.option("--workers", type=int, default=1, help="Worker processes.")
@click.option(
    "--student-backend",
    type=click.Choice(["auto", "batched", "sb3"]),
    default="auto",
    help="auto: batched where the spec allows (its runs train in lockstep), else sb3.",
)
@click.option("--resume", is_flag=True, help="Finish an interrupted collection in --out.")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
def collect_cmd(
    domain,
    out,
    seeds,
    teachers,
    random_sequences,
    seed,
    population,
    workers,
    student_backend,
    resume,
    no_progress,
):
    """Record real transitions of cheap teachers on the training population.

    Every run writes its steps' full transitions (steps.jsonl), which `utsd simulator fit`
    reads. Resumable: --resume redoes only the runs without a summary."""
    from utsd.domains import DEFAULT_DOMAIN
    from utsd.simulator.collect import CollectConfig, collect

    config = CollectConfig(
        domain=domain or DEFAULT_DOMAIN,
        teachers=[t.strip() for t in teachers.split(",") if t.strip()],
        random_sequences=random_sequences,
        seeds=seeds,
        seed=seed,
        population=population,
        workers=workers,
        student_backend=student_backend,
    )
    result = collect(config, out, resume=resume, progress=not no_progress)
    click.echo(
        f"collected {result['runs']} runs ({result['student_environments']} real "
        f"student-environments) in {out}"
    )


@simulator.command("fit")
@click.option("--domain", default=None, help=DOMAIN_HELP)
@click.option(
    "--from",
    "sources",
    multiple=True,
    required=True,
    type=click.Path(exists=True),
    help="Record directory (repeatable): runs, comparisons, trainings, collections, sessions.",
)
@click.option("--out", required=True, type=click.Path(file_okay=False), help="The simulator SIM.")
@click.option(
    "--head",
    type=click.Choice(["logit-normal", "beta"]),
    default="logit-normal",
    help="The score distribution of each output.",
)
@click.option(
    "--members", type=int, default=5, help="Ensemble members (one per simulated student)."
)
@click.option(
    "--residual/--absolute",
    default=False,
    help="logit-normal head: learn the change of each validation logit, or the score itself.",
)
@click.option("--hidden", default="128x128", help="Hidden layer sizes of each member.")
@click.option("--epochs", type=int, default=300, help="Most training epochs (early stopping).")
@click.option("--seed", type=int, default=0, help="Seed of the fit.")
@click.option(
    "--allow-heldout",
    is_flag=True,
    help="Fit on held-out or stress students too (leaks the evaluation).",
)
@click.option("--overwrite", is_flag=True, help="Replace the simulator in --out.")
def fit_cmd(
    domain, sources, out, head, members, residual, hidden, epochs, seed, allow_heldout, overwrite
):
    """Fit a student simulator on recorded transitions (training-population students only)."""
    from utsd.domains import DEFAULT_DOMAIN, make_family
    from utsd.errors import UTSDError
    from utsd.runtime.rundir import finish_run_dir, prepare_run_dir
    from utsd.simulator.fit import fit_simulator
    from utsd.simulator.model import ModelConfig

    try:
        sizes = tuple(int(h) for h in hidden.lower().split("x"))
    except ValueError:
        raise UTSDError(f"--hidden {hidden!r}: give sizes like 128x128") from None
    config = ModelConfig(head=head, members=members, hidden=sizes, epochs=epochs, residual=residual)
    family = make_family(domain or DEFAULT_DOMAIN)
    sim = fit_simulator(
        family, list(sources), config=config, seed=seed, allow_heldout=allow_heldout
    )
    prepare_run_dir(out, overwrite, kind="simulator")
    sim.save(out)
    finish_run_dir(out, "simulator")
    prov, fit = sim.info["provenance"], sim.info["fit"]
    click.echo(
        f"fitted on {prov['transitions']} transitions of {prov['sequences']} sequences "
        f"(hold-out NLL {fit['holdout_nll']:.3f} after {fit['epochs']} epochs); wrote {out}"
    )


@simulator.command("check")
@click.argument("sim", type=click.Path(exists=True, file_okay=False))
@click.option(
    "--against",
    multiple=True,
    required=True,
    type=click.Path(exists=True),
    help="Record directory of real sequences the simulator did not see (repeatable).",
)
@click.option(
    "--out",
    default=None,
    type=click.Path(file_okay=False),
    help="Where the report goes [default: SIM/check].",
)
@click.option("--rollouts", type=int, default=20, help="Simulated students per real sequence.")
@click.option(
    "--per-spec",
    type=int,
    default=5,
    help="Simulated runs per real run for the teachers' distributions.",
)
@click.option("--seed", type=int, default=0, help="Seed of the simulated students.")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
def check_cmd(sim, against, out, rollouts, per_spec, seed, as_json):
    """Report a simulator's fidelity on real sequences left out of its fit."""
    from utsd.simulator.check import check_simulator, format_report

    report = check_simulator(
        sim, list(against), out, rollouts=rollouts, per_spec=per_spec, seed=seed
    )
    click.echo(json.dumps(report, indent=2) if as_json else format_report(report))
