"""``utsd validation-set``: build a validation set and write its JSON file and archive heat-map."""

from __future__ import annotations

import click

from utsd.cli.common import DOMAIN_HELP
from utsd.domains import DEFAULT_DOMAIN, make_family
from utsd.errors import UTSDError
from utsd.runtime import setup_process
from utsd.runtime.lock import unlock_directory
from utsd.runtime.rundir import claim_directory
from utsd.validation.plot import HEATMAP, plot_archive
from utsd.validation.qd import DEFAULT_CELLS, QDConfig
from utsd.validation.sets import FILENAME, METHODS, build_validation_set
from utsd.validation.store import save_validation_set


def _parse_domain_options(items: tuple[str, ...]) -> dict:
    import yaml

    options = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise UTSDError(f"--domain-opt {item!r} must look like key=value")
        try:
            options[key.strip()] = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise UTSDError(f"--domain-opt {item!r}: VALUE is not valid YAML") from None
    return options


def _parse_grid(text: str | None) -> tuple[int, ...] | None:
    if text is None:
        return None
    try:
        return tuple(int(g) for g in text.lower().split("x"))
    except ValueError:
        raise UTSDError(f"--grid {text!r}: write cells per measure like 10x10") from None


@click.command("validation-set")
@click.option("--domain", default=DEFAULT_DOMAIN, show_default=True, help=DOMAIN_HELP)
@click.option(
    "--domain-opt",
    "domain_opts",
    multiple=True,
    metavar="KEY=VALUE",
    help="Family option, e.g. n_bits=8 (repeatable) [default: the family's own].",
)
@click.option(
    "--out",
    required=True,
    type=click.Path(file_okay=False),
    help=f"Directory for {FILENAME} and {HEATMAP}.",
)
@click.option(
    "--method",
    type=click.Choice(METHODS),
    default="qd",
    show_default=True,
    help="qd = MAP-Elites over θ; uniform = grid over θ of size K; all = every θ.",
)
@click.option("--size", type=int, help=f"K, the most environments kept [default: {QDConfig.size}].")
@click.option(
    "--seed",
    type=int,
    default=0,
    show_default=True,
    help="Seed of the reference students, archive and emitter.",
)
@click.option("--iterations", type=int, help=f"MAP-Elites rounds [default: {QDConfig.iterations}].")
@click.option("--batch-size", type=int, help=f"θ asked per round [default: {QDConfig.batch_size}].")
@click.option(
    "--grid",
    help=f"Archive cells per behaviour measure, e.g. 10x10 [default: {DEFAULT_CELLS} per measure].",
)
@click.option(
    "--sigma",
    type=float,
    help=f"Emitter step as a fraction of the θ range [default: {QDConfig.sigma}].",
)
@click.option(
    "--episodes",
    type=int,
    help=f"Evaluation episodes per θ and reference [default: {QDConfig.episodes}].",
)
@click.option(
    "--reference",
    "references",
    multiple=True,
    metavar="SPEC@STEPS",
    help="Reference student trained STEPS steps on DR tasks, e.g. ppo@4000 or "
    "'dqn:lr=5e-4@8000' (repeatable) [default: the domain's, configs/<domain>/family.yaml].",
)
@click.option(
    "--difficulty/--no-difficulty",
    default=None,
    help="Add the best reference score on θ as a behaviour measure, so tasks that look alike "
    "but differ in difficulty get cells of their own [default: the domain's (qd: in "
    "configs/<domain>/family.yaml), else no].",
)
@click.option(
    "--overwrite",
    is_flag=True,
    help=f"Replace the validation set ({FILENAME}, {HEATMAP}) that utsd wrote in --out.",
)
@click.option("--progress/--no-progress", default=True, help="Show a progress bar.")
def validation_set(
    domain,
    domain_opts,
    out,
    method,
    size,
    seed,
    iterations,
    batch_size,
    grid,
    sigma,
    episodes,
    references,
    difficulty,
    overwrite,
    progress,
):
    """Build a validation set and write OUT/validation_set.json and OUT/archive.png."""
    if seed < 0:
        raise UTSDError(f"--seed={seed} must not be negative")
    family = make_family(domain, **_parse_domain_options(domain_opts))
    overrides = {
        "size": size,
        "iterations": iterations,
        "batch_size": batch_size,
        "grid": _parse_grid(grid),
        "sigma": sigma,
        "episodes": episodes,
        "references": tuple(references) or None,
        "difficulty": difficulty,
    }
    config = QDConfig(**{k: v for k, v in overrides.items() if v is not None})
    # new, empty, or a validation set utsd wrote (replaced with --overwrite); never a user's
    # own files; locked while it is built
    out_dir, _ = claim_directory(out, "validation-set", overwrite=overwrite)
    try:
        setup_process()
        vset = build_validation_set(family, method, config, seed, progress=progress)
        save_validation_set(vset, out_dir / FILENAME, family)
        plot_archive(vset, out_dir / HEATMAP)
    finally:
        unlock_directory(out_dir)
    click.echo(f"{'theta':>10}  {'objective':>9}  " + "  ".join(vset.measure_names))
    for theta, obj, meas in zip(vset.thetas, vset.objective, vset.measures):
        click.echo(
            f"{str(family.theta_to_json(theta)):>10}  {obj:>9.3f}  "
            + "  ".join(f"{m:.3f}" for m in meas)
        )
    if vset.archive is not None:
        click.echo(
            f"archive: {len(vset.archive['objective'])} elites, coverage "
            f"{vset.archive['coverage']:.3f}, QD-score {vset.archive['qd_score']:.3f}"
        )
    click.echo(
        f"validation set ({method}): size {len(vset.thetas)}, coverage "
        f"{vset.coverage:.3f}, QD-score {vset.qd_score:.3f}"
    )
    click.echo(f"wrote {out_dir / FILENAME} and {out_dir / HEATMAP}")
