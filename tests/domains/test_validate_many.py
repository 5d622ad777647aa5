"""``EnvFamily.validate_many``: the same θ and the same errors as ``validate`` θ by θ."""

from __future__ import annotations

import numpy as np
import pytest

from utsd.domains.bitflip import BitFlipFamily
from utsd.domains.lunar import LunarFamily
from utsd.errors import UTSDError


@pytest.mark.parametrize(
    "family, thetas",
    [
        (BitFlipFamily(), [1, 2.0, np.array([12.0]), [7]]),
        (LunarFamily(), [np.array([10.0, 1.0]), [18, 6], (13.5, 2.25)]),
        (LunarFamily(), [[8.0, 0.0], [22.0, 8.0]]),  # the wider range of test θ
    ],
)
def test_validate_many_equals_validate_one_by_one(family, thetas):
    many = family.validate_many(thetas, bounds="any")
    one = [family.validate(t, bounds="any") for t in thetas]
    assert len(many) == len(one)
    for a, b in zip(many, one):
        assert a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b)


@pytest.mark.parametrize(
    "family, thetas, bounds",
    [
        (BitFlipFamily(), [1, 13], "teacher"),
        (BitFlipFamily(), [1, 2.5], "any"),
        (BitFlipFamily(), [1, float("nan")], "any"),
        (LunarFamily(), [[10.0, 1.0], [30.0, 1.0]], "any"),
        (LunarFamily(), [[10.0, 1.0], [10.0]], "any"),
        (LunarFamily(), [[10.0, 1.0], "x"], "any"),
    ],
)
def test_validate_many_raises_what_validate_raises(family, thetas, bounds):
    with pytest.raises(UTSDError) as many:
        family.validate_many(thetas, bounds=bounds)
    with pytest.raises(UTSDError) as one:
        for t in thetas:
            family.validate(t, bounds=bounds)
    assert str(many.value) == str(one.value)
