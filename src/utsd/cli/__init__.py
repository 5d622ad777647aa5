"""The ``utsd`` command line. Each command lives in its own module of this package."""

from __future__ import annotations

import sys

import click

from utsd.errors import UTSDError


class UTSDGroup(click.Group):
    """A click group that turns :class:`UTSDError` into a one-line error and exit code 2."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except UTSDError as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(2)
        except KeyboardInterrupt:
            click.echo("interrupted; finished files are kept", err=True)
            sys.exit(130)


@click.group(cls=UTSDGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="utsd")
def main() -> None:
    """utsd — design short, efficient training sequences for RL students."""


from utsd.cli import compare as _compare  # noqa: E402
from utsd.cli import demo as _demo  # noqa: E402
from utsd.cli import run as _run  # noqa: E402
from utsd.cli import train_teacher as _train_teacher  # noqa: E402
from utsd.cli import transfer as _transfer  # noqa: E402
from utsd.cli import validation_set as _validation_set  # noqa: E402

main.add_command(_run.run)
main.add_command(_train_teacher.train_teacher_cmd)
main.add_command(_train_teacher.compact_cmd)
main.add_command(_transfer.transfer)
main.add_command(_compare.compare)
main.add_command(_compare.report)
main.add_command(_validation_set.validation_set)
main.add_command(_demo.demo)

__all__ = ["main"]
