"""``utsd status``: where a comparison stands and what is left of it."""

from __future__ import annotations

import json

import click


@click.command("status")
@click.argument("directory", type=click.Path(file_okay=False))
@click.option(
    "--workers",
    type=int,
    default=2,
    show_default=True,
    help="Worker processes the estimate of the wall time left divides by.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the status as JSON.")
def status(directory, workers, as_json):
    """Show what the comparison in DIRECTORY has finished and what is left.

    Per learning teacher, which trainings are done and where each unfinished one resumes; per
    teacher, the held-out runs done; and the time left, estimated from the comparison's own
    timings. Reads files only; `utsd compare ... --resume` continues the comparison."""
    from utsd.errors import UTSDError
    from utsd.experiments.status import comparison_status, format_status

    if workers < 1:
        raise UTSDError(f"--workers {workers} must be a positive number of worker processes")
    result = comparison_status(directory)
    click.echo(json.dumps(result, indent=2) if as_json else format_status(result, workers))
