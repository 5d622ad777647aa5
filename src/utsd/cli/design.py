"""``utsd design``: ask/tell from the command line, one step per call, state in a directory."""

from __future__ import annotations

import json
import re
from pathlib import Path

import click

from utsd.cli.common import teacher_options_from
from utsd.errors import UTSDError
from utsd.runtime.lock import releasing_locks

#: A plain decimal number: 0.5, .5, 1, -1.2, 1e-3 (no digit grouping); nan and inf pass, to
#: be refused by name as not finite.
NUMBER = re.compile(r"[+-]?((\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|nan|inf|infinity)", re.IGNORECASE)


def parse_scores(text: str, flag: str = "--scores") -> list[float]:
    """``0.1,0.7,...`` as floats; a value that is not a number is a one-line UTSDError."""
    values = []
    for i, raw in enumerate(text.replace(";", ",").split(","), start=1):
        item = raw.strip()
        # float() reads "0_1" as 1.0 (digit grouping): plain decimals only
        if not NUMBER.fullmatch(item):
            raise UTSDError(f"{flag}: value {i} ({item!r}) is not a number")
        values.append(float(item))
    return values


#: The ``utsd design`` flag of each role a teacher may learn returns of (Teacher.told_returns).
RETURN_FLAGS = {"student": "--returns", "antagonist": "--antagonist-returns"}


def _show(theta) -> str:
    return json.dumps(theta)


def _report(session, session_dir: str) -> None:
    horizon = session.config.horizon
    again = f"utsd design --session {session_dir} --scores S1,...,S{len(session.validation_set)}"
    if session.initial_scores is None:
        click.echo(f"session {session_dir}: teacher {session.teacher_name}, not started")
        click.echo("measure the student before any training on the validation θ (in order):")
        click.echo("  " + " ".join(_show(t) for t in session.validation_set))
        click.echo(f"then run: {again}")
        return
    if session.done:
        why = (
            f"the student is competent (every score ≥ {1 - session.config.epsilon:g})"
            if session.terminated
            else f"the horizon H = {horizon} is reached"
        )
        click.echo(f"done after {session.t} environment(s): {why}")
        click.echo("sequence: " + " ".join(_show(t) for t in session.sequence))
        return
    theta = session.ask()
    click.echo(f"step {session.t + 1}/{horizon}: train the student on θ = {_show(theta)}")
    click.echo("then measure it on the validation θ (in order):")
    click.echo("  " + " ".join(_show(t) for t in session.validation_set))
    extra = " ".join(f"{RETURN_FLAGS[r]} R1,R2,..." for r in session.told_returns)
    if extra:
        whose = (
            "the student's"
            if len(session.told_returns) == 1
            else (
                "the student's and the antagonist's (a second student of its spec, trained on the "
                "same θ)"
            )
        )
        click.echo(f"and run: {again} [{extra}]")
        click.echo(
            f"  (optional: {whose} greedy evaluation returns on θ after training there; the "
            "adversary learns from them)"
        )
        return
    click.echo(f"and run: {again}")


def session_conflicts(
    session,
    *,
    seed: int | None = None,
    horizon: int | None = None,
    epsilon: float | None = None,
    validation: str | None = None,
    teacher_options: dict | None = None,
    teacher_checkpoint: str | None = None,
) -> list[str]:
    """The settings given to ``utsd design`` (None: not given) that differ from those of the
    existing ``session``, as ``key (was → given)``: a session keeps the settings it started
    with, so a call that gives others is refused rather than run with the old ones."""
    from utsd.experiments.design import jsonable_options
    from utsd.experiments.train_config import trained_checkpoint
    from utsd.runtime.seeding import using_seeding
    from utsd.validation.store import resolve_validation

    changed = []
    for key, was, given in (
        ("seed", session.seed, seed),
        ("horizon", session.config.horizon, horizon),
        ("epsilon", session.config.epsilon, epsilon),
    ):
        if given is not None and given != was:
            changed.append(f"{key} ({was} → {given})")
    if validation is not None:
        with using_seeding(session.seeding):
            thetas = resolve_validation(session.family, validation)
        if [session.family.theta_to_json(t) for t in thetas] != session.validation_set:
            changed.append(f"validation ({validation} is not the session's set)")
    stored = session.owner.options
    for key, value in sorted(jsonable_options(teacher_options or {}).items()):
        if stored.get(key, "(not set)") != value:
            changed.append(f"teacher option {key} ({stored.get(key, 'not set')} → {value})")
    if teacher_checkpoint is not None:
        own = session.owner.checkpoint
        given_ckpt = trained_checkpoint(teacher_checkpoint)
        same = own is not None and (
            given_ckpt.resolve() == own.resolve() or _files(given_ckpt) == _files(own)
        )
        if not same:
            changed.append(f"teacher checkpoint ({teacher_checkpoint} is not the session's)")
    return changed


def _files(folder: Path) -> dict[str, bytes]:
    """A checkpoint's files and their bytes (the session's copy of it is compared whole)."""
    return {p.name: p.read_bytes() for p in sorted(Path(folder).iterdir()) if p.is_file()}


@click.command("design")
@click.option(
    "--session",
    "session_dir",
    required=True,
    type=click.Path(file_okay=False),
    help="Session directory (session.json and the teacher's checkpoint); created by the first "
    "call, continued by the next ones.",
)
@click.option(
    "--teacher-checkpoint",
    type=click.Path(),
    help="Starting a session: a trained teacher (utsd train-teacher --out DIR or a checkpoint); "
    "its kind comes from its meta.json. [default: none; give it or --teacher]",
)
@click.option(
    "--teacher",
    help="Starting a session without a checkpoint: a teacher that learns nothing (human, "
    "fixed, dr). [default: human, when no --teacher-checkpoint is given]",
)
@click.option(
    "--teacher-option",
    "teacher_option_items",
    multiple=True,
    metavar="KEY=VALUE",
    help="Teacher option of a new session, KEY=VALUE (repeatable; VALUE as YAML), e.g. "
    "eval_latent=mean or sequence=[1,3,5]. [default: none]",
)
@click.option(
    "--domain",
    help="Environment family of a new session: a domain name or package.module:Class. "
    "[default: the checkpoint's family, else bitflip]",
)
@click.option("--seed", type=int, help="Seed of a new session. [default: 0]")
@click.option(
    "--validation",
    help="Validation set of a new session: default, uniform, all, qd, or a "
    "validation_set.json path. [default: default]",
)
@click.option(
    "--horizon",
    type=int,
    help="Maximum sequence length H of a new session. [default: the domain's]",
)
@click.option(
    "--epsilon",
    type=float,
    help="Competence threshold of a new session: every score ≥ 1−ε. [default: the domain's]",
)
@click.option(
    "--scores",
    help="The student's normalized scores in [0, 1] on the validation θ, in order, e.g. "
    "0.1,0.7,1: the initial ones first, then after each θ. [default: none, just print the "
    "next step]",
)
@click.option(
    "--returns",
    "student_returns",
    help="PAIRED and Minimax: the student's evaluation returns on the θ just trained on, e.g. "
    "-1.2,-0.8; the adversary learns from them [default: none, it acts without learning].",
)
@click.option(
    "--antagonist-returns",
    help="PAIRED: the antagonist's (a second student of the spec, trained on the same θ) "
    "evaluation returns there [default: none].",
)
@releasing_locks
def design(
    session_dir: str,
    teacher_checkpoint: str | None,
    teacher: str | None,
    teacher_option_items: tuple[str, ...],
    domain: str | None,
    seed: int | None,
    validation: str | None,
    horizon: int | None,
    epsilon: float | None,
    scores: str | None,
    student_returns: str | None,
    antagonist_returns: str | None,
) -> None:
    """Design a training sequence for a student trained outside utsd, one step per call.

    The first call starts a session in --session (with --teacher-checkpoint or --teacher) and
    prints the validation θ to measure the untrained student on; each call with --scores
    records a measurement and prints the next θ to train on, until the session is done.
    """
    from utsd.experiments.design import load_teacher
    from utsd.experiments.design_session import SESSION_FILE, load_session
    from utsd.runtime.lock import lock_directory

    path = Path(session_dir)
    if path.is_dir():  # one call at a time on a session, from loading it to saving it
        lock_directory(path, "session directory")
    if (path / SESSION_FILE).is_file():
        session = load_session(path, domain=domain)
        if teacher is not None and teacher != session.teacher_name:
            raise UTSDError(
                f"session {session_dir} is taught by {session.teacher_name!r}, not {teacher!r}; "
                "drop --teacher to continue it, or give a new --session"
            )
        changed = session_conflicts(
            session,
            seed=seed,
            horizon=horizon,
            epsilon=epsilon,
            validation=validation,
            teacher_options=teacher_options_from(teacher_option_items),
            teacher_checkpoint=teacher_checkpoint,
        )
        if changed:
            raise UTSDError(
                f"session {session_dir} was started with other settings (changed: "
                f"{', '.join(changed)}); a session keeps the settings it started with: drop "
                "them to continue it, or give a new --session"
            )
    else:
        if teacher_checkpoint is not None and teacher is not None:
            raise UTSDError("give --teacher-checkpoint or --teacher, not both")
        source = teacher_checkpoint if teacher_checkpoint is not None else (teacher or "human")
        owner = load_teacher(source, domain=domain, **teacher_options_from(teacher_option_items))
        mdp = {k: v for k, v in (("horizon", horizon), ("epsilon", epsilon)) if v is not None}
        session = owner.start(
            seed=0 if seed is None else seed,
            validation_set="default" if validation is None else validation,
            mdp=mdp,
        )
    returns = {
        role: parse_scores(text, RETURN_FLAGS[role])
        for role, text in (("student", student_returns), ("antagonist", antagonist_returns))
        if text is not None
    }
    if returns and scores is None:
        raise UTSDError("--returns and --antagonist-returns come with the --scores they belong to")
    if scores is not None:
        session.tell(parse_scores(scores), returns=returns or None)
    if session.initial_scores is not None and not session.done:
        session.ask()  # saved as the pending θ, so the next call replays it
    session.save(path)
    _report(session, session_dir)
