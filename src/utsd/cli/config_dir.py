"""``--config-dir DIR`` on every command: a user's own config folder, named explicitly.

The calibrated configs ship with utsd (package data); a folder of the user's replaces a
domain's only when it is named, with this flag or ``$UTSD_CONFIG_DIR``
(:mod:`utsd.domains.defaults`). The flag sets the variable, so the worker processes a command
starts read the same folder.
"""

from __future__ import annotations

import os

import click

from utsd.domains.defaults import CONFIG_DIR_ENV

CONFIG_DIR_HELP = (
    "Your own config folder, laid out like utsd's configs/ (DIR/<domain>/family.yaml, "
    "populations/, experiment configs): a domain it holds is read from there instead of the "
    f"calibrated configs shipped with utsd [default: ${CONFIG_DIR_ENV}, else the shipped "
    "configs; never the working directory's]."
)


def _set_config_dir(ctx: click.Context, param: click.Parameter, value: str | None) -> None:
    if value is not None:
        os.environ[CONFIG_DIR_ENV] = os.path.abspath(value)


def add_config_dir(cmd: click.Command) -> click.Command:
    """Give ``cmd`` the ``--config-dir`` option (once; eager, so it is set before any other
    option's callback reads a domain's settings)."""
    if any(p.name == "config_dir" for p in cmd.params):
        return cmd
    cmd.params.append(
        click.Option(
            ["--config-dir"],
            type=click.Path(exists=True, file_okay=False),
            expose_value=False,
            is_eager=True,
            callback=_set_config_dir,
            help=CONFIG_DIR_HELP,
        )
    )
    return cmd
