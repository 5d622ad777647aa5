"""Helpers shared by the CLI commands."""

from __future__ import annotations

from typing import Any

import click

from utsd.errors import UTSDError
from utsd.experiments.run import RunConfig


def apply_overrides(config: RunConfig, **flags: Any) -> None:
    """Copy the flags the user gave (not None) into the run config; reject negative budgets."""
    for key in ("domain", "teacher", "student", "seed"):
        if flags.get(key) is not None:
            setattr(config, key, flags[key])
    for key in ("budget", "horizon", "epsilon", "eval_episodes"):
        val = flags.get(key)
        if val is None:
            continue
        if val < 0:
            raise UTSDError(f"--{key.replace('_', '-')}={val} must not be negative")
        config.mdp[key] = val


def print_sequence_table(summary: dict[str, Any]) -> None:
    """Print step, θ, mean validation score and test score of a run."""
    click.echo(f"{'step':>4}  {'theta':>10}  {'validation':>10}  {'test':>6}")
    init_test = summary.get("initial_test_score")
    click.echo(f"{0:>4}  {'-':>10}  {summary['initial_validation_score']:>10.3f}  "
               f"{(init_test if init_test is not None else float('nan')):>6.3f}")
    for i, theta in enumerate(summary["sequence"]):
        test = summary["test_scores"][i]
        click.echo(f"{i + 1:>4}  {str(theta):>10}  {summary['validation_scores'][i]:>10.3f}  "
                   f"{(test if test is not None else float('nan')):>6.3f}")
