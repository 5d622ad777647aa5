"""``utsd demo``: train a small meta-teacher and compare it with the human sequence and DR."""

from __future__ import annotations

import os

import click

from utsd.cli.compare import _table
from utsd.experiments.compare import CompareConfig, run_comparison

#: Held-out students of the demo: an algorithm the meta-teacher never trained with, and a
#: network size it never saw.
DEMO_STUDENTS = [{"algo": "a2c"}, {"algo": "ppo", "net": [128, 128]}]


def demo_config(train_episodes: int, seeds: int) -> CompareConfig:
    return CompareConfig(
        domain="bitflip", teachers=["human", "dr", "meta"], students=list(DEMO_STUDENTS),
        seeds=seeds, mdp={"budget": 5000, "horizon": 12, "epsilon": 0.05, "eval_episodes": 100},
        validation="all",
        # The meta-teacher trains on the training population's PPO students
        # (configs/populations/bitflip_ppo.yaml; DQN students train ~3x slower), taught 16 at
        # a time in lockstep by the population-batched backend (docs/results.md, "Performance").
        population="bitflip_ppo",
        # One training process: with a budget this small (64 episodes then), four rounds of one
        # 16-student batch learned better here than splitting each round between two workers
        # (docs/results.md, "utsd demo").
        train={"episodes": train_episodes, "checkpoint_every": 16, "student_backend": "batched",
               "batch_students": 16, "workers": 1})


def verdict(results: dict) -> str:
    """One honest sentence on whether the meta-teacher shortened the sequence."""
    t = results["teachers"]
    meta, human = t["meta"], t["human"]
    shorter = meta["sequence_length_mean"] < human["sequence_length_mean"] - 0.5
    as_good = meta["final_test_mean"] >= human["final_test_mean"] - 0.02
    if shorter and as_good:
        return (f"The meta-teacher designed shorter sequences ({meta['sequence_length_mean']:.1f} "
                f"vs {human['sequence_length_mean']:.1f} environments) with test score "
                f"{meta['final_test_mean']:.3f} vs {human['final_test_mean']:.3f}.")
    if shorter:
        return (f"The meta-teacher's sequences are shorter ({meta['sequence_length_mean']:.1f} vs "
                f"{human['sequence_length_mean']:.1f}) but generalize worse "
                f"({meta['final_test_mean']:.3f} vs {human['final_test_mean']:.3f}): with this "
                "small training budget it has not learned a good policy yet.")
    return (f"With this small training budget the meta-teacher did not shorten the sequence "
            f"({meta['sequence_length_mean']:.1f} vs {human['sequence_length_mean']:.1f} "
            f"environments; test score {meta['final_test_mean']:.3f} vs "
            f"{human['final_test_mean']:.3f}). Train longer with `utsd train-teacher`.")


@click.command("demo")
@click.option("--out", default="runs/demo", show_default=True, type=click.Path(file_okay=False),
              help="Directory for the demo's runs, report and figures.")
@click.option("--train-episodes", default=96, show_default=True, type=int,
              help="Teacher episodes (one student's whole sequence each) to train the meta-teacher.")
@click.option("--seeds", default=1, show_default=True, type=int, help="Independent seeds.")
@click.option("--workers", type=int,
              help="Worker processes for the runs (default: one per core); training uses one.")
@click.option("--resume", is_flag=True, help="Continue an interrupted demo in --out.")
@click.option("--overwrite", is_flag=True, help="Replace an earlier demo in --out.")
def demo(out, train_episodes, seeds, workers, resume, overwrite):
    """Train a small meta-teacher on Bit-Flipping and compare it with human and DR."""
    config = demo_config(train_episodes, seeds)
    click.echo(f"Training a meta-teacher for {train_episodes} teacher episodes on the training "
               "students, then letting it, the human sequence 1..12 and Domain Randomization "
               f"teach {len(DEMO_STUDENTS)} held-out students (a2c, ppo 128x128).")
    results = run_comparison(config, out, workers=workers, resume=resume, overwrite=overwrite)
    _table(results)
    for name, stats in results["teachers"].items():
        click.echo(f"  typical {name} sequence: {stats['typical_sequence']}")
    click.echo(verdict(results))
    click.echo(f"figure: {os.path.join(out, results['figures']['adaptation'])}")
    click.echo(f"report: {os.path.join(out, 'report.md')}")
