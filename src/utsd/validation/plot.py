"""The heat-map of a validation set's archive (``archive.png``)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from utsd.domains.base import Theta
from utsd.errors import UTSDError
from utsd.validation.qd import grid_dims
from utsd.validation.sets import ValidationSet

HEATMAP = "archive.png"


def plot_archive(vset: ValidationSet, path: str | os.PathLike) -> None:
    """Heat-map of the archive's objective over the behaviour grid; the set's θ are circled.

    Families with more than two measures are shown over their first two (the cell keeps the
    largest objective of the elites projected onto it).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if vset.measures is None or vset.objective is None:
        raise UTSDError("this validation set has no measures to plot (it was not evaluated)")
    arc = vset.archive or {
        "measures": np.asarray(vset.measures).tolist(),
        "objective": np.asarray(vset.objective).tolist(),
    }
    bounds = np.asarray(vset.measure_bounds, float)
    grid = list(grid_dims(vset.config.grid, len(bounds)))
    m_all = np.asarray(arc["measures"], float).reshape(len(arc["objective"]), -1)
    o_all = np.asarray(arc["objective"], float)
    m_set = np.asarray(vset.measures, float)
    if m_all.shape[1] == 1:  # one measure: a single row of cells
        m_all, m_set = np.c_[m_all, np.zeros(len(m_all))], np.c_[m_set, np.zeros(len(m_set))]
        bounds, grid = np.vstack([bounds, [0.0, 1.0]]), grid + [1]
    bounds, grid = bounds[:2], grid[:2]
    span = bounds[:, 1] - bounds[:, 0]
    cells = np.clip(
        ((m_all[:, :2] - bounds[:, 0]) / span * grid).astype(int), 0, np.array(grid) - 1
    )
    heat = np.full((grid[1], grid[0]), np.nan)
    for (cx, cy), obj in zip(cells, o_all):
        heat[cy, cx] = obj if np.isnan(heat[cy, cx]) else max(heat[cy, cx], obj)
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    img = ax.imshow(
        heat,
        origin="lower",
        cmap="viridis",
        aspect="auto",
        vmin=0.0,
        extent=(bounds[0, 0], bounds[0, 1], bounds[1, 0], bounds[1, 1]),
    )
    fig.colorbar(img, ax=ax, label="objective: std of reference scores")
    ax.scatter(
        m_set[:, 0], m_set[:, 1], s=90, facecolors="none", edgecolors="red", label="validation set"
    )
    for theta, (x, y) in zip(vset.thetas, m_set[:, :2]):
        ax.annotate(
            _theta_label(theta),
            (x, y),
            textcoords="offset points",
            xytext=(5, 5),
            color="red",
            fontsize=8,
        )
    ax.set_xlabel(vset.measure_names[0])
    ax.set_ylabel(vset.measure_names[1] if len(vset.measure_names) > 1 else "")
    cov = (
        f"coverage {vset.archive['coverage']:.3f}"
        if vset.archive
        else f"set coverage {vset.coverage:.3f}"
    )
    ax.set_title(
        f"{vset.family.get('name')} validation set ({vset.method}, K={len(vset.thetas)}), {cov}",
        fontsize=9,
    )
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(path).with_name(f".{Path(path).name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def _theta_label(theta: Theta) -> str:
    vals = np.asarray(theta, float).reshape(-1)
    return ",".join(f"{v:g}" for v in vals)
