"""The QD builder's difficulty measure (the best reference score on θ, ``--difficulty``)."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import perfect_policy, random_policy
from utsd.cli import main
from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.validation.qd import (
    BEST_SCORE,
    QDConfig,
    ReferenceEvaluator,
    best_reference_score,
    make_archive,
    measure_space,
)
from utsd.validation.sets import build_validation_set
from utsd.validation.store import cache_key, load_validation_set, save_validation_set


@pytest.fixture(scope="module")
def family():
    return make_family("bitflip")


def test_best_reference_score_is_the_highest_score_per_theta():
    scores = np.array([[0.0, 0.5, 0.2], [0.9, 0.1, 0.2], [0.3, 0.4, 0.0]])  # (policies, θ)
    assert best_reference_score(scores) == pytest.approx([0.9, 0.5, 0.2])


def test_measure_space_adds_one_unit_measure_only_when_asked(family):
    names, bounds = measure_space(family, QDConfig())
    assert names == list(family.measure_names) and len(bounds) == len(names)
    names, bounds = measure_space(family, QDConfig(difficulty=True))
    assert names == [*family.measure_names, BEST_SCORE]
    assert bounds[-1] == (0.0, 1.0)
    with pytest.raises(UTSDError, match="3 behaviour measure"):
        make_archive(family, QDConfig(difficulty=True, grid=(10, 10)), seed=0)
    assert make_archive(family, QDConfig(difficulty=True), seed=0).cells == 1000


def test_config_without_the_measure_keeps_its_dict_and_cache_key(family):
    plain = QDConfig(references=("ppo@0", "dqn@100"))
    assert "difficulty" not in plain.to_dict()  # sets built before the option keep their keys
    hard = QDConfig(references=("ppo@0", "dqn@100"), difficulty=True)
    assert QDConfig.from_dict(hard.to_dict()) == hard
    assert QDConfig.from_dict(plain.to_dict()).difficulty is False  # stored: resolved
    assert cache_key(family, "qd", plain, 0) != cache_key(family, "qd", hard, 0)
    with pytest.raises(UTSDError, match="difficulty"):
        QDConfig(difficulty="yes")


def test_evaluator_appends_the_best_score_of_real_rollouts(family):
    def policies():  # the random policy draws from its own generator: one fresh copy each
        return [random_policy(family.n_bits, seed=1), perfect_policy(family.n_bits)]

    thetas = np.array([[1.0], [6.0], [12.0]])
    plain = ReferenceEvaluator(family, policies(), episodes=8, eval_seed=5)
    hard = ReferenceEvaluator(family, policies(), episodes=8, eval_seed=5, difficulty=True)
    objective, measures, scores = hard(thetas)
    objective0, measures0, scores0 = plain(thetas)
    assert measures.shape == (3, len(family.measure_names) + 1)
    np.testing.assert_array_equal(measures[:, :-1], measures0)  # the family's, unchanged
    np.testing.assert_array_equal(objective, objective0)
    np.testing.assert_array_equal(measures[:, -1], scores.max(axis=0))
    assert measures[:, -1] == pytest.approx(1.0)  # the perfect reference solves every m


def test_a_set_built_with_the_measure_round_trips_and_names_it(tmp_path, family):
    config = QDConfig(
        size=4,
        iterations=6,
        batch_size=6,
        episodes=6,
        references=("ppo@0", "dqn@1500"),
        chunk=500,
        difficulty=True,
    )
    policies = [random_policy(family.n_bits, seed=2), perfect_policy(family.n_bits)]
    vset = build_validation_set(family, "qd", config, seed=1, policies=policies)
    assert vset.measure_names[-1] == BEST_SCORE and vset.measures.shape[1] == 3
    assert all(len(m) == 3 for m in vset.archive["measures"])
    path = tmp_path / "validation_set.json"
    save_validation_set(vset, path, family)
    back = load_validation_set(path, family)
    assert back.config.difficulty and back.thetas == vset.thetas
    # a file whose names do not match its own config is refused with one line
    data = json.loads(path.read_text())
    data["config"].pop("difficulty")
    path.write_text(json.dumps(data))
    with pytest.raises(UTSDError, match="rebuild it with `utsd validation-set`"):
        load_validation_set(path, family)


def test_cli_help_shows_the_flag_and_its_default():
    out = CliRunner().invoke(main, ["validation-set", "--help"]).output
    assert "--difficulty / --no-difficulty" in out
    assert "best reference score" in out and "default: the domain's" in out


def test_the_domain_decides_where_the_config_leaves_it_open(family):
    assert QDConfig().for_family(family).difficulty is True  # qd: in bitflip's family.yaml
    assert QDConfig(difficulty=False).for_family(family).difficulty is False
    assert QDConfig().for_family(make_family("minigrid")).difficulty is False
    from utsd.domains.defaults import FamilyDefaults

    assert FamilyDefaults.from_mapping({"qd": {"difficulty": True}}, "f.yaml").qd == {
        "difficulty": True
    }
    for bad in ({"difficulty": "yes"}, {"cells": 3}):
        with pytest.raises(UTSDError, match="qd takes difficulty"):
            FamilyDefaults.from_mapping({"qd": bad}, "f.yaml")
