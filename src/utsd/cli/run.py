"""``utsd run``: one teacher designs one training sequence for one student."""

from __future__ import annotations

import click

from utsd.cli.common import (
    DOMAIN_HELP,
    TEACHER_NAMES,
    apply_overrides,
    mdp_options,
    print_sequence_table,
    teacher_option_flag,
    teacher_options_from,
    tensorboard_flag,
)
from utsd.errors import UTSDError
from utsd.experiments.run import RunConfig, execute_run
from utsd.runtime.rundir import read_manifest


@click.command("run")
@click.option(
    "--config",
    "config_path",
    type=click.Path(dir_okay=False),
    help="YAML run config (e.g. configs/<domain>/run.yaml); flags override it "
    "[default: none: the domain's settings].",
)
@click.option("--domain", help=DOMAIN_HELP)
@click.option(
    "--teacher",
    help=f"Teacher: {TEACHER_NAMES} (human = fixed; learning teachers "
    "take --teacher-checkpoint) [default: human].",
)
@click.option(
    "--student",
    help="Student spec, e.g. 'ppo:net=128x128,lr=3e-4,pretrain=5000', or a YAML file; keys not "
    "given take the domain's student settings [default: ppo].",
)
@click.option(
    "--student-backend",
    help="sb3 (any SB3 algorithm), batched (utsd's own PPO and DQN: same learning, "
    "faster) or simulator:SIM (students simulated by a fitted simulator) [default: sb3].",
)
@click.option("--seed", type=int, help="Seed of the student, the teacher and the run [default: 0].")
@click.option(
    "--sequence",
    help="Fixed teacher only: the θ in order, e.g. 1,2,4,8,12 (one value "
    "each), or 13,0.6;14,1 for θ of several values (';' between "
    "θ) [default: the domain's human sequence].",
)
@mdp_options()
@click.option(
    "--validation",
    help="Validation set: default, qd (MAP-Elites, built once and "
    "cached), uniform, all, or a validation_set.json path [default: default, the domain's "
    "choice].",
)
@click.option(
    "--teacher-checkpoint",
    type=click.Path(),
    help="Trainable teachers (meta, single-task): load this checkpoint or the newest "
    "one of a train-teacher directory [default: none].",
)
@teacher_option_flag
@click.option(
    "--out",
    required=True,
    type=click.Path(file_okay=False),
    help="Run directory for config.yaml and summary.json.",
)
@click.option("--overwrite", is_flag=True, help="Replace an earlier run in --out.")
@click.option(
    "--resume",
    is_flag=True,
    help="Keep a finished run in --out (print it) and start an unfinished one again.",
)
@click.option(
    "--untrained",
    is_flag=True,
    help="Let a learning teacher without --teacher-checkpoint act with its untrained policy.",
)
@click.option(
    "--past-competence",
    is_flag=True,
    help="Keep training to H after the student first becomes competent (the over-fitting "
    "measurement; mdp stop_at_competence: false): the summary gives the test score at first "
    "competence and after H [default: stop at competence].",
)
@tensorboard_flag()
@click.option("--progress/--no-progress", default=True, help="Show a progress bar.")
def run(
    config_path,
    domain,
    teacher,
    student,
    student_backend,
    seed,
    sequence,
    budget,
    horizon,
    epsilon,
    eval_episodes,
    validation,
    teacher_checkpoint,
    teacher_option_items,
    out,
    overwrite,
    resume,
    untrained,
    past_competence,
    tensorboard,
    progress,
):
    """Run one training sequence for one student and write OUT/summary.json."""
    config = RunConfig.from_yaml(config_path) if config_path else RunConfig()
    apply_overrides(
        config,
        domain=domain,
        teacher=teacher,
        student=student,
        seed=seed,
        budget=budget,
        horizon=horizon,
        epsilon=epsilon,
        eval_episodes=eval_episodes,
    )
    if validation is not None:
        config.validation = validation
    if student_backend is not None:
        config.student_backend = student_backend
    if teacher_checkpoint is not None:
        config.teacher_checkpoint = teacher_checkpoint
    if untrained:
        config.untrained = True
    if past_competence:
        config.mdp["stop_at_competence"] = False
    config.teacher_options.update(teacher_options_from(teacher_option_items))
    if sequence is not None:
        if config.teacher not in ("human", "fixed"):
            raise UTSDError("--sequence applies to the fixed teacher only")
        if "sequence" in config.teacher_options:  # one of them would be silently ignored
            raise UTSDError(
                "--sequence and a sequence teacher option (--teacher-option sequence=... or "
                "the config's teacher_options) both give the sequence: give one"
            )
        config.teacher_options["sequence"] = parse_sequence(sequence)
    manifest = read_manifest(out)
    kept = resume and manifest is not None and bool(manifest.get("complete"))
    summary = execute_run(
        config, out, overwrite=overwrite, progress=progress, resume=resume, tensorboard=tensorboard
    )
    print_sequence_table(summary)
    final = summary["final_test_score"]
    click.echo(
        f"sequence length {summary['sequence_length']} ({status_words(summary)}), final test "
        f"score {'not measured' if final is None else f'{final:.3f}'}, "
        f"{summary['wall_seconds']:.1f} s"
    )
    if summary.get("stop_at_competence") is False:
        at, test = summary["competent_at"], summary["competent_test_score"]
        click.echo(
            "never competent on the validation set"
            if at is None
            else f"first competent after {at} environments"
            + ("" if test is None else f", test score there {test:.3f}")
        )
    click.echo(f"{'kept (finished before)' if kept else 'wrote'} {out}/summary.json")


def status_words(summary: dict) -> str:
    """How the sequence ended, in words."""
    if summary.get("stop_at_competence") is False:
        return "trained past competence to H"
    return f"{'competent' if summary['terminated'] else 'not competent'} on the validation set"


def parse_sequence(text: str) -> list:
    """``1,2,4`` → three one-value θ; ``13,0.6;14,1`` → two θ of two values each."""
    try:
        if ";" in text:
            return [[float(x) for x in item.split(",")] for item in text.split(";") if item]
        return [float(x) for x in text.split(",") if x]
    except ValueError:
        raise UTSDError(
            f"--sequence {text!r}: write numbers like 1,2,4,8,12, or 13,0.6;14,1 "
            "for θ of several values"
        ) from None
