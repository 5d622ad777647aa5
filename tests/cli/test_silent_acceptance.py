"""Inputs that were silently accepted (item 10 of the second reliability sweep) and API calls
that raised something other than UTSDError (item 13): each is now one UTSDError naming the
value, before anything is written."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from utsd.cli import main
from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.experiments.design import load_teacher
from utsd.students import parse_spec

TINY = ["--budget", "64", "--horizon", "1", "--eval-episodes", "2", "--no-progress"]


def _one_line_error(result) -> str:
    assert result.exit_code != 0, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output
    return lines[0]


@pytest.mark.parametrize(
    "spec, needle",
    [("ppo:lr=1e-3,lr=5", "gives lr more than once"), ("ppo:learning_rate=1e-3,lr=5", "as lr")],
)
def test_a_spec_key_given_twice_is_refused(tmp_path, spec, needle):
    with pytest.raises(UTSDError, match=needle):
        parse_spec(spec)
    out = tmp_path / "out"
    line = _one_line_error(
        CliRunner().invoke(main, ["run", *TINY, "--student", spec, "--out", str(out)])
    )
    assert needle in line and not out.exists()


def test_a_yaml_key_given_twice_is_refused(tmp_path):
    config = tmp_path / "run.yaml"
    config.write_text("teacher: human\nseed: 1\nseed: 2\n")
    line = _one_line_error(
        CliRunner().invoke(
            main, ["run", *TINY, "--config", str(config), "--out", str(tmp_path / "o")]
        )
    )
    assert "'seed' is given more than once" in line and "line 3" in line
    spec = tmp_path / "student.yaml"
    spec.write_text("algo: ppo\nlr: 0.001\nlr: 5\n")
    with pytest.raises(UTSDError, match="more than once"):
        parse_spec(str(spec))


@pytest.mark.parametrize("scores", ["0_1", "1_000e-3", "1,,2", "0x1", "½"])
def test_design_scores_are_plain_numbers(tmp_path, scores):
    from utsd.cli.design import parse_scores

    with pytest.raises(UTSDError, match="is not a number"):
        parse_scores(scores)
    assert parse_scores("0.5, .25,1,1e-1,-2") == [0.5, 0.25, 1.0, 0.1, -2.0]


def test_design_cli_refuses_scores_with_digit_grouping(tmp_path):
    session = tmp_path / "s"
    assert CliRunner().invoke(main, ["design", "--session", str(session)]).exit_code == 0
    before = (session / "session.json").read_text()
    k = len(json.loads(before)["validation_set"])
    scores = ",".join(["0_1"] + ["0.1"] * (k - 1))
    line = _one_line_error(
        CliRunner().invoke(main, ["design", "--session", str(session), "--scores", scores])
    )
    assert "'0_1'" in line
    assert (session / "session.json").read_text() == before


def test_sequence_and_a_sequence_option_are_not_both_taken(tmp_path):
    out = tmp_path / "out"
    args = ["run", *TINY, "--teacher", "human", "--sequence", "1,2"]
    line = _one_line_error(
        CliRunner().invoke(main, [*args, "--teacher-option", "sequence=[3]", "--out", str(out)])
    )
    assert "give one" in line and not out.exists()


def test_tell_takes_a_flat_list_of_scores():
    session = load_teacher("human", domain="bitflip").start(seed=0)
    k = len(session.validation_set)
    if k % 2:
        pytest.skip("needs an even validation set")
    with pytest.raises(UTSDError, match=f"shape 2x{k // 2}"):
        session.tell(np.full((2, k // 2), 0.5))
    with pytest.raises(UTSDError, match="flat list"):
        session.tell([[0.5] * (k // 2), [0.5] * (k // 2)])
    with pytest.raises(UTSDError, match="flat list"):
        session.tell([[0.5], 0.5] + [0.5] * (k - 2))
    session.tell([0.1] * k)
    assert session.initial_scores == [0.1] * k


def test_a_negative_session_seed_is_a_utsd_error():
    with pytest.raises(UTSDError, match="seed=-1 must be a non-negative integer"):
        load_teacher("human", domain="bitflip").start(seed=-1)


def test_a_validation_set_whose_size_disagrees_is_corrupt(tmp_path):
    from utsd.validation.sets import build_validation_set
    from utsd.validation.store import load_validation_set, save_validation_set

    family = make_family("bitflip")
    vset = build_validation_set(family, "all", seed=0)
    path = tmp_path / "validation_set.json"
    save_validation_set(vset, path, family)
    data = json.loads(path.read_text())
    assert data["size"] == len(data["thetas"])
    data["size"] = len(data["thetas"]) + 3
    path.write_text(json.dumps(data))
    with pytest.raises(UTSDError, match=r"declares size \d+ but holds \d+ θ"):
        load_validation_set(path, family)


def test_fixed_search_never_names_a_best_longer_than_the_horizon():
    from utsd.experiments.fixed_search import (
        candidate_sequences,
        evaluate_candidates,
        fitting_candidates,
    )
    from utsd.students.population import load_population
    from utsd.teacher_mdp import TeacherMDPConfig

    family = make_family("bitflip")
    candidates = candidate_sequences(family)
    kept, left_out = fitting_candidates(candidates, 4)
    assert left_out > 0 and kept and all(len(c) <= 4 for c in kept)
    assert len(kept) + left_out == len(candidates)
    mdp = TeacherMDPConfig.for_family(family, {"horizon": 4})
    population = load_population(family, "train", None)
    with pytest.raises(UTSDError, match="more than the horizon H = 4"):
        evaluate_candidates(family, population, candidates, 1, mdp, [], progress=False)


def test_design_with_a_negative_seed_is_one_line(tmp_path):
    session = tmp_path / "s"
    line = _one_line_error(
        CliRunner().invoke(main, ["design", "--session", str(session), "--seed", "-1"])
    )
    assert "seed=-1 must be a non-negative integer" in line
    assert not (session / "session.json").exists()
