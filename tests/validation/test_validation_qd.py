"""The QD validation set: MAP-Elites builder, set methods, persistence, CLI and run switch."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import perfect_policy, random_policy
from utsd.cli import main
from utsd.domains import BitFlipFamily, EnvFamily, make_family
from utsd.errors import UTSDError
from utsd.experiments.run import RunConfig, execute_run
from utsd.students import make_student, parse_spec
from utsd.teacher_mdp import TeacherMDP, TeacherMDPConfig
from utsd.validation.plot import plot_archive
from utsd.validation.qd import QDConfig, informativeness, select_elites, solutions_to_thetas
from utsd.validation.references import ReferenceSpec, parse_references
from utsd.validation.sets import all_thetas, build_validation_set, uniform_thetas
from utsd.validation.store import (
    cached_validation_set,
    load_validation_set,
    resolve_validation,
    save_validation_set,
)

#: Small real reference students: an untrained PPO, a briefly trained PPO and DQN.
SMALL = QDConfig(
    size=5,
    iterations=12,
    batch_size=6,
    episodes=10,
    chunk=512,
    references=("ppo@0", "ppo@2048", "dqn@1500"),
    difficulty=False,  # the family's own measures (test_difficulty_measure.py adds the other)
)
TINY_STUDENT = "ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1"


@pytest.fixture(scope="module")
def family():
    return make_family("bitflip")


@pytest.fixture(scope="module")
def qd_set(family):
    return build_validation_set(family, "qd", SMALL, seed=3)


# ----------------------------------------------------------------- pure parts
def test_informativeness_is_the_spread_of_reference_scores():
    scores = np.array([[0.0, 1.0, 0.2], [1.0, 1.0, 0.2]])  # (policies, θ)
    assert informativeness(scores) == pytest.approx([0.5, 0.0, 0.0])


def test_solutions_are_clipped_and_rounded_for_integer_families(family):
    thetas = solutions_to_thetas(family, np.array([[-3.0], [1.4], [6.5001], [12.6], [40.0]]))
    assert thetas.ravel().tolist() == [1.0, 1.0, 7.0, 12.0, 12.0]


def test_select_elites_deduplicates_keeps_extremes_and_sorts_by_theta():
    thetas = np.array([[5.0], [1.0], [5.0], [12.0], [3.0], [8.0]])
    objective = np.array([0.1, 0.2, 0.4, 0.0, 0.3, 0.35])
    measures = np.array([[0.5, 0.5], [0.1, 0.1], [0.5, 0.5], [0.95, 0.3], [0.3, 0.2], [0.7, 0.25]])
    bounds = [(0.0, 1.0), (0.0, 1.0)]
    every = select_elites(thetas, objective, measures, 10, bounds)
    assert thetas[every].ravel().tolist() == [1.0, 3.0, 5.0, 8.0, 12.0]
    assert objective[every][2] == 0.4  # the duplicated θ keeps its most informative copy
    three = select_elites(thetas, objective, measures, 3, bounds)
    # farthest-point from the most informative elite (θ=5) picks both behavioural extremes
    assert thetas[three].ravel().tolist() == [1.0, 5.0, 12.0]


def test_reference_specs_parse_and_reject_bad_input():
    assert ReferenceSpec.parse("dqn:lr=5e-4@8000") == ReferenceSpec("dqn:lr=5e-4", 8000)
    for bad in ("ppo", "@100", "ppo@ten", "ppo@-5"):
        with pytest.raises(UTSDError):
            ReferenceSpec.parse(bad)
    with pytest.raises(UTSDError, match="at least two"):
        parse_references(["ppo@0"])


def test_config_rejects_bad_values():
    with pytest.raises(UTSDError, match="size"):
        QDConfig(size=0)
    with pytest.raises(UTSDError, match="sigma"):
        QDConfig(sigma=0.0)
    with pytest.raises(UTSDError, match="unknown validation-set key"):
        QDConfig.from_dict({"sizes": 3})


def test_uniform_and_all_sets(family):
    assert [int(t[0]) for t in uniform_thetas(family, 6)] == [1, 3, 5, 8, 10, 12]
    assert [int(t[0]) for t in all_thetas(family)] == list(range(1, 13))


# ----------------------------------------------------------------- the QD builder (real runs)
def test_coverage_and_qd_score_are_reported_and_rise(qd_set):
    history = qd_set.archive["history"]
    assert len(history) == SMALL.iterations
    cov = [h["coverage"] for h in history]
    qd = [h["qd_score"] for h in history]
    assert all(b >= a for a, b in zip(cov, cov[1:]))
    assert all(b >= a - 1e-12 for a, b in zip(qd, qd[1:]))
    assert cov[-1] > cov[0] and qd[-1] > qd[0]
    assert qd_set.archive["coverage"] == cov[-1] and qd_set.archive["qd_score"] == qd[-1]
    assert 0.0 < qd_set.coverage <= qd_set.archive["coverage"]


def test_set_is_distinct_integer_thetas_with_measures_in_range(family, qd_set):
    ms = [int(t[0]) for t in qd_set.thetas]
    assert 2 <= len(ms) <= SMALL.size
    assert ms == sorted(set(ms)) and all(1 <= m <= 12 for m in ms)
    for arr in (np.asarray(qd_set.measures), np.asarray(qd_set.archive["measures"])):
        assert arr.shape[1] == 2
        assert np.all(arr >= 0.0) and np.all(arr <= 1.0)
    assert np.all((qd_set.objective >= 0.0) & (qd_set.objective <= 0.5))
    # the set's cells are archive elites: same θ, same measures and objective
    arc = dict(zip(qd_set.archive["thetas"], qd_set.archive["objective"]))
    assert all(arc[m] == pytest.approx(o) for m, o in zip(ms, qd_set.objective))


def test_set_is_deterministic_for_a_seed(family, qd_set):
    again = build_validation_set(family, "qd", SMALL, seed=3)
    assert [t.tolist() for t in again.thetas] == [t.tolist() for t in qd_set.thetas]
    np.testing.assert_array_equal(again.measures, qd_set.measures)
    assert again.archive["history"] == qd_set.archive["history"]


def test_encoding_has_the_sets_length_and_lies_in_unit_interval(family, qd_set):
    spec = parse_spec(TINY_STUDENT, family.student_defaults)
    mdp = TeacherMDP(
        family,
        lambda s: make_student(family, spec.with_seed(s)),
        qd_set.thetas,
        TeacherMDPConfig(budget=64, horizon=1, eval_episodes=5, track_test=False),
    )
    obs, _ = mdp.reset(seed=0)
    obs2, reward, *_ = mdp.step(family.encode(qd_set.thetas[0]))
    for enc in (obs, obs2):
        assert enc.shape == (len(qd_set.thetas),)
        assert np.all((enc >= 0.0) & (enc <= 1.0))
    assert reward == pytest.approx(float(np.mean(obs2)) - 1.0 - mdp.config.step_cost)


def test_perfect_policy_scores_one_and_random_policy_scores_low(family, qd_set):
    perfect = family.score(family.rollout(perfect_policy(), qd_set.thetas, 50, seed=1))
    assert np.all(perfect == 1.0)
    rand = family.score(family.rollout(random_policy(seed=2), qd_set.thetas, 50, seed=1))
    assert rand.mean() < 0.3


# ----------------------------------------------------------------- persistence
def test_save_load_round_trip_and_heatmap(tmp_path, family, qd_set):
    path = tmp_path / "validation_set.json"
    save_validation_set(qd_set, path, family)
    loaded = load_validation_set(tmp_path, family)  # a directory holding the file works too
    assert [t.tolist() for t in loaded.thetas] == [t.tolist() for t in qd_set.thetas]
    np.testing.assert_allclose(loaded.measures, qd_set.measures)
    assert loaded.config == SMALL and loaded.seed == 3 and loaded.method == "qd"
    data = json.loads(path.read_text())
    for key in ("thetas", "measures", "objective", "coverage", "qd_score", "config", "seed"):
        assert key in data
    plot_archive(loaded, tmp_path / "archive.png")
    assert (tmp_path / "archive.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_corrupt_or_mismatched_files_raise_clear_errors(tmp_path, family, qd_set):
    path = tmp_path / "validation_set.json"
    save_validation_set(qd_set, path, family)
    good = json.loads(path.read_text())
    path.write_text(path.read_text()[:40])
    with pytest.raises(UTSDError, match="corrupt"):
        load_validation_set(path, family)
    path.write_text(json.dumps({**good, "thetas": [3, 99]}))
    with pytest.raises(UTSDError, match="corrupt.*outside the range"):
        load_validation_set(path, family)
    path.write_text(json.dumps({**good, "measures": [[0.1, 0.2]]}))
    with pytest.raises(UTSDError, match="measures have shape"):
        load_validation_set(path, family)
    path.write_text(json.dumps({k: v for k, v in good.items() if k != "config"}))
    with pytest.raises(UTSDError, match="corrupt"):
        load_validation_set(path, family)
    path.write_text(json.dumps({**good, "measure_names": ["fuel", "time"]}))
    with pytest.raises(UTSDError, match="now measures"):
        load_validation_set(path, family)
    path.write_text(json.dumps({**good, "config": {**good["config"], "size": -1}}))
    with pytest.raises(UTSDError, match="corrupt.*size"):
        load_validation_set(path, family)
    path.write_text(json.dumps({"hello": 1}))
    with pytest.raises(UTSDError, match="not a utsd validation set"):
        load_validation_set(path, family)
    path.write_text(json.dumps(good))
    with pytest.raises(UTSDError, match="built for bitflip.*n_bits=12.*n_bits=8"):
        load_validation_set(path, make_family("bitflip", n_bits=8))
    with pytest.raises(UTSDError, match="does not exist"):
        load_validation_set(tmp_path / "missing.json", family)


def test_cache_is_keyed_by_config_and_rebuilds_a_corrupt_entry(tmp_path, family):
    config = QDConfig(
        size=3, iterations=3, batch_size=4, episodes=5, references=("ppo@0", "ppo@512")
    )
    first = cached_validation_set(family, "qd", config, seed=1, cache_dir=tmp_path)
    files = list(tmp_path.glob("bitflip-qd-*.json"))
    assert len(files) == 1
    stamp = files[0].stat().st_mtime_ns
    second = cached_validation_set(family, "qd", config, seed=1, cache_dir=tmp_path)
    assert files[0].stat().st_mtime_ns == stamp  # loaded, not rebuilt
    assert [t.tolist() for t in second.thetas] == [t.tolist() for t in first.thetas]
    cached_validation_set(family, "qd", config, seed=2, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("bitflip-qd-*.json"))) == 2
    files[0].write_text("{ not json")
    third = cached_validation_set(family, "qd", config, seed=1, cache_dir=tmp_path)
    assert [t.tolist() for t in third.thetas] == [t.tolist() for t in first.thetas]


class GenericMeasuresBitFlip(BitFlipFamily):
    """Bit-Flipping with the base class's behaviour measures (success rate, normalized score)."""

    measure_names = EnvFamily.measure_names
    behavior = EnvFamily.behavior


class LengthOnlyBitFlip(BitFlipFamily):
    """Bit-Flipping described by one measure, episode length."""

    measure_names = ("episode length / max_steps",)

    def behavior(self, result):
        return BitFlipFamily.behavior(self, result)[:, :1]


@pytest.mark.parametrize("cls", [GenericMeasuresBitFlip, LengthOnlyBitFlip])
def test_other_measure_sets_build_and_plot(tmp_path, cls):
    fam = cls()
    config = QDConfig(
        size=4,
        iterations=4,
        batch_size=4,
        episodes=5,
        references=("ppo@0", "ppo@512"),
        difficulty=False,
    )
    vset = build_validation_set(fam, "qd", config, seed=0)
    assert np.asarray(vset.measures).shape == (len(vset.thetas), len(fam.measure_names))
    assert np.all((vset.measures >= 0.0) & (vset.measures <= 1.0))
    assert vset.archive["history"][-1]["coverage"] > 0.0
    plot_archive(vset, tmp_path / "archive.png")
    assert (tmp_path / "archive.png").stat().st_size > 1000


# ----------------------------------------------------------------- CLI and the run switch
def test_cli_writes_json_and_png_and_refuses_to_overwrite(tmp_path):
    out = tmp_path / "vs"
    args = [
        "validation-set",
        "--domain",
        "bitflip",
        "--out",
        str(out),
        "--method",
        "qd",
        "--size",
        "4",
        "--iterations",
        "4",
        "--batch-size",
        "4",
        "--episodes",
        "5",
        "--reference",
        "ppo@0",
        "--reference",
        "ppo@512",
        "--seed",
        "5",
        "--no-difficulty",
        "--no-progress",
    ]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    data = json.loads((out / "validation_set.json").read_text())
    assert data["method"] == "qd" and data["seed"] == 5 and 1 <= data["size"] <= 4
    assert len(data["archive"]["history"]) == 4
    assert (out / "archive.png").stat().st_size > 1000
    assert "coverage" in result.output and "QD-score" in result.output
    again = CliRunner().invoke(main, args)
    assert again.exit_code == 2 and "--overwrite" in again.output
    bad = CliRunner().invoke(main, args[:-1] + ["--grid", "10x10x10", "--overwrite"])
    assert bad.exit_code == 2 and "behaviour measure" in bad.output


def test_cli_uniform_set_is_described_in_the_same_grid(tmp_path):
    out = tmp_path / "uni"
    result = CliRunner().invoke(
        main,
        [
            "validation-set",
            "--out",
            str(out),
            "--method",
            "uniform",
            "--size",
            "4",
            "--episodes",
            "5",
            "--reference",
            "ppo@0",
            "--reference",
            "ppo@512",
            "--no-progress",
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads((out / "validation_set.json").read_text())
    assert data["thetas"] == [1, 5, 8, 12] and data["archive"] is None
    assert len(data["measures"]) == 4 and 0.0 < data["coverage"] <= 1.0
    assert (out / "archive.png").exists()


def test_run_uses_a_validation_set_file_and_rejects_bad_values(tmp_path, family, qd_set):
    save_validation_set(qd_set, tmp_path / "validation_set.json", family)
    assert [t.tolist() for t in resolve_validation(family, str(tmp_path))] == [
        t.tolist() for t in qd_set.thetas
    ]
    assert len(resolve_validation(family, "all")) == 12
    config = RunConfig(
        student=TINY_STUDENT,
        validation=str(tmp_path / "validation_set.json"),
        mdp={"budget": 64, "horizon": 2, "eval_episodes": 5},
    )
    summary = execute_run(config, str(tmp_path / "run"), progress=False)
    assert summary["validation_set"] == [int(t[0]) for t in qd_set.thetas]
    assert len(summary["validation_encoding"]) == len(qd_set.thetas)
    for bad in ("grid", str(tmp_path / "nope.json")):
        with pytest.raises(UTSDError, match="validation"):
            RunConfig(validation=bad).resolve()


@pytest.mark.slow
def test_default_bitflip_set_is_built_once_and_cached_for_runs(tmp_path, monkeypatch, family):
    """The default builder (about a minute): spans easy to hard tasks, and runs share it."""
    monkeypatch.setenv("UTSD_CACHE_DIR", str(tmp_path))
    thetas = resolve_validation(family, "qd")
    ms = [int(t[0]) for t in thetas]
    assert len(ms) == QDConfig().size and ms[0] == 1 and ms[-1] >= 9
    (cached,) = (tmp_path / "validation_sets").glob("bitflip-qd-*.json")
    vset = load_validation_set(cached, family)
    history = vset.archive["history"]
    assert history[-1]["coverage"] > history[0]["coverage"]
    assert history[-1]["qd_score"] > history[0]["qd_score"]
    stamp = cached.stat().st_mtime_ns
    assert [int(t[0]) for t in resolve_validation(family, "qd")] == ms
    assert cached.stat().st_mtime_ns == stamp
