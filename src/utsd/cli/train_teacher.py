"""``utsd train-teacher``: train a learning teacher across a population of students."""

from __future__ import annotations

import click

from utsd.cli.common import (
    DOMAIN_DEFAULT,
    DOMAIN_HELP,
    TRAINABLE_NAMES,
    mdp_options,
    teacher_option_flag,
    teacher_options_from,
    tensorboard_flag,
)
from utsd.cli.compare import apply_executor, executor_options
from utsd.domains import DEFAULT_DOMAIN
from utsd.errors import UTSDError
from utsd.experiments.train import TrainConfig, train_teacher
from utsd.experiments.train_config import load_train_config
from utsd.runtime.seeding import set_seeding_scheme

#: --track-test's words for the values of ``TeacherMDPConfig.track_test``.
TRACK_TEST_FLAG = {"every": True, "final": "final", "none": False}


@click.command("train-teacher")
@click.option("--domain", default=None, help=DOMAIN_HELP)
@click.option(
    "--teacher", default=None, help=f"Trainable teacher: {TRAINABLE_NAMES} [default: meta]."
)
@click.option(
    "--population",
    default=None,
    help="Population: a name in the domain's config folder "
    "(configs/<domain>/populations/NAME.yaml) or a YAML path [default: default].",
)
@click.option(
    "--out",
    required=True,
    type=click.Path(file_okay=False),
    help="Training directory: config.yaml, metrics.jsonl, checkpoints/, tensorboard/.",
)
@click.option("--episodes", type=int, default=None, help="Total teacher episodes [default: 320].")
@click.option(
    "--workers",
    type=int,
    default=None,
    help="Worker processes collecting episodes [default: one per core].",
)
@executor_options
@click.option(
    "--checkpoint-every", type=int, default=None, help="Episodes between checkpoints [default: 10]."
)
@click.option("--resume", is_flag=True, help="Continue the run in --out from its last checkpoint.")
@mdp_options(DOMAIN_DEFAULT)
@click.option(
    "--step-cost", type=float, help="Constant reward cost per environment [default: 0.2]."
)
@click.option(
    "--track-test",
    type=click.Choice(["every", "final", "none"]),
    default=None,
    help="When the test set is measured: every state, only the state ending an episode (its "
    "final test score in metrics.jsonl; where measuring costs more than training, e.g. "
    "Lunar-Lander), or never. The teacher never sees it [default: every].",
)
@click.option("--seed", type=int, default=None, help="Seed of the whole training run [default: 0].")
@click.option(
    "--student-backend",
    type=click.Choice(["auto", "sb3", "batched"]),
    default=None,
    help="sb3: one SB3 student per episode; batched: --batch-students students of one "
    "spec taught in lockstep and trained together (utsd's own PPO and DQN: much faster, PPO "
    "and DQN members only); auto: batched where the domain steps a population natively and "
    "the population has PPO or DQN members, else sb3 [default: auto].",
)
@click.option(
    "--batch-students",
    type=int,
    default=None,
    help="Episodes per training round with the batched backend, split into one "
    "lockstep batch per worker [default: 16].",
)
@click.option(
    "--simulator",
    type=click.Path(exists=True, file_okay=False),
    default=None,
    help="A student simulator (utsd simulator fit --out SIM): pretrain on simulated "
    "students, then go on with real ones [default: none].",
)
@click.option(
    "--sim-episodes",
    type=int,
    default=None,
    help="With --simulator: teacher episodes on simulated students [default: none].",
)
@click.option(
    "--real-episodes",
    type=int,
    default=None,
    help="With --simulator: real teacher episodes after them; --episodes is then their sum "
    "[default: --episodes minus --sim-episodes].",
)
@teacher_option_flag
@tensorboard_flag()
@click.option("--progress/--no-progress", default=True, help="Show a progress bar.")
def train_teacher_cmd(
    domain,
    teacher,
    population,
    out,
    episodes,
    workers,
    executor,
    address,
    checkpoint_every,
    resume,
    budget,
    horizon,
    epsilon,
    eval_episodes,
    step_cost,
    track_test,
    seed,
    student_backend,
    batch_students,
    teacher_option_items,
    simulator,
    sim_episodes,
    real_episodes,
    tensorboard,
    progress,
):
    """Train a teacher (e.g. the PEARL meta-teacher) and write checkpoints into OUT."""
    mdp_flags = {
        "budget": budget,
        "horizon": horizon,
        "epsilon": epsilon,
        "eval_episodes": eval_episodes,
        "step_cost": step_cost,
        "track_test": None if track_test is None else TRACK_TEST_FLAG[track_test],
    }
    if resume:
        given = {
            k: v
            for k, v in {
                "domain": domain,
                "teacher": teacher,
                "population": population,
                "seed": seed,
                "student_backend": student_backend,
                "batch_students": batch_students,
                "teacher_option": teacher_option_items or None,
                "simulator": simulator,
                "sim_episodes": sim_episodes,
                "real_episodes": real_episodes,
                **mdp_flags,
            }.items()
            if v is not None
        }
        if given:
            raise UTSDError(
                f"--resume continues the run as configured; drop "
                f"{', '.join('--' + k.replace('_', '-') for k in given)}"
            )
        config = load_train_config(out)
    else:
        config = TrainConfig(
            domain=domain or DEFAULT_DOMAIN,
            teacher=teacher or "meta",
            population=population,
            seed=0 if seed is None else seed,
            student_backend=student_backend or "auto",
            batch_students=16 if batch_students is None else batch_students,
            teacher_options=teacher_options_from(teacher_option_items),
        )
        apply_simulator(config, simulator, sim_episodes, real_episodes, episodes)
        for key, val in mdp_flags.items():
            if val is not None:
                config.mdp[key] = val
    for key, val in (
        ("episodes", episodes),
        ("workers", workers),
        ("checkpoint_every", checkpoint_every),
    ):
        if val is not None:
            setattr(config, key, val)
    apply_executor(config, executor, address)
    config.__post_init__()
    set_seeding_scheme(config.seeding)  # a validation set built before training uses it too
    result = train_teacher(config, out, resume=resume, progress=progress, tensorboard=tensorboard)
    click.echo(
        f"trained {result['episodes_done']} episodes ({result['teacher_steps']} teacher "
        f"steps) in {result['wall_seconds']:.1f} s; checkpoint {result['checkpoint']}"
    )


def apply_simulator(config, simulator, sim_episodes, real_episodes, episodes) -> None:
    """``--simulator``, ``--sim-episodes`` and ``--real-episodes`` into ``config``."""
    if simulator is None:
        if sim_episodes is not None or real_episodes is not None:
            raise UTSDError("--sim-episodes and --real-episodes need --simulator SIM")
        return
    if sim_episodes is None:
        raise UTSDError("--simulator needs --sim-episodes (teacher episodes on simulated students)")
    config.simulator, config.sim_episodes = simulator, sim_episodes
    if real_episodes is not None:
        if real_episodes < 0:
            raise UTSDError(f"--real-episodes {real_episodes} must be ≥ 0")
        if episodes is not None and episodes != sim_episodes + real_episodes:
            raise UTSDError(
                f"--episodes {episodes} is not --sim-episodes {sim_episodes} + --real-episodes "
                f"{real_episodes}; give two of the three"
            )
        config.episodes = sim_episodes + real_episodes


@click.command("compact")
@click.argument("dirs", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False))
def compact_cmd(dirs):
    """Shrink finished trainings to policy-only checkpoints (a fraction of the size).

    Each DIR is a train-teacher directory, or a directory holding some (e.g. a `utsd compare`
    output): every finished training under it keeps one checkpoint with just the networks the
    teacher acts with, enough for `utsd run`, `utsd transfer` and `utsd compare --resume`, but
    not for training further. Unfinished trainings are left as they are.
    """
    from pathlib import Path

    from utsd.experiments.compact import compact_training
    from utsd.runtime.checkpoint import CHECKPOINTS, LATEST

    found = []
    for d in dirs:
        root = Path(d)
        found += sorted(
            {
                p.parent.parent
                for p in root.glob(f"**/{CHECKPOINTS}/{LATEST}")
                if (p.parent.parent / "config.yaml").is_file()
            }
        )
    if not found:
        raise UTSDError(
            f"no training directory (config.yaml and {CHECKPOINTS}/{LATEST}) under "
            f"{', '.join(dirs)}"
        )

    def megabytes(folder: Path) -> float:
        return sum(f.stat().st_size for f in folder.rglob("*") if f.is_file()) / 1e6

    for out in found:
        try:
            size = megabytes(out / CHECKPOINTS)
            target = compact_training(out)
        except UTSDError as exc:
            if len(found) == 1:
                raise
            click.echo(f"{out}: left as it is ({exc})")
            continue
        if target is None:
            click.echo(
                f"{out}: nothing to compact (already policy-only, or a teacher whose "
                "checkpoints have no policy-only form)"
            )
        else:
            click.echo(f"{out}: {size:.2f} MB -> {megabytes(target):.2f} MB ({target.name})")
