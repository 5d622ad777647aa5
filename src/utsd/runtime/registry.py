"""Registries: name → factory maps for the extension points (families, student backends,
teachers), with the known names listed in ``--help`` and in every unknown-name error."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator
from typing import Any, Generic, TypeVar

from utsd.errors import UTSDError, unknown_name

T = TypeVar("T")


class Registry(Generic[T]):
    """Factories of one kind of thing by name.

    ``make(name, ...)`` calls the factory; a name written ``package.module:Attr`` is imported
    instead (user extensions without a registry line) where ``allow_import`` is set.
    """

    def __init__(self, kind: str, allow_import: bool = False):
        self.kind = kind
        self.allow_import = allow_import
        self._factories: dict[str, Callable[..., T]] = {}

    def register(self, name: str, factory: Callable[..., T]) -> Callable[..., T]:
        """Make ``factory`` available under ``name`` (replacing an earlier one)."""
        if not name or ":" in name:
            raise UTSDError(f"{self.kind} name {name!r} must be non-empty and contain no ':'")
        self._factories[name] = factory
        return factory

    def get(self, name: str) -> Callable[..., T]:
        """The factory of ``name``; an unknown name raises :class:`UTSDError` listing the
        known ones."""
        if ":" in name and self.allow_import:
            module, _, attr = name.partition(":")
            if not module or not attr:
                raise UTSDError(
                    f"{self.kind} {name!r}: give a registered name, or package.module:Name "
                    "(both parts)"
                )
            try:
                return getattr(importlib.import_module(module), attr)
            except (ImportError, AttributeError, ValueError) as exc:
                raise UTSDError(f"cannot import {self.kind} {name!r}: {exc}") from None
        if name not in self._factories:
            raise unknown_name(self.kind, name, self.names())
        return self._factories[name]

    def make(self, name: str, *args: Any, **kwargs: Any) -> T:
        """``get(name)(*args, **kwargs)``, a bad option reported as :class:`UTSDError`."""
        factory = self.get(name)
        try:
            return factory(*args, **kwargs)
        except TypeError as exc:
            raise UTSDError(f"{self.kind} {name!r}: bad option ({exc})") from None

    def names(self) -> list[str]:
        """The registered names, in the order they were registered."""
        return list(self._factories)

    def __contains__(self, name: object) -> bool:
        return name in self._factories

    def __getitem__(self, name: str) -> Callable[..., T]:
        return self.get(name)

    def __iter__(self) -> Iterator[str]:
        return iter(self._factories)

    def __len__(self) -> int:
        return len(self._factories)
