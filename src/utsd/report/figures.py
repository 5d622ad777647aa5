"""Matplotlib figures of a comparison: the analogues of the paper's Figures 4, 5 and 9."""

from __future__ import annotations

import os
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402


def _colors(names: list[str]) -> dict[str, Any]:
    cmap = plt.get_cmap("tab10")
    return {n: cmap(i % 10) for i, n in enumerate(names)}


def _save(fig, path: str) -> str:
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=120, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, path)
    return path


def theta_pictures(family: Any, rows: dict[str, list[Any]], title: str, max_cols: int = 10):
    """A grid of environment pictures (:meth:`~utsd.domains.base.EnvFamily.draw_theta`): one
    row per label with its first ``max_cols`` θ (JSON values), for families that draw."""
    cols = max(1, min(max_cols, max((len(v) for v in rows.values()), default=1)))
    fig, axes = plt.subplots(
        len(rows), cols, figsize=(1.1 * cols + 1.2, 1.25 * len(rows) + 0.6), squeeze=False
    )
    for r, (label, thetas) in enumerate(rows.items()):
        more = f" (first {cols} of {len(thetas)})" if len(thetas) > cols else ""
        axes[r][0].set_ylabel(f"{label}{more}", fontsize=8, rotation=0, ha="right", va="center")
        for c in range(cols):
            ax = axes[r][c]
            if c < len(thetas):
                family.draw_theta(family.validate(thetas[c], bounds="any"), ax)
            else:
                ax.axis("off")
    fig.suptitle(title)
    return fig


def environment_pictures(
    family: Any, validation: list[Any] | None, path: str, domain: str, cols: int = 10
) -> str:
    """The family's environments: ``cols`` of its human sequence, evenly spaced (easy to hard),
    the validation set when known, and the first ``cols`` of the test set."""
    human = [family.theta_to_json(t) for t in family.human_sequence()]
    pick = np.unique(np.round(np.linspace(0, len(human) - 1, min(cols, len(human))))).astype(int)
    rows = {"human sequence (evenly spaced)": [human[i] for i in pick]}
    if validation:
        rows["validation set"] = list(validation)
    rows["test set"] = [family.theta_to_json(t) for t in family.test_set()]
    return _save(theta_pictures(family, rows, f"{domain}: environments", cols), path)


def sequence_pictures(stats: dict[str, Any], family: Any, path: str, domain: str) -> str:
    """Each teacher's typical sequence (the median-length run's), environment by environment."""
    rows = {n: list(s["typical_sequence"]) for n, s in stats.items()}
    title = f"{domain}: a typical sequence of each teacher"
    return _save(theta_pictures(family, rows, title), path)


def _teacher_bars(stats: dict[str, Any], key: str):
    """A bar per teacher of ``stats[teacher][key + '_mean']`` with ± sd error bars."""
    names = list(stats)
    col = _colors(names)
    fig, ax = plt.subplots(figsize=(1.2 * len(names) + 2, 3.6))
    means = [stats[n][f"{key}_mean"] for n in names]
    sds = [stats[n][f"{key}_sd"] for n in names]
    ax.bar(names, means, yerr=sds, capsize=4, color=[col[n] for n in names])
    return fig, ax, means


def generalization_bars(stats: dict[str, Any], path: str, domain: str, horizon: int) -> str:
    """Figure 4: normalized generalization after at most H environments, per teacher."""
    fig, ax, means = _teacher_bars(stats, "final_test")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("normalized test score")
    ax.set_title(f"{domain}: generalization after ≤ {horizon} environments (mean ± sd over seeds)")
    for i, m in enumerate(means):
        ax.text(i, min(m + 0.03, 1.0), f"{m:.2f}", ha="center", fontsize=8)
    return _save(fig, path)


def sequence_length_bars(stats: dict[str, Any], path: str, domain: str, horizon: int) -> str:
    """Sequence length (environments until competence, H if never) per teacher."""
    fig, ax, _ = _teacher_bars(stats, "sequence_length")
    ax.axhline(horizon, color="grey", ls="--", lw=1, label=f"horizon H = {horizon}")
    ax.set_ylim(0, horizon + 1)
    ax.set_ylabel("sequence length (environments)")
    ax.set_title(f"{domain}: training-sequence length (mean ± sd over seeds; lower is better)")
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)


def past_competence_bars(table: dict[str, Any], path: str, domain: str, horizon: int) -> str:
    """Figure 7's question: per teacher, the test score at first competence beside the test
    score after H environments, over the runs that became competent
    (:func:`utsd.report.past_competence.past_competence`)."""
    names = list(table)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(5.0, 1.1 * len(names) + 1.5), 3.6))
    for offset, key, label in (
        (-0.2, "test_at_competence_mean", "at first competence"),
        (0.2, "test_after_h_mean", f"after H = {horizon} environments"),
    ):
        values = [table[n][key] if table[n][key] is not None else 0.0 for n in names]
        ax.bar(x + offset, values, width=0.4, label=label)
    ax.set_xticks(x, [f"{n}\n({table[n]['competent_runs']}/{table[n]['runs']})" for n in names])
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("normalized test score")
    ax.set_title(f"{domain}: training past competence (competent runs / runs)")
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)


def adaptation_curves(stats: dict[str, Any], path: str, domain: str) -> str:
    """Figure 5 (:func:`adaptation_figure`) saved to ``path``."""
    return _save(adaptation_figure(stats, domain), path)


def adaptation_figure(stats: dict[str, Any], domain: str):
    """Figure 5: normalized test score vs teacher step on held-out students (mean ± s.e.).

    A sequence that ended (its student competent) keeps its last score for the later steps.
    The figure says so: a triangle marks each step where sequences ended (its area grows with
    the number of runs), and a teacher's curve is dashed after its last sequence ended, where
    it holds scores instead of measuring training. Teachers whose runs measured the test set
    only at the end (no curve) are left out.
    """
    names = [n for n in stats if stats[n].get("curve_mean") is not None]
    col = _colors(names)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for n in names:
        mean = np.asarray(stats[n]["curve_mean"])
        se = np.asarray(stats[n]["curve_se"])
        x = np.arange(mean.shape[0])
        ends = np.asarray(stats[n].get("sequence_end_counts") or [0] * len(x))
        last = int(np.flatnonzero(ends).max()) if ends.any() else len(x) - 1
        ax.plot(x[: last + 1], mean[: last + 1], label=n, color=col[n], lw=1.8)
        ax.plot(x[last:], mean[last:], color=col[n], lw=1.2, ls="--")
        ax.fill_between(x, mean - se, mean + se, color=col[n], alpha=0.2)
        steps = np.flatnonzero(ends)
        ax.scatter(
            steps,
            mean[steps],
            s=14 + 60 * ends[steps] / max(ends.sum(), 1),
            marker="v",
            color=col[n],
            edgecolors="k",
            linewidths=0.5,
            zorder=3,
        )
    ax.scatter([], [], marker="v", color="w", edgecolors="k", label="sequences ended (area ∝ runs)")
    ax.plot([], [], color="grey", ls="--", lw=1.2, label="after the last end: scores held")
    ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    ax.set_xlabel("teacher step (training environments given)")
    ax.set_ylabel("normalized test score")
    ax.set_ylim(0, 1.05)
    ax.set_title(f"{domain}: adaptation on held-out students (mean ± s.e. over seeds)")
    # beside the axes, so that it hides no curve
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.grid(alpha=0.3)
    return fig


def drawable_trainings(training: dict[str, Any]) -> list[str]:
    """The teachers of a training summary with at least one point of training curve (a
    training shorter than one window has none)."""
    return [n for n, t in training.items() if (t.get("curve") or {}).get("episodes")]


def training_curves(training: dict[str, Any], path: str, domain: str) -> str:
    """Each learning teacher's training curve on its training students (mean ± s.e. over
    seeds per window of episodes, report/training.py): final normalized test score and the
    teacher's return. A curve that ends no higher than it starts is a teacher that learnt
    nothing in its training budget. Only :func:`drawable_trainings` are drawn; with none, it
    is an error to call it."""
    names = drawable_trainings(training)
    if not names:
        raise ValueError("no training has a curve to draw (each is shorter than one window)")
    col = _colors(names)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, key, label in (
        (axes[0], "final_test_score", "final normalized test score"),
        (axes[1], "return", "teacher return"),
    ):
        for n in names:
            c = training[n]["curve"]
            x = np.asarray(c["episodes"])
            mean, se = np.asarray(c[f"{key}_mean"]), np.asarray(c[f"{key}_se"])
            ax.plot(x, mean, marker="o", ms=3, color=col[n], label=f"{n} ({max(c['seeds'])} seeds)")
            ax.fill_between(x, mean - se, mean + se, color=col[n], alpha=0.2)
        ax.set_xlabel("teacher training episodes (per seed)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylim(0, 1.05)
    axes[1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.suptitle(f"{domain}: teacher training on its training students (mean ± s.e. over seeds)")
    return _save(fig, path)


def aggregate_intervals(intervals: dict[str, dict[str, float]], path: str, domain: str) -> str:
    """Figure 9 (:func:`aggregate_figure`) saved to ``path``."""
    return _save(aggregate_figure(intervals, domain), path)


def aggregate_figure(intervals: dict[str, dict[str, float]], domain: str):
    """Figure 9: IQM (higher is better) and optimality gap (lower is better), 95% CIs."""
    names = list(intervals)
    col = _colors(names)
    # constrained layout keeps the figure title, the panel titles and the labels apart, also
    # for one to three teachers (a short figure)
    fig, axes = plt.subplots(
        1, 2, figsize=(9, max(0.45 * len(names) + 1.9, 2.8)), sharey=True, layout="constrained"
    )
    for ax, key, title in (
        (axes[0], "iqm", "IQM ↑"),
        (axes[1], "optimality_gap", "optimality gap ↓"),
    ):
        for i, n in enumerate(names):
            lo, hi, pt = (
                intervals[n][f"{key}_low"],
                intervals[n][f"{key}_high"],
                intervals[n][key],
            )
            ax.barh(i, hi - lo, left=lo, height=0.6, color=col[n], alpha=0.6)
            ax.plot([pt, pt], [i - 0.3, i + 0.3], color="k", lw=1.5)
        ax.set_title(title)
        ax.set_xlabel("normalized test score")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(range(len(names)), names)
    axes[0].invert_yaxis()  # first teacher on top, as in the table
    fig.suptitle(f"{domain}: aggregate generalization (stratified bootstrap 95% CIs)", fontsize=10)
    return fig
