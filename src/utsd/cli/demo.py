"""``utsd demo``: train a small meta-teacher and compare it with the human sequence and DR."""

from __future__ import annotations

import os

import click

from utsd.cli.compare import _table, apply_executor, executor_options
from utsd.domains import DEFAULT_DOMAIN, make_family
from utsd.experiments.compare import CompareConfig, run_comparison
from utsd.students import parse_spec

DEMO_CONFIG = "demo.yaml"


def demo_config(domain: str, train_episodes: int | None, seeds: int | None) -> CompareConfig:
    """The domain's demo comparison (``configs/<domain>/demo.yaml``), with the episodes and
    seeds given."""
    family = make_family(domain)
    config = CompareConfig.from_yaml(str(family.defaults().config_file(DEMO_CONFIG)))
    if train_episodes is not None:
        config.train = {**config.train, "episodes": train_episodes}
    if seeds is not None:
        config.seeds = seeds
    return config


def verdict(results: dict) -> str:
    """One honest sentence on whether the meta-teacher shortened the sequence."""
    t = results["teachers"]
    meta, human = t["meta"], t["human"]
    shorter = meta["sequence_length_mean"] < human["sequence_length_mean"] - 0.5
    as_good = meta["final_test_mean"] >= human["final_test_mean"] - 0.02
    if shorter and as_good:
        return (
            f"The meta-teacher designed shorter sequences ({meta['sequence_length_mean']:.1f} "
            f"vs {human['sequence_length_mean']:.1f} environments) with test score "
            f"{meta['final_test_mean']:.3f} vs {human['final_test_mean']:.3f}."
        )
    if shorter:
        return (
            f"The meta-teacher's sequences are shorter ({meta['sequence_length_mean']:.1f} vs "
            f"{human['sequence_length_mean']:.1f}) but generalize worse "
            f"({meta['final_test_mean']:.3f} vs {human['final_test_mean']:.3f}): with this "
            "small training budget it has not learned a good policy yet."
        )
    return (
        f"With this small training budget the meta-teacher did not shorten the sequence "
        f"({meta['sequence_length_mean']:.1f} vs {human['sequence_length_mean']:.1f} "
        f"environments; test score {meta['final_test_mean']:.3f} vs "
        f"{human['final_test_mean']:.3f}). Train longer with `utsd train-teacher`."
    )


@click.command("demo")
@click.option(
    "--domain",
    default=DEFAULT_DOMAIN,
    show_default=True,
    help="Domain whose demo to run (its config folder's demo.yaml).",
)
@click.option(
    "--out",
    default="runs/demo",
    show_default=True,
    type=click.Path(file_okay=False),
    help="Directory for the demo's runs, report and figures.",
)
@click.option(
    "--train-episodes",
    type=int,
    help="Teacher episodes (one student's whole sequence each) to train the "
    "meta-teacher [default: the demo config's].",
)
@click.option("--seeds", type=int, help="Independent seeds [default: the demo config's, 1].")
@click.option(
    "--workers",
    type=int,
    help="Worker processes for the runs; training uses one [default: one per core].",
)
@executor_options
@click.option("--resume", is_flag=True, help="Continue an interrupted demo in --out.")
@click.option("--overwrite", is_flag=True, help="Replace an earlier demo in --out.")
def demo(domain, out, train_episodes, seeds, workers, executor, address, resume, overwrite):
    """Train a small meta-teacher and compare it with the human sequence and DR."""
    config = demo_config(domain, train_episodes, seeds)
    apply_executor(config, executor, address)
    students = (
        ", ".join(parse_spec(s).label if not isinstance(s, str) else s for s in config.students)
        if isinstance(config.students, list)
        else config.students
    )
    click.echo(
        f"Training a meta-teacher for {config.train.get('episodes')} teacher episodes on "
        f"the training students of {config.domain}, then letting "
        f"{', '.join(config.teachers)} teach held-out students ({students})."
    )
    results = run_comparison(config, out, workers=workers, resume=resume, overwrite=overwrite)
    _table(results)
    for name, stats in results["teachers"].items():
        click.echo(f"  typical {name} sequence: {stats['typical_sequence']}")
    click.echo(verdict(results))
    click.echo(f"figure: {os.path.join(out, results['figures']['adaptation'])}")
    click.echo(f"report: {os.path.join(out, 'report.md')}")
