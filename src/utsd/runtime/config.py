"""Config files: YAML mappings loaded into dataclasses, unknown keys rejected by name."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from typing import Any, TypeVar

import yaml

from utsd.errors import UTSDError

T = TypeVar("T")


def load_yaml_mapping(path: str | os.PathLike, what: str = "config file") -> dict[str, Any]:
    """The mapping a YAML file holds, with a clear error if it is missing, invalid or not one."""
    if not os.path.isfile(path):
        raise UTSDError(f"{what} {path} does not exist")
    with open(path) as fh:
        try:
            data = yaml.safe_load(fh) or {}
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
            problem = getattr(exc, "problem", None) or "cannot parse"
            raise UTSDError(f"{what} {path} is not valid YAML{where}: {problem}") from None
    if not isinstance(data, Mapping):
        raise UTSDError(f"{what} {path} must hold a mapping")
    return dict(data)


def dataclass_from_mapping(cls: type[T], data: Mapping[str, Any], source: str = "config") -> T:
    """``cls(**data)`` for a dataclass: unknown keys are named in the error, and fields whose
    default is a mapping must be given as mappings (``None`` meaning empty)."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise UTSDError(
            f"{source}: unknown key(s) {', '.join(unknown)}; valid keys: "
            f"{', '.join(sorted(fields))}"
        )
    clean: dict[str, Any] = {}
    for key, val in data.items():
        f = fields[key]
        if f.default_factory is dict:  # type: ignore[comparison-overlap]
            if not isinstance(val or {}, Mapping):
                raise UTSDError(f"{source}: {key} must be a mapping")
            val = dict(val or {})
        clean[key] = val
    return cls(**clean)
