"""The comparison figures say what they show: sequence ends marked, titles that do not overlap."""

from __future__ import annotations

import numpy as np
import pytest

from utsd.errors import UTSDError
from utsd.report import figures
from utsd.report.aggregate import aggregate

H = 6


def run(teacher, seed, length, terminated=True):
    scores = list(np.linspace(0.2, 1.0, length))
    return {
        "teacher": teacher,
        "seed": seed,
        "student_label": "ppo",
        "student": "ppo",
        "sequence_length": length,
        "terminated": terminated,
        "final_test_score": scores[-1],
        "initial_test_score": 0.1,
        "test_scores": scores,
        "sequence": list(range(length)),
        "horizon": H,
        "run_dir": f"runs/{teacher}-{seed}",
    }


@pytest.fixture
def stats():
    runs = [run("meta", 0, 2), run("meta", 1, 4), run("meta", 2, 4)]
    runs += [run("human", s, H, terminated=False) for s in range(3)]
    return aggregate(runs, H)


def test_sequence_ends_are_counted_per_step(stats):
    assert stats["meta"]["sequence_end_counts"] == [0, 0, 1, 0, 2, 0, 0]
    assert stats["human"]["sequence_end_counts"] == [0] * H + [3]


def test_adaptation_figure_marks_each_end_and_dashes_the_held_part(stats):
    fig = figures.adaptation_figure(stats, "toy")
    ax = fig.axes[0]
    marked = [c.get_offsets()[:, 0].tolist() for c in ax.collections if len(c.get_offsets())]
    assert [2.0, 4.0] in marked and [6.0] in marked
    dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    # meta's last sequence ended at step 4: steps 4..6 hold scores; human's at H: none held
    assert sorted(list(ln.get_xdata()) for ln in dashed if len(ln.get_xdata())) == [[4, 5, 6], [6]]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("ended" in t for t in labels) and any("held" in t for t in labels)


@pytest.mark.parametrize("teachers", [1, 2, 3, 9])
def test_aggregate_titles_do_not_overlap(teachers):
    names = ["meta", "human", "dr", "plr", "accel", "paired", "minimax", "single-task", "fixed"]
    intervals = {
        n: {
            "iqm": 0.8,
            "iqm_low": 0.7,
            "iqm_high": 0.9,
            "optimality_gap": 0.2,
            "optimality_gap_low": 0.1,
            "optimality_gap_high": 0.3,
        }
        for n in names[:teachers]
    }
    fig = figures.aggregate_figure(intervals, "toy")
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = [fig._suptitle.get_window_extent(renderer)]
    boxes += [ax.title.get_window_extent(renderer) for ax in fig.axes]
    boxes += [ax.get_window_extent(renderer) for ax in fig.axes]
    for i, a in enumerate(boxes):
        for j, b in enumerate(boxes[i + 1 :], i + 1):
            assert not a.overlaps(b), f"{teachers} teachers: boxes {i} and {j} overlap"


def test_families_that_draw_get_environment_and_sequence_pictures(tmp_path):
    from utsd.domains import make_family

    maze, bits = make_family("minigrid"), make_family("bitflip")
    assert maze.can_draw and not bits.can_draw
    with pytest.raises(UTSDError, match="does not draw"):
        bits.draw_theta(np.array([3.0]), None)
    runs = [dict(run("dr", s, 3), sequence=[[5], [17], [120]], domain="minigrid") for s in range(2)]
    stats = aggregate(runs, H)
    path = figures.sequence_pictures(stats, maze, str(tmp_path / "seq.png"), "minigrid")
    env = figures.environment_pictures(maze, [[0], [7]], str(tmp_path / "env.png"), "minigrid")
    fig = figures.theta_pictures(maze, {"dr": [[5], [17], [120]], "test": [[186]]}, "t")
    images = [ax for ax in fig.axes if ax.images]
    assert len(images) == 4  # three mazes and one test maze; the empty cells are turned off
    maze_image = images[0].images[0].get_array()
    walls = maze.maze(np.array([5.0]))["walls"]
    assert (maze_image[1:-1, 1:-1, 0] == 0.25).sum() == walls.sum()  # interior walls drawn
    assert images[0].get_title().startswith("#5 ")
    import os

    assert os.path.getsize(path) > 0 and os.path.getsize(env) > 0


def test_a_minigrid_report_shows_the_mazes_and_a_bitflip_report_does_not(tmp_path):
    import json

    from utsd.report.build import build_report

    for domain, sequence in (("minigrid", [[5], [17], [120]]), ("bitflip", [1, 4, 12])):
        root = tmp_path / domain
        for teacher in ("human", "dr"):
            for seed in range(2):
                rd = root / "runs" / teacher / f"seed{seed}" / "0-ppo"
                rd.mkdir(parents=True)
                summary = dict(run(teacher, seed, 3), sequence=sequence, domain=domain)
                summary["run_dir"] = str(rd)
                (rd / "summary.json").write_text(json.dumps(summary))
        results = build_report(str(root), reps=50)
        report = (root / "report.md").read_text()
        drawn = {"environments", "sequences"} <= set(results["figures"])
        assert drawn == (domain == "minigrid")
        assert ("A typical sequence of each teacher" in report) == (domain == "minigrid")
