"""Environment families (the UPOMDP's Θ) and their registry."""

from __future__ import annotations

import importlib
from typing import Any, Callable

from utsd.domains.base import EnvFamily, RolloutResult, Theta, ThetaDummyVecEnv
from utsd.domains.bitflip import BitFlipEnv, BitFlipFamily, BitFlipVecEnv, bitflip_score
from utsd.errors import UTSDError, unknown_name

#: Registered families by name. ``register_family`` adds user families.
FAMILIES: dict[str, Callable[..., EnvFamily]] = {"bitflip": BitFlipFamily}


def register_family(name: str, factory: Callable[..., EnvFamily]) -> None:
    """Make a user family available to the CLI and configs under ``name``."""
    FAMILIES[name] = factory


def make_family(name: str, **kwargs: Any) -> EnvFamily:
    """Build a family by registry name or by ``package.module:ClassName``."""
    if ":" in name:
        module, _, attr = name.partition(":")
        try:
            factory = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise UTSDError(f"cannot import domain {name!r}: {exc}") from None
    elif name in FAMILIES:
        factory = FAMILIES[name]
    else:
        raise unknown_name("domain", name, list(FAMILIES))
    try:
        family = factory(**kwargs)
    except TypeError as exc:
        raise UTSDError(f"domain {name!r}: bad option ({exc})") from None
    if not isinstance(family, EnvFamily):
        raise UTSDError(f"domain {name!r} did not build an EnvFamily")
    return family


__all__ = [
    "EnvFamily", "RolloutResult", "Theta", "ThetaDummyVecEnv", "BitFlipEnv", "BitFlipFamily",
    "BitFlipVecEnv", "bitflip_score", "FAMILIES", "register_family", "make_family",
]
