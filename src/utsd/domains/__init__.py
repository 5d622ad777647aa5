"""Environment families (the UPOMDP's Θ) and their registry."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from utsd.domains.base import EnvFamily, RolloutResult, Theta
from utsd.domains.bitflip import BitFlipFamily, bitflip_score
from utsd.domains.bitflip_vec import BitFlipEnv, BitFlipVecEnv
from utsd.domains.defaults import FamilyDefaults
from utsd.domains.lunar import LunarFamily
from utsd.domains.maze import MazeFamily
from utsd.errors import UTSDError
from utsd.runtime.memory import configure_heap
from utsd.runtime.registry import Registry

#: Families by name; ``package.module:Class`` also works wherever a domain is named.
FAMILIES: Registry[EnvFamily] = Registry("domain", allow_import=True)
FAMILIES.register("bitflip", BitFlipFamily)
FAMILIES.register("lunar", LunarFamily)
FAMILIES.register("minigrid", MazeFamily)

#: The domain of commands that are given none (``utsd demo``, ``utsd run``).
DEFAULT_DOMAIN = "bitflip"


def register_family(name: str, factory: Callable[..., EnvFamily]) -> None:
    """Make a user family available to the CLI and configs under ``name``."""
    FAMILIES.register(name, factory)


def make_family(name: str, **kwargs: Any) -> EnvFamily:
    """Build a family by registry name or by ``package.module:ClassName``, and set this
    process's C heap as the domain's settings say (``heap`` in its ``family.yaml``;
    :func:`~utsd.runtime.memory.configure_heap`)."""
    family = FAMILIES.make(name, **kwargs)
    if not isinstance(family, EnvFamily):
        raise UTSDError(f"domain {name!r} did not build an EnvFamily")
    configure_heap(family.defaults().heap.get("mmap_threshold"))
    return family


__all__ = [
    "EnvFamily",
    "FamilyDefaults",
    "RolloutResult",
    "Theta",
    "BitFlipEnv",
    "BitFlipFamily",
    "BitFlipVecEnv",
    "LunarFamily",
    "MazeFamily",
    "bitflip_score",
    "DEFAULT_DOMAIN",
    "FAMILIES",
    "register_family",
    "make_family",
]
