"""Config files: YAML mappings loaded into dataclasses, unknown keys rejected by name."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from typing import Any, TypeVar

import yaml

from utsd.errors import UTSDError

T = TypeVar("T")


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, except that a key given twice in one mapping is an error (the
    last one would silently win: ``seed: 1`` then ``seed: 2`` ran with seed 2)."""


def _unique_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> Any:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":  # ``<<: *anchor``: merged below
            continue
        key = loader.construct_object(key_node, deep=True)
        try:
            twice = key in seen
            seen.add(key)
        except TypeError:  # an unhashable key: the constructor below names it
            continue
        if twice:
            raise yaml.constructor.ConstructorError(
                None, None, f"key {key!r} is given more than once", key_node.start_mark
            )
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _unique_mapping)


def load_yaml(stream: Any) -> Any:
    """``yaml.safe_load``, refusing a key given twice in one mapping (a ``yaml.YAMLError``)."""
    return yaml.load(stream, Loader=_UniqueKeyLoader)  # noqa: S506 (a SafeLoader subclass)


def load_yaml_mapping(path: str | os.PathLike, what: str = "config file") -> dict[str, Any]:
    """The mapping a YAML file holds, with a clear error if it is missing, invalid or not one."""
    if not os.path.isfile(path):
        raise UTSDError(f"{what} {path} does not exist")
    with open(path) as fh:
        try:
            data = load_yaml(fh) or {}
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
