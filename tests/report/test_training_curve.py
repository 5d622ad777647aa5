"""A comparison's teacher trainings in the report: summary, curve and figure."""

import json
import warnings

import pytest

from utsd.report import figures
from utsd.report.training import training_curve, training_summary


def rows(n, start=0.0, step=0.0):
    return [
        {
            "episode": e,
            "return": -10.0 + e,
            "sequence_length": 12,
            "terminated": e % 2 == 0,
            "final_test_score": start + step * e,
            "wall_seconds": 1.5,
        }
        for e in range(n)
    ]


def test_curve_means_each_window_then_seeds_and_leaves_out_unfinished_windows():
    curve = training_curve([rows(32, 0.0, 0.01), rows(20, 0.5, 0.0)], window=16)
    assert curve["episodes"] == [16, 32] and curve["seeds"] == [2, 1]
    first = [sum(0.01 * e for e in range(16)) / 16, 0.5]  # each seed's mean over episodes 0-15
    assert curve["final_test_score_mean"][0] == pytest.approx(sum(first) / 2)
    assert curve["final_test_score_se"][0] == pytest.approx(abs(first[0] - first[1]) / 2)
    # the second window: only the seed that finished it, with no spread
    assert curve["final_test_score_mean"][1] == pytest.approx(
        sum(0.01 * e for e in range(16, 32)) / 16
    )
    assert curve["final_test_score_se"][1] == 0.0
    assert curve["terminated_mean"][0] == pytest.approx(0.5)
    assert curve["return_mean"][0] == pytest.approx((-10 + 7.5 + -10 + 7.5) / 2)


def test_summary_counts_episodes_in_all_and_per_seed_and_draws_the_curve(tmp_path):
    for name, n in (("seed0", 32), ("seed1", 16)):
        d = tmp_path / "train" / "meta" / name
        d.mkdir(parents=True)
        lines = [json.dumps(r) for r in rows(n, 0.2, 0.01)]
        (d / "metrics.jsonl").write_text("\n".join(lines) + '\n{"cut off')
    (tmp_path / "train" / "meta" / "seed2").mkdir()  # not started: no metrics
    summary = training_summary(str(tmp_path))
    meta = summary["meta"]
    assert meta["seeds"] == ["seed0", "seed1"]
    assert meta["episodes"] == 48 and meta["episodes_per_seed"] == [32, 16]
    assert meta["wall_seconds"] == pytest.approx(48 * 1.5)
    assert meta["curve"]["episodes"] == [16, 32] and meta["curve"]["seeds"] == [2, 1]
    path = figures.training_curves(summary, str(tmp_path / "fig" / "training.png"), "bitflip")
    assert (tmp_path / "fig" / "training.png").stat().st_size > 1000 and path.endswith(".png")


def test_only_trainings_with_a_curve_are_drawn_and_none_means_no_figure(tmp_path):
    """A training shorter than one window has no curve point: it is left out of the figure
    (no empty legend), and with only such trainings there is no figure to draw."""
    short = {"episodes": [], "seeds": []}
    full = training_curve([rows(32, 0.0, 0.01)], window=16)
    assert figures.drawable_trainings({"meta": {"curve": short}, "plr": {}}) == []
    with pytest.raises(ValueError, match="no training"):
        figures.training_curves({"meta": {"curve": short}}, str(tmp_path / "a.png"), "bitflip")
    both = {"meta": {"curve": full}, "single-task": {"curve": short}}
    assert figures.drawable_trainings(both) == ["meta"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # matplotlib warns on a legend with no labelled artist
        figures.training_curves(both, str(tmp_path / "b.png"), "bitflip")
    assert (tmp_path / "b.png").stat().st_size > 1000


def test_no_train_folder_means_no_trainings(tmp_path):
    assert training_summary(str(tmp_path)) == {}
