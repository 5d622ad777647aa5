"""Population splits: the stress students are new, trainable, and asked for by name."""

from __future__ import annotations

import pytest

from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.students import check_student
from utsd.students.population import load_population


def keys(population):
    return {spec.with_seed(0).to_string() for spec in population.members}


def test_bitflip_stress_students_are_outside_training_and_held_out_and_batchable():
    family = make_family("bitflip")
    stress = load_population(family, "stress")
    assert len(stress.members) == 6
    assert not keys(stress) & (
        keys(load_population(family, "train")) | keys(load_population(family, "heldout"))
    )
    for spec in stress.members:
        check_student(family, spec, "batched")
    lrs = {spec.lr for spec in stress.members}
    assert 1e-4 in lrs and 1e-2 in lrs


def test_a_population_without_a_stress_list_says_so(tmp_path):
    path = tmp_path / "two.yaml"
    path.write_text("train: [{algo: ppo}]\nheldout: [{algo: a2c}]\n")
    with pytest.raises(UTSDError, match="needs a 'stress' list"):
        load_population(make_family("bitflip"), "stress", str(path))
