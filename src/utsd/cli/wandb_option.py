"""``--wandb PROJECT``: Weights & Biases logs of a command's output directory (the optional
wandb extra; :mod:`utsd.runtime.wandb_log`), offline unless ``WANDB_MODE`` says otherwise.

:func:`add_wandb` gives a command the flag where it offers ``--tensorboard`` (``utsd run``,
``train-teacher``, ``compare``): the flag is checked before the command runs (a missing extra
is one line, before anything is trained), and once the command has finished, what its
``--out`` directory holds is logged (a run, a training, or every run and training of a
comparison).
"""

from __future__ import annotations

import functools

import click

from utsd.runtime.wandb_log import check_wandb, log_dir, wandb_mode


def add_wandb(command: click.Command, where: str = "OUT/wandb/") -> click.Command:
    """``command`` with ``--wandb PROJECT`` (placed after its ``--tensorboard``)."""
    if any(p.name == "wandb_project" for p in command.params):
        return command
    option = click.Option(
        ["--wandb", "wandb_project"],
        metavar="PROJECT",
        default=None,
        help=f"Also log to Weights & Biases project PROJECT, in {where} (the wandb extra; "
        "offline unless WANDB_MODE is set) [default: no W&B logs].",
    )
    names = [p.name for p in command.params]
    at = names.index("tensorboard") + 1 if "tensorboard" in names else len(names)
    command.params.insert(at, option)
    callback = command.callback

    @functools.wraps(callback)
    def logged(*args, wandb_project: str | None = None, **kwargs):
        project = check_wandb(wandb_project)
        result = callback(*args, **kwargs)
        if project is not None:
            folders = log_dir(kwargs["out"], project)
            mode = wandb_mode()
            click.echo(
                f"wandb ({mode}): {len(folders)} log(s) of project {project!r} in "
                f"{', '.join(sorted({str(f) for f in folders}))}"
                + (" (upload later: wandb sync DIR/offline-run-*)" if mode == "offline" else "")
            )
        return result

    command.callback = logged
    return command
