"""The fixed-best baseline: the documented candidates, a real lockstep search that resumes to
the same result, and the frozen teacher."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from utsd.cli import main
from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.experiments.fixed_search import candidate_indices, evaluate_candidates
from utsd.students import parse_spec
from utsd.students.population import Population
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import make_teacher


def test_candidates_are_unique_runs_to_the_target_and_include_the_obvious_ones():
    seqs = candidate_indices(12)
    assert len(seqs) == 51 == len({tuple(s) for s in seqs})
    assert all(s[-1] == 11 and s == sorted(s) for s in seqs)
    for expected in (
        list(range(12)),
        [11],
        [0, 1, 3, 7, 11],
        [1, 3, 7, 11],
        [0, 0, 1, 1] + [i for i in range(2, 12) for _ in range(2)],
    ):
        assert expected in seqs


@pytest.fixture
def tiny():
    family = make_family("bitflip")
    members = tuple(
        parse_spec(s, family.student_defaults) for s in ("ppo:net=16x16", "ppo:lr=5e-4")
    )
    population = Population("tiny", members, (1.0, 1.0))
    mdp = TeacherMDPConfig.for_family(family, {"budget": 64, "horizon": 3, "eval_episodes": 3})
    candidates = [[np.array([1.0]), np.array([2.0])], [np.array([12.0])]]
    return family, population, mdp, candidates, family.test_set()


def test_search_scores_every_candidate_and_resumes_to_the_same_result(tiny, tmp_path):
    family, population, mdp, candidates, val = tiny
    partial = tmp_path / "search.partial"
    first = evaluate_candidates(family, population, candidates, 2, mdp, val, partial=partial,
                                progress=False)  # fmt: skip
    assert [r.sequence for r in first] == [[1, 2], [12]]
    for r in first:
        assert 1 <= r.mean_length <= 3 and 0 <= r.competent_fraction <= 1
        assert r.mean_return <= 0 and 0 <= r.final_test_mean <= 1
    kept = json.loads(partial.read_text())
    assert set(kept["members"]) == {"0", "1"}
    del kept["members"]["1"]  # interrupted before the second member finished
    partial.write_text(json.dumps(kept))
    again = evaluate_candidates(family, population, candidates, 2, mdp, val, partial=partial,
                                progress=False)  # fmt: skip
    assert again == first
    other = evaluate_candidates(family, population, candidates, 2, mdp, val, seed=1,
                                partial=partial, progress=False)  # fmt: skip
    assert other != first  # the seed matters, and a stale partial file is not reused


def test_fixed_best_teacher_replays_the_frozen_sequence_or_says_where_to_get_one(tiny):
    family = tiny[0]
    teacher = make_teacher("fixed-best", family, sequence=[1, 4, 12])
    assert [int(t[0]) for t in teacher.sequence] == [1, 4, 12]

    class NoneFrozen(type(family)):
        def defaults(self):
            from utsd.domains.defaults import FamilyDefaults

            return FamilyDefaults()

    with pytest.raises(UTSDError, match="utsd fixed-search --domain bitflip"):
        make_teacher("fixed-best", NoneFrozen())


def test_cli_refuses_to_replace_an_earlier_search(tmp_path):
    out = tmp_path / "search.json"
    out.write_text("{}")
    result = CliRunner().invoke(main, ["fixed-search", "--out", str(out)])
    assert result.exit_code == 2 and "--overwrite" in result.output
    assert out.read_text() == "{}"
