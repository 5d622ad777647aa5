"""The ``utsd`` command line. Each command lives in its own module of this package."""

from __future__ import annotations

import sys

from utsd.cli._signals import command_signals, guard_startup

guard_startup()  # before the imports that take seconds

import click  # noqa: E402

from utsd import __version__  # noqa: E402
from utsd.errors import UTSDError  # noqa: E402


class UTSDGroup(click.Group):
    """A click group that turns every failure into one line on stderr and a non-zero exit.

    A :class:`UTSDError` (bad input) prints its message and exits 2; an interruption exits 130;
    anything unexpected — a bug, or an error of a library below — prints one line naming the
    exception and where its full traceback was written (``error.log`` in the command's
    ``--out`` directory when it exists, else a file in the system's temporary directory), and
    exits 1.
    """

    def add_command(self, cmd: click.Command, name: str | None = None) -> None:
        """Register ``cmd`` with ``--config-dir`` and every option's default shown in its
        ``--help``."""
        from utsd.cli.config_dir import add_config_dir

        add_config_dir(cmd)
        for param in cmd.params:
            if isinstance(param, click.Option):
                if "[default:" in (param.help or ""):
                    param.show_default = False  # the help already says where it comes from
                elif param.show_default is None:
                    param.show_default = True
        super().add_command(cmd, name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The command list with each command's whole summary (its help's first paragraph),
        wrapped rather than cut off."""
        rows = []
        for name in self.list_commands(ctx):
            cmd = self.get_command(ctx, name)
            if cmd is not None and not cmd.hidden:
                summary = cmd.short_help or (cmd.help or "").split("\n\n")[0]
                rows.append((name, " ".join(summary.split())))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)

    def main(self, args=None, *rest, **kwargs):
        self._argv = list(sys.argv[1:] if args is None else args)
        with command_signals():  # Ctrl-C: one line, never a traceback
            return super().main(args, *rest, **kwargs)

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except UTSDError as exc:
            click.echo(f"error: {' '.join(str(exc).split())}", err=True)
            sys.exit(2)
        except KeyboardInterrupt:
            click.echo("interrupted; finished files are kept", err=True)
            sys.exit(130)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException):
            raise
        except Exception as exc:  # the last guard: never a traceback on the terminal
            log = write_traceback(exc, out_dir_of(getattr(self, "_argv", sys.argv[1:])))
            what = str(exc).splitlines()[0] if str(exc) else ""
            click.echo(
                f"error: unexpected {type(exc).__name__}{': ' + what if what else ''} "
                f"(full traceback in {log})",
                err=True,
            )
            sys.exit(1)


def out_dir_of(args: list[str]) -> str | None:
    """The ``--out`` directory of a command line, if it names an existing directory."""
    import os

    for i, arg in enumerate(args):
        value = args[i + 1] if arg == "--out" and i + 1 < len(args) else None
        if arg.startswith("--out="):
            value = arg.split("=", 1)[1]
        if value and os.path.isdir(value):
            return value
    return None


def write_traceback(exc: BaseException, out_dir: str | None) -> str:
    """Write ``exc``'s traceback to ``out_dir/error.log`` where ``out_dir`` is a directory
    utsd made (its manifest; a user's own folder never gets a file, nor loses one of that
    name), else to a temporary file; its path."""
    import os
    import tempfile
    import traceback

    from utsd.runtime.rundir import read_manifest

    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    try:
        if (
            out_dir is not None
            and read_manifest(out_dir) is not None
            and os.access(out_dir, os.W_OK)
        ):
            path = os.path.join(out_dir, "error.log")
            with open(path, "w") as fh:
                fh.write(text)
            return path
    except OSError:
        pass
    fd, path = tempfile.mkstemp(prefix="utsd-error-", suffix=".log")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    return path


@click.group(
    cls=UTSDGroup,
    context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100},
)
@click.version_option(__version__, prog_name="utsd")
def main() -> None:
    """utsd — design short, efficient training sequences for RL students."""


from utsd.cli import compare as _compare  # noqa: E402
from utsd.cli import demo as _demo  # noqa: E402
from utsd.cli import design as _design  # noqa: E402
from utsd.cli import fixed_search as _fixed_search  # noqa: E402
from utsd.cli import run as _run  # noqa: E402
from utsd.cli import simulator as _simulator  # noqa: E402
from utsd.cli import status as _status  # noqa: E402
from utsd.cli import train_teacher as _train_teacher  # noqa: E402
from utsd.cli import transfer as _transfer  # noqa: E402
from utsd.cli import validation_set as _validation_set  # noqa: E402
from utsd.cli.wandb_option import add_wandb  # noqa: E402

main.add_command(add_wandb(_run.run))
main.add_command(add_wandb(_train_teacher.train_teacher_cmd))
main.add_command(_train_teacher.compact_cmd)
main.add_command(_transfer.transfer)
main.add_command(add_wandb(_compare.compare, "each run's and training's wandb/ under OUT"))
main.add_command(_compare.report)
main.add_command(_status.status)
main.add_command(_validation_set.validation_set)
main.add_command(_demo.demo)
main.add_command(_design.design)
main.add_command(_fixed_search.fixed_search)
main.add_command(_simulator.simulator)

__all__ = ["main"]
