"""``--validation default`` is the set file a domain's family.yaml names, else the test set."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from utsd.domains.bitflip import BitFlipFamily
from utsd.domains.defaults import FamilyDefaults
from utsd.errors import UTSDError
from utsd.validation.qd import QDConfig
from utsd.validation.sets import ValidationSet, family_signature
from utsd.validation.store import resolve_validation, save_validation_set


def family_with(validation, folder):
    class Named(BitFlipFamily):
        def defaults(self):
            base = super().defaults()
            return dataclasses.replace(base, validation=validation, config_dir=folder)

    return Named()


def test_default_is_the_named_file_relative_to_the_config_folder(tmp_path):
    family = family_with("sets/vs.json", tmp_path)
    vset = ValidationSet(
        "uniform",
        [np.array([3.0]), np.array([9.0])],
        QDConfig(size=2, references=("ppo@0", "ppo@100")),
        0,
        family_signature(family),
        list(family.measure_names),
        [[0.0, 1.0]] * len(family.measure_names),
    )
    (tmp_path / "sets").mkdir()
    save_validation_set(vset, tmp_path / "sets" / "vs.json", family)
    got = resolve_validation(family, "default")
    assert [float(t[0]) for t in got] == [3.0, 9.0]


def test_without_the_key_default_is_the_test_set(tmp_path):
    family = family_with(None, tmp_path)
    got = resolve_validation(family, "default")
    assert [float(t[0]) for t in got] == list(range(1, 13))


def test_a_missing_or_bad_file_is_one_error_naming_it(tmp_path):
    with pytest.raises(UTSDError, match="nope.json"):
        resolve_validation(family_with("nope.json", tmp_path), "default")
    with pytest.raises(UTSDError, match="validation must be the path"):
        FamilyDefaults.from_mapping({"validation": [1, 2]}, "family.yaml")
