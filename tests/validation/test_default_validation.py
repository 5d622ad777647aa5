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


def test_bitflip_default_is_its_stored_qd_set_and_other_settings_fall_back():
    family = BitFlipFamily()
    got = [family.theta_to_json(t) for t in resolve_validation(family, "default")]
    assert got == [1, 2, 5, 8, 10, 12]  # configs/bitflip/validation/, with m = 12 in it
    assert len(resolve_validation(family, "all")) == 12
    # the stored set is for the default family; n_bits = 6 gets its own test set
    small = BitFlipFamily(n_bits=6, max_steps=6)
    assert [small.theta_to_json(t) for t in small.default_validation_set()] == [1, 2, 3, 4, 5, 6]


def test_a_file_for_other_settings_is_not_used_as_a_default(tmp_path):
    family = family_with("vs.json", tmp_path)
    other = BitFlipFamily(n_bits=8, max_steps=8)
    vset = ValidationSet(
        "uniform",
        [np.array([2.0])],
        QDConfig(size=1, references=("ppo@0", "ppo@100")),
        0,
        family_signature(other),
        list(other.measure_names),
        [[0.0, 1.0]] * len(other.measure_names),
    )
    save_validation_set(vset, tmp_path / "vs.json", other)
    assert len(family.default_validation_set()) == 12  # the test set
    # given as a path, the same file is refused with one line naming what it was built for
    with pytest.raises(UTSDError, match="was built for bitflip"):
        resolve_validation(family, str(tmp_path / "vs.json"))
