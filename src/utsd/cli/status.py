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
@click.option(
    "--verify",
    is_flag=True,
    help="Instead: check the record in DIRECTORY (or each record right under it, e.g. "
    "results/) against its MANIFEST.sha256; one line per file that differs, exit 1 if any.",
)
@click.option(
    "--write-manifest",
    is_flag=True,
    help="Instead: write DIRECTORY's MANIFEST.sha256 (the SHA-256 of every file in it) for "
    "--verify to check later; a run that has not finished is refused.",
)
def status(directory, workers, as_json, verify, write_manifest):
    """Show what the comparison in DIRECTORY has finished and what is left.

    Per learning teacher, which trainings are done and where each unfinished one resumes; per
    teacher, the held-out runs done; and the time left, estimated from the comparison's own
    timings. Reads files only; `utsd compare ... --resume` continues the comparison.

    With --verify, whether a record is byte for byte what its MANIFEST.sha256 lists; with
    --write-manifest, that list is (re)written."""
    from utsd.errors import UTSDError
    from utsd.experiments.status import comparison_status, format_status

    if verify and write_manifest:
        raise UTSDError("--verify and --write-manifest: give one of the two")
    if write_manifest:
        from utsd.runtime.checksums import record_files, write_checksums

        path = write_checksums(directory)
        click.echo(f"wrote {path} ({len(record_files(directory))} files)")
        return
    if verify:
        verify_records(directory)
        return
    if workers < 1:
        raise UTSDError(f"--workers {workers} must be a positive number of worker processes")
    result = comparison_status(directory)
    click.echo(json.dumps(result, indent=2) if as_json else format_status(result, workers))


def verify_records(directory: str) -> None:
    """``utsd status --verify``: one line per file that disagrees with its record's
    ``MANIFEST.sha256``, a line per record that agrees, and exit status 1 if any disagree."""
    import os
    import sys

    from utsd.runtime.checksums import CHECKSUM_FILE, records_under, verify_checksums

    bad = 0
    for record in records_under(directory):
        problems = verify_checksums(record)
        for line in problems:
            click.echo(os.path.join(str(record), line))
        if problems:
            bad += 1
        else:
            files = sum(1 for _ in open(record / CHECKSUM_FILE, encoding="utf-8"))
            click.echo(f"{record}: {files} files match {CHECKSUM_FILE}")
    if bad:
        click.echo(f"{bad} record(s) differ from their {CHECKSUM_FILE}", err=True)
        sys.exit(1)
