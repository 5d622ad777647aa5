"""Helpers shared by the CLI commands."""

from __future__ import annotations

from typing import Any

import click
import yaml

from utsd.domains import DEFAULT_DOMAIN, FAMILIES
from utsd.errors import UTSDError
from utsd.experiments.run import RunConfig
from utsd.students import STUDENT_BACKENDS
from utsd.teachers import TEACHERS, is_trainable

#: ``--help`` texts built from the registries, so they list what is registered.
DOMAIN_HELP = (
    f"Environment family: {', '.join(FAMILIES.names())}, or package.module:Class "
    f"[default: {DEFAULT_DOMAIN}]."
)
TEACHER_NAMES = ", ".join(TEACHERS.names())
TRAINABLE_NAMES = ", ".join(n for n in TEACHERS.names() if is_trainable(n))
BACKEND_NAMES = STUDENT_BACKENDS.names()

TEACHER_OPTION_HELP = (
    "Teacher option KEY=VALUE (repeatable; VALUE as YAML), e.g. eval_latent=mean or "
    "kl_weight=0.2 [default: the teacher's own]."
)
#: Where the defaults of the protocol's numbers come from.
DOMAIN_DEFAULT = "[default: the domain's, configs/<domain>/family.yaml]"


def config_default(fallback: str = "the domain's") -> str:
    """The default of a flag that overrides a ``--config`` file."""
    return f"[default: --config's, else {fallback}]"


CONFIG_DEFAULT = config_default()


def teacher_option_flag(f):
    """``--teacher-option KEY=VALUE`` (repeatable) on a command with one teacher."""
    return click.option(
        "--teacher-option",
        "teacher_option_items",
        multiple=True,
        metavar="KEY=VALUE",
        help=TEACHER_OPTION_HELP,
    )(f)


def mdp_options(default: str = CONFIG_DEFAULT, epsilon: bool = True):
    """``--budget``, ``--horizon``, ``--epsilon`` (unless ``epsilon=False``) and
    ``--eval-episodes``: the protocol's numbers, each showing where its default comes from."""

    def decorate(f):
        options = [
            ("--budget", int, "Student steps per environment (B)"),
            ("--horizon", int, "Maximum sequence length (H)"),
            ("--epsilon", float, "Competence threshold: every validation score ≥ 1−ε"),
            ("--eval-episodes", int, "Evaluation episodes per validation/test env"),
        ]
        for flag, kind, text in reversed(options):
            if flag != "--epsilon" or epsilon:
                f = click.option(flag, type=kind, help=f"{text} {default}.")(f)
        return f

    return decorate


def tensorboard_flag(where: str = "OUT/tensorboard/", auto: bool = True):
    """``--tensorboard/--no-tensorboard``: TensorBoard logs (the optional tensorboard extra);
    ``auto``: on by default when the extra is installed, else off by default."""
    default = "on when the tensorboard extra is installed" if auto else "no-tensorboard"
    return click.option(
        "--tensorboard/--no-tensorboard",
        default=None if auto else False,
        show_default=False,
        help=f"Write TensorBoard logs to {where} (view: tensorboard --logdir DIR) "
        f"[default: {default}].",
    )


def parse_option(
    item: str, flag: str = "--teacher-option", example: str = "eval_latent=mean"
) -> tuple[str, Any]:
    """``KEY=VALUE`` with VALUE read as YAML (numbers, lists, strings)."""
    key, sep, raw = item.partition("=")
    if not sep or not key.strip():
        raise UTSDError(f"{flag} {item!r}: write KEY=VALUE, e.g. {example}")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        raise UTSDError(f"{flag} {item!r}: VALUE is not valid YAML") from None
    return key.strip(), value


def teacher_options_from(items: tuple[str, ...]) -> dict[str, Any]:
    """The options of repeated ``--teacher-option KEY=VALUE`` flags."""
    return dict(parse_option(item) for item in items)


def per_teacher_options_from(items: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """The options of repeated ``--teacher-option NAME.KEY=VALUE`` flags, by teacher."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, value = parse_option(item, example="meta.eval_latent=mean")
        name, dot, option = key.partition(".")
        if not dot or not name or not option:
            raise UTSDError(
                f"--teacher-option {item!r}: write NAME.KEY=VALUE, e.g. meta.eval_latent=mean"
            )
        out.setdefault(name, {})[option] = value
    return out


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
    click.echo(
        f"{0:>4}  {'-':>10}  {summary['initial_validation_score']:>10.3f}  "
        f"{(init_test if init_test is not None else float('nan')):>6.3f}"
    )
    for i, theta in enumerate(summary["sequence"]):
        test = summary["test_scores"][i]
        click.echo(
            f"{i + 1:>4}  {str(theta):>10}  {summary['validation_scores'][i]:>10.3f}  "
            f"{(test if test is not None else float('nan')):>6.3f}"
        )
